"""A controller from a design rule instead of an optimizer, as a ``TuneResult``.

``deadtime tune --rule fsp|ppi`` and the benchmark read a rule's design through
the same record a tuning has (result.json, export, the app), so a rule's
controller is compared, exported and reloaded like a tuned one. Its
"optimization" is one evaluation: F of the designed loop in the scenario.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from deadtime.cost.loop import Loop
from deadtime.cost.objective import Objective
from deadtime.errors import DeadtimeError
from deadtime.optimize.base import History, OptimizeResult
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.tuning.rules import CompensatorDesign, fsp_rule, ppi_rule
from deadtime.tuning.tune import TuneResult


@dataclass(frozen=True)
class Rule:
    """A design rule the CLI offers.

    Attributes:
        structure: the structure key its design is (what ``--structure`` must be).
        design: plant, T0, Tf, ΔL → the design (the options a rule does not take
            are None).
        takes: the options it takes beyond the plant.
    """

    structure: str
    design: Callable[[Plant, float | None, float | None, float | None], CompensatorDesign]
    takes: tuple[str, ...]


def _fsp(plant: Plant, t0: float | None, tf: float | None,
         delay_uncertainty: float | None) -> CompensatorDesign:
    return fsp_rule(plant, t0=t0, tf=tf, delay_uncertainty=delay_uncertainty)


def _ppi(plant: Plant, t0: float | None, tf: float | None,
         delay_uncertainty: float | None) -> CompensatorDesign:
    return ppi_rule(plant)


RULES = {
    "fsp": Rule("fsp-pi", _fsp, ("t0", "tf", "delay_uncertainty")),
    "ppi": Rule("sp-pi", _ppi, ()),
}


def designed_result(plant: Plant, design: CompensatorDesign, *,
                    scenario: Scenario | None = None,
                    objective: Objective | None = None) -> TuneResult:
    """The design's loop on ``plant`` (its true plant) as a TuneResult: gains, F and
    metrics in ``scenario`` (default: the paper's), the rule in ``optimization``."""
    scenario = scenario or Scenario()
    objective = objective or Objective()
    if objective.delay_range is not None or objective.ms_max is not None:
        raise DeadtimeError("a rule is not tuned: no delay range or Ms bound applies (the "
                            "FSP rule's delay uncertainty chooses its filter)")
    structure = design.structure
    gains = {name: float(design.gains[name]) for name in structure.gain_names}
    evaluation = Loop(plant, structure, gains, scenario, objective).evaluate()
    free = np.array([gains[name] for name in structure.free_names])
    parameters: dict[str, object] = {"name": "rule", "rule": design.rule, "t0": design.t0,
                                     "tf": design.tf, "beta": design.beta,
                                     "delay_uncertainty": design.delay_uncertainty}
    optimization = OptimizeResult(
        x=free, fun=evaluation.F, nfev=1, nit=0, success=True,
        message=f"designed by the rule: {describe(design)}",
        history=History(np.zeros(1, dtype=np.int64), np.ones(1, dtype=np.int64),
                        np.array([evaluation.F])),
        optimizer=parameters)
    return TuneResult(plant, structure, gains, evaluation.F, evaluation.metrics,
                      optimization, scenario, objective)


def describe(design: CompensatorDesign) -> str:
    """The rule and its parameters in one line."""
    parts = [design.rule, f"T0 = {design.t0:.4g} s"]
    if design.tf is not None:
        parts.append(f"Tf = {design.tf:.4g} s")
    if design.beta is not None:
        parts.append(f"β = {design.beta:.4g} s")
    if design.delay_uncertainty is not None:
        parts.append(f"for a delay error of ±{design.delay_uncertainty:.4g} s")
    return ", ".join(parts)
