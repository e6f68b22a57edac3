"""deadtime: tune controllers for processes with exact, uncertain or varying dead time.

The layers, left to right: ``plant`` → ``structures`` → ``simulate`` → ``cost``
→ ``optimize`` → ``tuning`` → ``campaign`` / ``study`` → ``report``. The names
re-exported here are the public API; deeper modules are implementation.

A plant is built one of three ways: ``Plant(num, den, delay)`` from
coefficients, ``Plant.from_ss(A, B, C, D, delay)``, or ``get_plant(text)`` from a
catalog name ("G2") or an expression ("exp(-5s)/(s+1)^3").
"""

from deadtime import _compiled_math  # noqa: F401  (first: before numba loads)
from deadtime.cost import BatchCost, DelayRobustness, Metrics, Objective
from deadtime.errors import DeadtimeError
from deadtime.optimize import DE, FPA, HBO, PSO, OptimizeResult, RandomSearch, minimize
from deadtime.plant import G1, G2, G3, Plant, fopdt, get_plant, sopdt
from deadtime.simulate import Response, Scenario, Simulator, simulate
from deadtime.simulate.simulator import InternalStabilityWarning
from deadtime.structures import (
    PID,
    PIPD,
    ModifiedSmithPredictor,
    OpenLoop,
    SmithPredictor,
    Structure,
    make_structure,
)
from deadtime.tuning import TuneResult, tune

__version__ = "0.2.0"

__all__ = [
    "DE",
    "FPA",
    "G1",
    "G2",
    "G3",
    "HBO",
    "PID",
    "PIPD",
    "PSO",
    "BatchCost",
    "DeadtimeError",
    "DelayRobustness",
    "InternalStabilityWarning",
    "Metrics",
    "ModifiedSmithPredictor",
    "Objective",
    "OpenLoop",
    "OptimizeResult",
    "Plant",
    "RandomSearch",
    "Response",
    "Scenario",
    "Simulator",
    "SmithPredictor",
    "Structure",
    "TuneResult",
    "__version__",
    "fopdt",
    "get_plant",
    "make_structure",
    "minimize",
    "simulate",
    "sopdt",
    "tune",
]
