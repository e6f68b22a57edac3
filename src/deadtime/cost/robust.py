"""Robust costs: one controller scored over a set of scenarios (delay mismatch, varying delay),
and over a delay range with an exact stability guarantee."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.analysis.delay_stability import (
    Coverage,
    check_retarded,
    stability_interval,
    stable_fractions,
)
from deadtime.cost.delay_range import Aggregate
from deadtime.cost.joint import CoverageCall, KernelCall, Plan, Pool, run_plan
from deadtime.cost.objective import BatchCost, Objective
from deadtime.cost.protocol import Unconstrained
from deadtime.delay.profiles import ConstantDelay, DelayProfile
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.batch import KernelOutput
from deadtime.simulate.scenario import Scenario
from deadtime.simulate.simulator import DelayLanes
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RobustCost(Unconstrained):
    """Aggregates the costs (n,) of several BatchCosts over the same free gains.

    When the members differ only in the true plant's delay (as ``delay_set_cost``'s
    and ``GuaranteedRobustCost``'s do), a candidate's scenarios run side by side in
    one kernel call (``DelayLanes``), with the same results as one call each.

    Attributes:
        members: the scenario costs, all with the same structure (same gains).
        aggregate: "max" (worst case) or "mean".
    """

    members: tuple[BatchCost, ...]
    aggregate: Aggregate = "max"
    _lanes: DelayLanes | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.members:
            raise DeadtimeError("a robust cost needs at least one scenario")
        if self.aggregate not in ("max", "mean"):
            raise DeadtimeError(f"aggregate must be 'max' or 'mean', got {self.aggregate!r}")
        names = {m.names for m in self.members}
        if len(names) != 1:
            raise DeadtimeError("every scenario of a robust cost must tune the same gains")
        object.__setattr__(self, "members", tuple(self.members))
        sims = [m.simulator for m in self.members]
        same_cost = all(m.objective == self.members[0].objective for m in self.members)
        object.__setattr__(self, "_lanes", DelayLanes(tuple(sims))
                           if same_cost and len(sims) > 1 and DelayLanes.fit(sims) else None)

    @property
    def names(self) -> tuple[str, ...]:
        return self.members[0].names

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return self.members[0].bounds

    @property
    def structure(self) -> Structure:
        return self.members[0].structure

    def below(self, free: FloatArray, thresholds: FloatArray) -> FloatArray:
        """``__call__`` with thresholds (``TuningCost``)."""
        return self.evaluate(free, thresholds)[0]

    def each(self, free: ArrayLike) -> FloatArray:
        """Costs per scenario, shape (scenarios, n)."""
        x = np.atleast_2d(np.asarray(free, dtype=float))
        return run_plan(self._simulate(range(len(self.members)), x, None))[0]

    def __call__(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> FloatArray:
        return self.evaluate(free, thresholds)[0]

    def plan(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> Plan[FloatArray]:
        """``__call__`` as a plan (``deadtime.cost.joint``)."""
        values, _ = yield from self.scored_plan(free, thresholds)
        return values

    def _simulate(self, which: Sequence[int], x: FloatArray, budgets: FloatArray | None,
                  pool: Pool = Pool.FULL) -> Plan[tuple[FloatArray, NDArray[np.bool_]]]:
        """F of every candidate of x under the members ``which`` and whether it was
        abandoned there (budgets: the thresholds), (len(which), n) each; the kernel
        calls in ``pool`` (``KernelCall``)."""
        which = list(which)
        if self._lanes is None or len(which) == 1:
            runs = []
            for m in which:
                runs.append((yield from self.members[m].scored_plan(x, budgets, pool)))
            return np.array([r[0] for r in runs]), np.array([r[1] for r in runs])
        n = x.shape[0]
        first = self.members[0]
        abandon = first.abandon(None if budgets is None else np.tile(budgets, len(which)))
        out = yield KernelCall(self._lanes, np.tile(self.structure.expand(x), (len(which), 1)),
                               np.repeat(np.asarray(which, dtype=np.int64), n), abandon,
                               pool, first.columns)
        if first.integrals_only:
            # F row by row from the integrals, which the lanes' members share (the
            # same objective and scenario but for the delay): one scoring for all
            # rows; each member's abandoning log counts its own rows
            flat, flat_stopped = first.score(out, abandon is not None, count=False)
            if abandon is not None and out.stop_step is not None:
                for j, m in enumerate(which):
                    self.members[m].log.count(n, out.stop_step[j * n:(j + 1) * n],
                                              first.scenario.steps + 1)
            return flat.reshape(len(which), n), flat_stopped.reshape(len(which), n)
        values, stopped = np.zeros((len(which), n)), np.zeros((len(which), n), dtype=bool)
        for j, m in enumerate(which):
            rows = slice(j * n, (j + 1) * n)
            part = KernelOutput(out.acc[rows], out.div_step[rows], None, None,
                                None if out.stop_step is None else out.stop_step[rows])
            values[j], stopped[j] = self.members[m].score(part, abandon is not None)
        return values, stopped

    def evaluate(self, free: ArrayLike, thresholds: ArrayLike | None = None,
                 order: Sequence[int] | None = None) -> tuple[FloatArray, NDArray[np.bool_]]:
        """The aggregate per candidate, and which were abandoned (see ``scored_plan``)."""
        return run_plan(self.scored_plan(free, thresholds, order))

    def scored_plan(self, free: ArrayLike, thresholds: ArrayLike | None = None,
                    order: Sequence[int] | None = None
                    ) -> Plan[tuple[FloatArray, NDArray[np.bool_]]]:
        """The aggregate per candidate, and which were abandoned.

        With thresholds, the first scenario of ``order`` (default: the given
        order) runs first, alone, then the others together for the candidates
        still in, and a candidate leaves as soon as it cannot beat its
        threshold any more: one scenario above it (worst case), or a sum above
        k × it (mean). Its value is then a lower bound above the threshold; the
        others are exact, aggregated in the members' own order.
        """
        x = np.atleast_2d(np.asarray(free, dtype=float))
        k, n = len(self.members), x.shape[0]
        if thresholds is None:
            per = (yield from self._simulate(range(k), x, None))[0]
            exact: FloatArray = per.max(axis=0) if self.aggregate == "max" else per.mean(axis=0)
            return exact, np.zeros(n, dtype=bool)
        thr = np.asarray(thresholds, dtype=float)
        order = list(order) if order is not None else list(range(k))
        per = np.zeros((k, n))
        alive = np.ones(n, dtype=bool)
        total = np.zeros(n)  # partial max, or partial sum
        # the likeliest loser alone (most candidates stop there), then the rest
        for stage, pool in ((order[:1], Pool.SCREENING), (order[1:], Pool.FULL)):
            idx = np.flatnonzero(alive)
            if idx.size == 0 or not stage:
                break
            budget = thr[idx] if self.aggregate == "max" else k * thr[idx] - total[idx]
            values, stopped = yield from self._simulate(stage, x[idx], budget, pool)
            per[np.ix_(np.asarray(stage, dtype=np.intp), idx)] = values
            if self.aggregate == "max":
                total[idx] = np.maximum(total[idx], values.max(axis=0))
                out_now = stopped.any(axis=0) | (total[idx] > thr[idx])
            else:
                total[idx] += values.sum(axis=0)
                out_now = stopped.any(axis=0) | (total[idx] / k > thr[idx])
            alive[idx[out_now]] = False
        value = np.where(alive, per.max(axis=0) if self.aggregate == "max"
                         else per.mean(axis=0), total if self.aggregate == "max" else
                         np.maximum(total / k, np.nextafter(thr, np.inf)))
        return value, ~alive


def delay_set_cost(
    plant: Plant,
    structure: Structure,
    scenario: Scenario,
    objective: Objective,
    *,
    deltas: Sequence[float] = (-0.2, -0.1, 0.0, 0.1, 0.2),
    profiles: Sequence[DelayProfile] = (),
    aggregate: Aggregate = "max",
) -> RobustCost:
    """A robust cost over true plant delays θ(1 + δ) and over delay profiles.

    The predictor's model keeps the nominal plant: this is how a mismatched or
    varying delay looks from the controller.
    """
    if not deltas and not profiles:
        raise DeadtimeError("give delay errors (deltas) or delay profiles")
    for d in deltas:
        if not (np.isfinite(d) and d > -1.0):
            raise DeadtimeError(f"delay errors must be finite and > -100 %, got {d!r}")
    scenarios = [replace(scenario, plant_delay=ConstantDelay(plant.delay * (1.0 + d)))
                 for d in deltas]
    scenarios += [replace(scenario, plant_delay=p) for p in profiles]
    members = tuple(BatchCost(plant, structure, s, objective) for s in scenarios)
    return RobustCost(members, aggregate)


@dataclass
class CoverageLog:
    """How many candidates a guaranteed robust cost has seen, and rejected unsimulated."""

    evaluated: int = 0
    rejected: int = 0


@dataclass(frozen=True)
class GuaranteedRobustCost:
    """Worst case (or mean) of F over a delay range and profiles, for controllers that
    are provably stable over the whole range.

    Each candidate's exact stability over the delays (``deadtime.analysis.
    delay_stability``) is computed first; one that is not stable at every delay of
    [low, high] is not simulated and costs a penalty above every bounded
    candidate's F (``base``, the objective's bound): ``base·(2 − s)``, s the stable
    share of the range, when part of it is stable; when none is,
    ``base·(2 + g)``, g ∈ [0, 1) growing with the distance from the range to the
    nearest stable delay (and above 1/2 when no delay is stable), so that a search
    among unstable candidates still has a slope to climb. The others cost the
    aggregate of F over the range's grid of constant delays and over the profiles
    (the model keeps the nominal delay).

    Attributes:
        plant: the nominal plant (its delay is θ0).
        structure: the loop.
        scenario: the scenario every member shares (its delay profile is replaced).
        objective: F's weights and the ``DelayRobustness``.
        log: how many candidates it has seen and rejected without simulating.
    """

    plant: Plant
    structure: Structure
    scenario: Scenario
    objective: Objective
    log: CoverageLog = field(default_factory=CoverageLog, compare=False)
    _members: RobustCost = field(init=False, repr=False, compare=False)
    _range: tuple[float, float] = field(init=False, repr=False, compare=False)
    _base: float = field(init=False, repr=False, compare=False)
    _order: tuple[int, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        robustness = self.objective.delay_range
        if robustness is None:
            raise DeadtimeError("a guaranteed robust cost needs an objective with a delay range")
        low, high = robustness.bounds(self.plant.delay)  # above 0: DelayRobustness checks
        nominal = replace(self.objective, delay_range=None)
        scenarios = [replace(self.scenario, plant_delay=ConstantDelay(d))
                     for d in robustness.delays(self.plant.delay)]
        scenarios += [replace(self.scenario, plant_delay=p)
                      for p in robustness.delay_profiles(self.plant.delay)]
        members = tuple(BatchCost(self.plant, self.structure, sc, nominal) for sc in scenarios)
        object.__setattr__(self, "_members", RobustCost(members, robustness.aggregate))
        # the likeliest loser first, alone: the range's far end (it stops most losers);
        # the rest then run side by side (the order changes nothing but how soon a
        # loser is out)
        n_grid = len(robustness.delays(self.plant.delay))
        inner = list(range(1, n_grid - 1))
        order = [n_grid - 1, 0] if n_grid > 1 else [0]
        order += list(range(n_grid, len(members))) + inner
        object.__setattr__(self, "_order", tuple(order))
        object.__setattr__(self, "_range", (low, high))
        object.__setattr__(self, "_base", nominal.penalty_base(self.scenario))
        lower, upper = np.array(self.structure.bounds).T  # a neutral loop fails here, once
        check_retarded(self.plant, self.structure,
                       self.structure.expand(((lower + upper) / 2.0)[None, :]))

    @property
    def names(self) -> tuple[str, ...]:
        return self.structure.free_names

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return self.structure.bounds

    @property
    def delay_range(self) -> tuple[float, float]:
        """[low, high] in seconds."""
        return self._range

    def coverage(self, free: ArrayLike) -> FloatArray:
        """The stable share of the delay range for each candidate (1.0: covered)."""
        x = np.atleast_2d(np.asarray(free, dtype=float))
        return stable_fractions(self.plant, self.structure, self.structure.expand(x),
                                *self._range)

    def penalty(self, coverage: Coverage) -> FloatArray:
        """What a candidate that does not cover the range costs (see the class)."""
        scale = max(self._range[1], self.plant.delay)
        nowhere = np.where(np.isfinite(coverage.gap),
                           0.5 * np.minimum(coverage.gap / scale, 1.0),
                           0.5 + 0.5 * np.maximum(coverage.roots, 0)
                           / (np.maximum(coverage.roots, 0) + 2.0))
        out: FloatArray = self._base * np.where(coverage.share > 0.0, 2.0 - coverage.share,
                                                2.0 + np.minimum(nowhere, 0.999))
        return out

    def __call__(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> FloatArray:
        """The cost of each candidate (see the class and ``plan``)."""
        return run_plan(self.plan(free, thresholds))

    def below(self, free: FloatArray, thresholds: FloatArray) -> FloatArray:
        """``__call__`` with thresholds (``TuningCost``)."""
        return run_plan(self.plan(free, thresholds))

    def feasible(self, free: ArrayLike) -> NDArray[np.bool_]:
        """Candidates stable at every delay of the range (``TuningCost``)."""
        covered: NDArray[np.bool_] = self.coverage(free) == 1.0
        return covered

    def infeasibility(self, free: ArrayLike) -> str:
        """Why a run found no controller: how far its best candidate got."""
        return self.uncovered_message(free)

    def plan(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> Plan[FloatArray]:
        """The cost of each candidate (see the class), as a plan (``deadtime.cost.joint``).

        With ``thresholds``, a candidate that provably cannot beat its threshold is
        abandoned and its value is only above the threshold. Where the threshold is
        below every penalty (the usual case once a search has a bounded candidate),
        the simulations come first, the likeliest loser (the range's far end) alone,
        then the other scenarios side by side for the candidates still in, and the
        exact stability check only for the candidates that survive them; otherwise
        the check comes first, and only candidates that cover the range are
        simulated. Either way every value that can matter is
        the one a call without thresholds gives.
        """
        x = np.atleast_2d(np.asarray(free, dtype=float))
        n = x.shape[0]
        out = np.full(n, np.nan)
        check = np.ones(n, dtype=bool)
        if thresholds is not None:
            thr = np.asarray(thresholds, dtype=float)
            first = thr < self._base  # any penalty is above these: simulate first
            if first.any():
                idx = np.flatnonzero(first)
                values, stopped = yield from self._members.scored_plan(x[idx], thr[idx],
                                                                       self._order)
                out[idx[stopped]] = values[stopped]
                check[idx[stopped]] = False
                survivors = idx[~stopped]
                out[survivors] = values[~stopped]  # exact, if they cover the range
        idx = np.flatnonzero(check)
        if idx.size:
            coverage = yield CoverageCall(self.plant, self.structure,
                                          self.structure.expand(x[idx]), *self._range)
            covered = coverage.share == 1.0
            simulated = ~np.isnan(out[idx])
            todo = idx[covered & ~simulated]
            if todo.size:
                sub = None if thresholds is None else np.asarray(thresholds, float)[todo]
                out[todo] = (yield from self._members.scored_plan(x[todo], sub, self._order))[0]
            if not covered.all():
                out[idx[~covered]] = self.penalty(coverage)[~covered]
                self.log.rejected += int((~covered).sum())
        self.log.evaluated += n
        return out

    def uncovered_message(self, free: ArrayLike) -> str:
        """Why a run found no controller: how far its best candidate got."""
        low, high = self._range
        x = np.atleast_2d(np.asarray(free, dtype=float))
        text = (f"no {self.structure.key} controller found is stable over the whole delay "
                f"range [{low:.4g}, {high:.4g}] s")
        gains = dict(zip(self.structure.gain_names, self.structure.expand(x)[0], strict=True))
        interval = stability_interval(self.plant, self.structure, gains)
        theta = self.plant.delay
        if interval.nominal_stable:
            text += (f"; the best one found is stable on [{interval.lo:.4g}, "
                     f"{interval.hi:.4g}] s ({100 * (interval.lo / theta - 1):+.0f}% to "
                     f"{100 * (interval.hi / theta - 1):+.0f}% of θ0 = {theta:g} s)")
        else:
            text += (f"; the best one found is stable on {100 * self.coverage(x)[0]:.0f}% of "
                     "it")
        return text + ": narrow the range, or give the search more budget or wider bounds"
