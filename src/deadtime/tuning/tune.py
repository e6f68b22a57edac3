"""Tune one controller: a plant, a structure, an optimizer and a seed → gains and their costs."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from deadtime.cost.metrics import ControllerMetrics, Metrics
from deadtime.cost.objective import BatchCost, Objective
from deadtime.cost.robust import Aggregate, RobustCost, delay_set_cost
from deadtime.delay.profiles import DelayProfile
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
    ``budget`` (evaluations). With ``robust_deltas`` (relative plant-delay
    errors) and/or ``robust_profiles``, the cost is the worst case ("max") or
    mean over those scenarios, the model keeping the nominal delay; the
    reported metrics are then those of the nominal scenario.
    """
    scenario = scenario or Scenario()
    objective = objective or Objective()
    nominal = BatchCost(plant, structure, scenario, objective)
    cost: BatchCost | RobustCost = nominal
    if robust_deltas is not None or robust_profiles:
        cost = delay_set_cost(plant, structure, scenario, objective,
                              deltas=robust_deltas or (), profiles=robust_profiles,
                              aggregate=aggregate)
    result = minimize(cost, optimizer, bounds=structure.bounds, max_iter=max_iter,
                      budget=budget, seed=seed, callback=callback)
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
