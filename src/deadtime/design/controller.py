"""The pick as the controller to run: a tuned-controller record with the design's delay
range, and the discrete law ``deadtime export`` would write, checked as it checks one
(``deadtime.codegen.export``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from deadtime.benchmark.criteria import IAE
from deadtime.codegen.export import LawCheck, check_law, law_of
from deadtime.codegen.law import DiscreteLaw
from deadtime.cost.delay_range import DelayRobustness
from deadtime.cost.loop import Loop
from deadtime.cost.objective import Objective
from deadtime.design.candidates import ModelCase
from deadtime.design.choice import Candidate
from deadtime.tuning.record import TunedController


@dataclass(frozen=True)
class Deliverable:
    """The pick, ready to export: its record, export's check of the filtered law at the
    experiments' sample time, and the law (None: the check refused it)."""

    tuned: TunedController
    check: LawCheck
    law: DiscreteLaw | None

    @property
    def dt(self) -> float:
        return self.tuned.scenario.dt


def deliverable(pick: Candidate, case: ModelCase, delay_range: tuple[float, float],
                optimizer: str) -> Deliverable:
    """``pick`` as a tuned controller over ``delay_range`` (seconds), checked."""
    t = pick.tuned
    assert t.structure is not None
    objective = Objective(dict(IAE.weights), DelayRobustness(*delay_range, relative=False))
    loop = Loop(case.plant, t.structure, t.gains, case.experiments.load, objective)
    fun = t.criteria.load_iae if t.criteria is not None else math.nan
    tuned = TunedController(loop, fun, optimizer)
    check = check_law(tuned, tuned.scenario.dt)
    return Deliverable(tuned, check, law_of(tuned, tuned.scenario.dt) if check.ok else None)


__all__ = ["Deliverable", "deliverable"]
