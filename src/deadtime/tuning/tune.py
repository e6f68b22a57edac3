"""Tune one controller: a plant, a structure, an optimizer and a seed → gains and their costs."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from deadtime.cost.delay_range import Aggregate
from deadtime.cost.joint import JointEvaluation
from deadtime.cost.loop import DelaySet, Loop
from deadtime.cost.metrics import ControllerMetrics, Metrics
from deadtime.cost.objective import BatchCost, Objective
from deadtime.cost.protocol import TuningCost
from deadtime.cost.robust import GuaranteedRobustCost, delay_set_cost
from deadtime.cost.sensitivity import SensitivityConstrainedCost
from deadtime.delay.profiles import DelayProfile
from deadtime.errors import DeadtimeError, Infeasible
from deadtime.optimize import IterationInfo, Optimizer, OptimizeResult, minimize, minimize_many
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import Structure
from deadtime.tuning.feasible import feasible_start
from deadtime.tuning.record import TunedController

Seed = int | np.random.SeedSequence | None


@dataclass(frozen=True)
class TuneResult:
    """A tuned controller with the loop it was tuned in.

    Attributes:
        plant, structure: the loop's plant and structure.
        gains: every gain of the structure (fixed ones included), by name.
        fun: its cost (the worst case or mean over the delays it was tuned for).
        metrics: all metrics of the tuned controller in ``scenario`` (one row).
        optimization: the optimizer's result (history, nfev, message …).
        scenario, objective: what it was tuned in and for (the objective's delay
            range included).
        delay_set: other true delays it was tuned over (``robust_deltas``,
            ``robust_profiles``), if any.
        seed: the run's seed, when it was an int.
    """

    plant: Plant
    structure: Structure
    gains: dict[str, float]
    fun: float
    metrics: ControllerMetrics
    optimization: OptimizeResult
    scenario: Scenario
    objective: Objective
    delay_set: DelaySet = field(default_factory=DelaySet)
    seed: int | None = None

    @property
    def loop(self) -> Loop:
        """The tuned loop: what ``evaluate``, ``cases`` and ``robustness`` are of."""
        return Loop(self.plant, self.structure, self.gains, self.scenario, self.objective,
                    self.delay_set)

    @property
    def controller(self) -> TunedController:
        """The record result.json holds and export reads."""
        return TunedController(self.loop, self.fun, str(self.optimization.optimizer["name"]),
                               self.seed)

    def gain_vector(self) -> np.ndarray:
        return np.array([self.gains[n] for n in self.structure.gain_names])


def tuning_cost(plant: Plant, structure: Structure, scenario: Scenario, objective: Objective,
                delay_set: DelaySet | None = None) -> TuningCost:
    """What ``tune`` minimizes (see there)."""
    delay_set = delay_set or DelaySet()
    cost: TuningCost
    if objective.delay_range is not None:
        if delay_set:
            raise DeadtimeError("give a delay range or robust deltas/profiles, not both")
        cost = GuaranteedRobustCost(plant, structure, scenario, objective)
    elif delay_set:
        cost = delay_set_cost(plant, structure, scenario, objective,
                              deltas=delay_set.deltas, profiles=delay_set.profiles,
                              aggregate=delay_set.aggregate)
    else:
        cost = BatchCost(plant, structure, scenario, objective)
    if objective.ms_max is None:
        return cost
    known = isinstance(cost, GuaranteedRobustCost) and (
        cost.delay_range[0] <= plant.delay <= cost.delay_range[1])
    return SensitivityConstrainedCost(cost, plant, structure, objective.ms_max,
                                      objective.penalty_base(scenario), known)


def _restarts(cost: TuningCost, plant: Plant, structure: Structure, objective: Objective,
              optimized: Sequence[OptimizeResult]) -> tuple[list[int], np.ndarray | None]:
    """Which Ms-constrained runs met no controller within the bound, and the feasible
    start they are run again from (``deadtime.tuning.feasible``; None: there is none).
    Runs that found one are left as they are, so their results never change."""
    if objective.ms_max is None or not optimized:
        return [], None
    missed = np.flatnonzero(~cost.feasible(np.array([r.x for r in optimized])))
    if not missed.size:
        return [], None
    return missed.tolist(), feasible_start(cost, plant, structure)


def _after(first: OptimizeResult, again: OptimizeResult) -> OptimizeResult:
    """The restarted run's result, counting the first search's evaluations too."""
    history = replace(again.history, nfev=again.history.nfev + first.nfev)
    return replace(again, nfev=first.nfev + again.nfev, history=history,
                   message=f"{again.message}, run again from a controller within the Ms "
                           f"bound: a first search of {first.nfev} evaluations met none "
                           f"({first.nfev + again.nfev} evaluations in all)")


#: what an Ms-constrained run that found nothing, not even from a feasible start, adds
NO_START = ("; neither does SIMC's PI detuned along its τc anywhere in the search box, so "
            "the bound is likely out of reach for this plant: raise --ms-max, or check the "
            "bounds (a plant with a negative gain needs negative ones)")


def _results(cost: TuningCost, nominal: BatchCost, optimized: Sequence[OptimizeResult],
             made: Callable[[int, OptimizeResult, dict[str, float], ControllerMetrics],
                            TuneResult], advice: str = "") -> list[TuneResult | DeadtimeError]:
    """TuneResults of finished optimizations (their metrics in one batch), or the error
    of a run that found no controller meeting the cost's constraints."""
    structure = nominal.structure
    x = np.array([r.x for r in optimized])
    metrics: Metrics = nominal.metrics(x)
    full = structure.expand(x)
    feasible = cost.feasible(x)
    out: list[TuneResult | DeadtimeError] = []
    for i, result in enumerate(optimized):
        if not feasible[i]:
            out.append(Infeasible(cost.infeasibility(result.x) + advice))
            continue
        gains = dict(zip(structure.gain_names, map(float, full[i]), strict=True))
        out.append(made(i, result, gains, metrics.at(i)))
    return out


def tune(
    plant: Plant,
    structure: Structure,
    optimizer: Optimizer,
    *,
    scenario: Scenario | None = None,
    objective: Objective | None = None,
    max_iter: int | None = None,
    budget: int | None = None,
    seed: Seed = None,
    callback: Callable[[IterationInfo], object] | None = None,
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
      grid and the profiles; if no candidate covers the range, ``Infeasible``
      (a ``DeadtimeError``) says how far the best one found got;
    * ``robust_deltas`` (relative delay errors) and/or ``robust_profiles``: the
      worst case or mean of F over those scenarios, without a guarantee between
      the grid points.

    An objective with ``ms_max`` also keeps the controller's maximum sensitivity at
    the nominal delay at most that bound (``SensitivityConstrainedCost``); with
    either kind of robustness, or alone. No candidate meeting it: ``Infeasible``.
    """
    scenario = scenario or Scenario()
    objective = objective or Objective()
    delay_set = DelaySet(tuple(robust_deltas or ()), tuple(robust_profiles), aggregate)
    cost = tuning_cost(plant, structure, scenario, objective, delay_set)
    nominal = BatchCost(plant, structure, scenario, replace(objective, delay_range=None))
    optimized = minimize(cost, optimizer, bounds=structure.bounds, max_iter=max_iter,
                         budget=budget, seed=seed, callback=callback)
    missed, start = _restarts(cost, plant, structure, objective, [optimized])
    if missed and start is not None:
        optimized = _after(optimized, minimize(
            cost, optimizer, bounds=structure.bounds, max_iter=max_iter, budget=budget,
            seed=seed, callback=callback, x0=start))

    def made(_: int, result: OptimizeResult, gains: dict[str, float],
             metrics: ControllerMetrics) -> TuneResult:
        return TuneResult(plant, structure, gains, float(result.fun), metrics, result,
                          scenario, objective, delay_set, seed if isinstance(seed, int) else None)

    advice = NO_START if missed and start is None else ""
    (outcome,) = _results(cost, nominal, [optimized], made, advice)
    if isinstance(outcome, DeadtimeError):
        raise outcome
    return outcome


def tune_many(
    plant: Plant,
    structure: Structure,
    optimizer: Optimizer | Sequence[Optimizer],
    seeds: Sequence[Seed],
    *,
    scenario: Scenario | None = None,
    objective: Objective | Sequence[Objective] | None = None,
    max_iter: int | None = None,
    budget: int | None = None,
) -> list[TuneResult | DeadtimeError]:
    """``tune`` for several runs in lockstep (``minimize_many``), each result equal to
    ``tune`` of that run alone. The runs share the loop; each may have its own
    optimizer and objective (give one per seed), and their simulations share kernel
    calls (``deadtime.cost.joint.JointEvaluation``): runs tuned for other weights or
    other delay ranges fill the same vector blocks. A run that found no controller
    covering a required delay range gives its error instead."""
    n = len(seeds)
    optimizers = list(optimizer) if isinstance(optimizer, Sequence) else [optimizer] * n
    objectives = (list(objective) if isinstance(objective, Sequence)
                  else [objective or Objective()] * n)
    for what, values in (("optimizers", optimizers), ("objectives", objectives)):
        if len(values) != n:
            raise DeadtimeError(f"give one of the {what} per seed: {len(values)} {what}, "
                                f"{n} seeds")
    scenario = scenario or Scenario()
    distinct: list[Objective] = []  # one cost per distinct objective, shared by its runs
    for o in objectives:
        if o not in distinct:
            distinct.append(o)
    costs: list[TuningCost | DeadtimeError] = []
    for o in distinct:  # an objective this loop cannot have fails its own runs only
        try:
            costs.append(tuning_cost(plant, structure, scenario, o))
        except DeadtimeError as exc:
            costs.append(exc)
    of_run = [distinct.index(o) for o in objectives]
    out: list[TuneResult | DeadtimeError] = [DeadtimeError("not run")] * n
    live: list[int] = []
    live_costs: list[TuningCost] = []
    for i in range(n):
        cost = costs[of_run[i]]
        if isinstance(cost, DeadtimeError):
            out[i] = cost
        else:
            live.append(i)
            live_costs.append(cost)
    optimized = dict(zip(live, minimize_many(
        live_costs, [optimizers[i] for i in live], bounds=structure.bounds,
        seeds=[seeds[i] for i in live], max_iter=max_iter, budget=budget,
        evaluate_many=JointEvaluation()), strict=True))
    again: list[int] = []  # Ms-constrained runs that met no controller within the bound
    starts: dict[int, np.ndarray] = {}
    no_start: set[int] = set()  # objectives whose runs have no feasible start at all
    for c, o in enumerate(distinct):
        cost = costs[c]
        runs = [i for i in live if of_run[i] == c]
        if isinstance(cost, DeadtimeError) or not runs:
            continue
        missed, start = _restarts(cost, plant, structure, o, [optimized[i] for i in runs])
        if missed and start is not None:
            again += [runs[k] for k in missed]
            starts |= {runs[k]: start for k in missed}
        elif missed:
            no_start.add(c)
    if again:  # in lockstep again, each as ``tune`` runs it alone
        rerun = minimize_many(
            [live_costs[live.index(i)] for i in again], [optimizers[i] for i in again],
            bounds=structure.bounds, seeds=[seeds[i] for i in again], max_iter=max_iter,
            budget=budget, evaluate_many=JointEvaluation(), x0=[starts[i] for i in again])
        for i, second in zip(again, rerun, strict=True):
            optimized[i] = _after(optimized[i], second)
    for c, o in enumerate(distinct):
        runs = [i for i in live if of_run[i] == c]
        cost = costs[c]
        if not runs or isinstance(cost, DeadtimeError):
            continue
        nominal = BatchCost(plant, structure, scenario, replace(o, delay_range=None))

        def made(k: int, result: OptimizeResult, gains: dict[str, float],
                 metrics: ControllerMetrics, o: Objective = o,
                 runs: list[int] = runs) -> TuneResult:
            seed = seeds[runs[k]]
            return TuneResult(plant, structure, gains, float(result.fun), metrics, result,
                              scenario, o, DelaySet(), seed if isinstance(seed, int) else None)

        advice = NO_START if c in no_start else ""
        for i, outcome in zip(runs, _results(cost, nominal, [optimized[i] for i in runs], made,
                                             advice), strict=True):
            out[i] = outcome
    return out
