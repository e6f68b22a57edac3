"""One tuning run: a plant, a structure, an optimizer, a seed → tuned gains and their costs."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from deadtime.cost.metrics import Metrics
from deadtime.cost.objective import BatchCost, Objective
from deadtime.cost.robust import Aggregate, RobustCost, delay_set_cost
from deadtime.delay.profiles import DelayProfile
from deadtime.optimize import IterationInfo, Optimizer, OptimizeResult, make_optimizer, minimize
from deadtime.plant.catalog import get_plant
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import Structure, make_structure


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
    metrics: dict[str, float | bool | None]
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
        metrics=metrics.row(0),
        optimization=result,
    )


@dataclass(frozen=True)
class RunSpec:
    """Everything one run of a study needs; picklable, so it can go to a worker.

    The run's generator is ``SeedSequence(root_seed, spawn_key=(index,))``, so a
    result depends on the spec alone, never on scheduling.
    """

    index: int
    plant: str
    structure: str
    optimizer: str
    seed_index: int
    root_seed: int
    pop_size: int
    iterations: int
    scenario: Scenario
    objective: Objective
    objective_name: str = "paper"
    preset: str | None = None
    derivative: str = "ideal"
    fixed: Mapping[str, float] = field(default_factory=dict)
    optimizer_options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def cell(self) -> tuple[str, str, str, str]:
        return (self.objective_name, self.plant, self.structure, self.optimizer)

    def seed(self) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.root_seed, spawn_key=(self.index,))

    def build(self) -> tuple[Plant, Structure, Optimizer]:
        options: dict[str, Any] = {"pop_size": self.pop_size, **self.optimizer_options}
        if self.preset:
            options["preset"] = self.preset
        structure = make_structure(self.structure, derivative=self.derivative,
                                   fixed=dict(self.fixed))
        return get_plant(self.plant), structure, make_optimizer(self.optimizer, **options)


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Execute one run and return a JSON-ready record."""
    start = time.perf_counter()
    plant, structure, optimizer = spec.build()
    result = tune(plant, structure, optimizer, scenario=spec.scenario, objective=spec.objective,
                  max_iter=spec.iterations, seed=spec.seed())
    return {
        "index": spec.index,
        "objective": spec.objective_name,
        "plant": spec.plant,
        "structure": spec.structure,
        "optimizer": spec.optimizer,
        "preset": spec.preset,
        "seed_index": spec.seed_index,
        "gains": result.gains,
        "fun": result.fun,
        "metrics": result.metrics,
        "nfev": result.optimization.nfev,
        "nit": result.optimization.nit,
        "message": result.optimization.message,
        "history_best": [float(v) for v in result.optimization.history.best],
        "history_nfev": [int(v) for v in result.optimization.history.nfev],
        "seconds": time.perf_counter() - start,
    }
