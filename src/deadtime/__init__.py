"""deadtime: tune controllers for processes with exact, uncertain or varying dead time.

The layers, left to right: ``plant`` → ``structures`` → ``simulate`` → ``cost``
(→ ``optimize`` → ``study`` → ``report``). The names re-exported here are the
public API; deeper modules are implementation.
"""

from deadtime.cost import BatchCost, Metrics, Objective
from deadtime.plant import G1, G2, G3, Plant, fopdt, get_plant, parse_plant, sopdt
from deadtime.simulate import Response, Scenario, Simulator, simulate
from deadtime.structures import (
    PID,
    PIPD,
    ModifiedSmithPredictor,
    OpenLoop,
    SmithPredictor,
    Structure,
    make_structure,
)

__version__ = "0.1.0"

__all__ = [
    "G1",
    "G2",
    "G3",
    "PID",
    "PIPD",
    "BatchCost",
    "Metrics",
    "ModifiedSmithPredictor",
    "Objective",
    "OpenLoop",
    "Plant",
    "Response",
    "Scenario",
    "Simulator",
    "SmithPredictor",
    "Structure",
    "__version__",
    "fopdt",
    "get_plant",
    "make_structure",
    "parse_plant",
    "simulate",
    "sopdt",
]
