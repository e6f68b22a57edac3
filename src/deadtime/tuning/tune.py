"""Tune one controller: a plant, a structure, an optimizer and a seed → gains and their costs."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from deadtime.cost.delay_range import Aggregate
from deadtime.cost.metrics import ControllerMetrics, Metrics
from deadtime.cost.objective import BatchCost, Objective
from deadtime.cost.robust import GuaranteedRobustCost, RobustCost, delay_set_cost
from deadtime.delay.profiles import DelayProfile
from deadtime.errors import DeadtimeError
from deadtime.optimize import IterationInfo, Optimizer, OptimizeResult, minimize
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import Structure


@dataclass(frozen=True)
class TuneResult:
    """A tuned controller.

    Attributes:
        gains: every gain of the structure (fixed ones included), by name.
        fun: its cost.
        metrics: all metrics of the tuned controller (one row).
        optimization: the optimizer's result (history, nfev, message …).
    """

    plant: Plant
    structure: Structure
    gains: dict[str, float]
    fun: float
    metrics: ControllerMetrics
    optimization: OptimizeResult

    def gain_vector(self) -> np.ndarray:
        return np.array([self.gains[n] for n in self.structure.gain_names])


def tune(
    plant: Plant,
    structure: Structure,
    optimizer: Optimizer,
    *,
    scenario: Scenario | None = None,
    objective: Objective | None = None,
    max_iter: int | None = None,
    budget: int | None = None,
    seed: int | np.random.SeedSequence | None = None,
    callback: Callable[[IterationInfo], Any] | None = None,
    robust_deltas: tuple[float, ...] | None = None,
    robust_profiles: tuple[DelayProfile, ...] = (),
    aggregate: Aggregate = "max",
) -> TuneResult:
    """Tune the free gains of ``structure`` on ``plant`` by minimizing the objective.

    Defaults: the paper's scenario and F = IAE + ∫|u|; give ``max_iter`` or
    ``budget`` (evaluations).

    Robustness to the true delay, two ways (the model keeps the nominal delay;
    the reported F is the tuned cost, the metrics those of the nominal scenario):

    * an objective with ``robustness`` (a ``DelayRobustness``: a delay range, a
      grid in it, profiles): only controllers whose exact stability interval
      covers the range are simulated, and F is the worst case (or mean) over the
      grid and the profiles; if no candidate covers the range, ``DeadtimeError``
      names the widest stable interval the search met;
    * ``robust_deltas`` (relative delay errors) and/or ``robust_profiles``: the
      worst case or mean of F over those scenarios, without a guarantee between
      the grid points.
    """
    scenario = scenario or Scenario()
    objective = objective or Objective()
    nominal = BatchCost(plant, structure, scenario, replace(objective, robustness=None))
    cost: BatchCost | RobustCost | GuaranteedRobustCost = nominal
    if objective.robustness is not None:
        if robust_deltas is not None or robust_profiles:
            raise DeadtimeError("give a delay range or robust deltas/profiles, not both")
        cost = GuaranteedRobustCost(plant, structure, scenario, objective)
    elif robust_deltas is not None or robust_profiles:
        cost = delay_set_cost(plant, structure, scenario, objective,
                              deltas=robust_deltas or (), profiles=robust_profiles,
                              aggregate=aggregate)
    result = minimize(cost, optimizer, bounds=structure.bounds, max_iter=max_iter,
                      budget=budget, seed=seed, callback=callback)
    if isinstance(cost, GuaranteedRobustCost) and cost.coverage(result.x)[0] < 1.0:
        raise DeadtimeError(cost.uncovered_message())
    full = structure.expand(result.x[None, :])[0]
    metrics: Metrics = nominal.metrics(result.x[None, :])
    return TuneResult(
        plant=plant,
        structure=structure,
        gains=dict(zip(structure.gain_names, map(float, full), strict=True)),
        fun=float(result.fun),
        metrics=metrics.at(0),
        optimization=result,
    )
