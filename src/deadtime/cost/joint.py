"""Costs of one loop evaluated together: their kernel work merged into shared calls.

A cost's evaluation is a plan: a generator that yields the calls it needs
(``KernelCall``: full gains, the scenario each row runs in, early-abandoning
terms; ``CoverageCall``: the exact delay-stability check of candidates over a
range), receives their results and returns its values. ``run_plan`` runs one
plan's calls as they come; ``JointEvaluation`` drives the plans of many costs at
once and merges the calls they have pending: kernel calls into one call per loop
(the same plant, structure and scenario but for the true delay: ``DelayLanes``)
and pool, stability checks into one per loop (a range per row), so that runs
with other weights or other delay ranges fill the same vector blocks. The kernel
and the check compute every row on its own (batch-invariant to the last bit), so
every value is the one the cost gives alone.
"""

from __future__ import annotations

from collections.abc import Callable, Generator, Iterable, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any, Protocol, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.analysis.delay_stability import Coverage, delay_coverage
from deadtime.plant.model import Plant
from deadtime.simulate.batch import KernelOutput
from deadtime.simulate.simulator import Abandon, DelayLanes, Simulator
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]
T = TypeVar("T")


class Pool(Enum):
    """The pools of kernel calls (see ``KernelCall``). Screening calls run first in a
    step, so that the full calls they lead to (a robust cost's survivors) merge with
    the full calls already waiting (the nominal costs')."""

    SCREENING = "screening"
    FULL = "full"


@dataclass(frozen=True)
class KernelCall:
    """Rows of full gains to simulate: row i in ``loop`` (a Simulator), or at the delay
    of ``loop.simulators[which[i]]`` (DelayLanes).

    Calls merge only within their ``pool``: a block runs until its last lane stops,
    so lanes that are usually abandoned early (``Pool.SCREENING``: a robust cost's
    far end) would lose their savings next to lanes that usually run to the end
    (``Pool.FULL``: a nominal cost's, a robust cost's other scenarios). ``columns``: the
    accumulator columns the caller reads (None: all; see ``Simulator.run``); a
    merged call computes the union.
    """

    loop: Simulator | DelayLanes
    gains: FloatArray
    which: NDArray[np.int64] | None = None
    abandon: Abandon | None = None
    pool: Pool = Pool.FULL
    columns: frozenset[int] | None = None

    @property
    def simulators(self) -> tuple[Simulator, ...]:
        return (self.loop,) if isinstance(self.loop, Simulator) else self.loop.simulators

    def rows(self) -> NDArray[np.int64]:
        """Each row's index into ``simulators``."""
        if self.which is None:
            return np.zeros(self.gains.shape[0], dtype=np.int64)
        return self.which

    def run(self) -> KernelOutput:
        if isinstance(self.loop, Simulator):
            return self.loop.run(self.gains, abandon=self.abandon, columns=self.columns)
        assert self.which is not None
        return self.loop.run(self.gains, self.which, self.abandon, self.columns)


@dataclass(frozen=True)
class CoverageCall:
    """The exact stability check of candidates (full gains) over delay ranges [low, high]
    (per row or shared): ``delay_coverage`` of the loop."""

    plant: Plant
    structure: Structure
    gains: FloatArray
    low: FloatArray | float
    high: FloatArray | float

    def run(self) -> Coverage:
        return delay_coverage(self.plant, self.structure, self.gains, self.low, self.high)


# A plan yields the calls it needs and is sent their results (KernelOutput for a
# KernelCall, Coverage for a CoverageCall).
Plan = Generator[KernelCall | CoverageCall, Any, T]


class PlannedCost(Protocol):
    """A cost whose evaluation can be merged with others' (``JointEvaluation``)."""

    def plan(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> Plan[FloatArray]:
        ...


def run_plan(plan: Plan[T]) -> T:
    """Run one plan, each of its calls on its own (what one cost alone does)."""
    try:
        call = next(plan)
        while True:
            call = plan.send(call.run())
    except StopIteration as stop:
        value: T = stop.value
        return value


class JointEvaluation:
    """Evaluates several costs' candidates per step in as few kernel calls as can be.

    Call it with ``(cost, candidates, thresholds)`` items (costs with ``plan``); it
    returns each item's values. Simulators it has seen are sorted into families
    (those that fit one ``DelayLanes``), each family's lanes built once and grown
    when a new member turns up, so a step costs one kernel call per family, pool
    and stage of the costs' plans.
    """

    def __init__(self) -> None:
        self._families: list[list[Simulator]] = []
        self._lanes: list[DelayLanes] = []

    def __call__(self, items: Sequence[tuple[PlannedCost, ArrayLike, ArrayLike | None]]
                 ) -> list[FloatArray]:
        # the items of one cost as one plan: its Python work (scoring, the exact
        # stability checks) then runs once per step for all of them
        groups = _grouped(range(len(items)), lambda i, j: items[i][0] is items[j][0])
        candidates = [[np.atleast_2d(np.asarray(items[i][1], dtype=float)) for i in g]
                      for g in groups]
        values = self._run([items[g[0]][0].plan(np.concatenate(x), _thresholds(
            [items[i][2] for i in g], x)) for g, x in zip(groups, candidates, strict=True)])
        out: list[FloatArray] = [np.zeros(0)] * len(items)
        for g, x, v in zip(groups, candidates, values, strict=True):
            start = 0
            for i, c in zip(g, x, strict=True):
                out[i] = v[start:start + len(c)]
                start += len(c)
        return out

    def _run(self, plans: Sequence[Plan[FloatArray]]) -> list[FloatArray]:
        """Every plan, their pending calls merged: kernel calls per family and pool
        (screening calls before full ones), stability checks per loop."""
        results: list[Any] = [None] * len(plans)
        pending: dict[int, KernelCall | CoverageCall] = {}

        def advance(i: int, output: Any) -> None:
            try:
                pending[i] = plans[i].send(output)
            except StopIteration as stop:
                results[i] = stop.value
                pending.pop(i, None)

        for i in range(len(plans)):
            advance(i, None)
        while pending:
            kernel: dict[tuple[int, Pool], list[int]] = {}
            coverage: list[int] = []
            for i, call in pending.items():
                if isinstance(call, CoverageCall):
                    coverage.append(i)
                else:
                    kernel.setdefault((self._family_of(call), call.pool), []).append(i)
            checks = _grouped(coverage, lambda i, j: _same_loop(pending[i], pending[j]))
            if any(pool is Pool.SCREENING for _, pool in kernel):  # the full calls wait
                kernel = {key: members for key, members in kernel.items()
                          if key[1] is Pool.SCREENING}
            batches: list[tuple[list[int], Sequence[Any]]] = []
            for (family, _), members in kernel.items():
                calls = [c for c in (pending[i] for i in members) if isinstance(c, KernelCall)]
                batches.append((members, [calls[0].run()] if len(calls) == 1
                                else self._merged(family, calls)))
            for members in checks:
                tests = [c for c in (pending[i] for i in members) if isinstance(c, CoverageCall)]
                batches.append((members, [tests[0].run()] if len(tests) == 1
                                else _merged_coverage(tests)))
            for members, outputs in batches:
                for i, output in zip(members, outputs, strict=True):
                    advance(i, output)
        return results

    def _seat_of(self, sim: Simulator) -> tuple[int, int]:
        """(family, index) of ``sim``, seating it in the first family whose lanes it fits
        (the same loop but for the true delay: ``DelayLanes.fit``) when it is new."""
        for f, family in enumerate(self._families):
            for k, member in enumerate(family):
                if member is sim:
                    return f, k
        for f, family in enumerate(self._families):
            if DelayLanes.fit([family[0], sim]):
                family.append(sim)
                self._lanes[f] = DelayLanes(tuple(family))
                return f, len(family) - 1
        self._families.append([sim])
        self._lanes.append(DelayLanes((sim,)))
        return len(self._families) - 1, 0

    def _family_of(self, call: KernelCall) -> int:
        """The family of the call's simulators (they must all be of one)."""
        families = {self._seat_of(sim)[0] for sim in call.simulators}
        assert len(families) == 1, "a kernel call's simulators differ in more than the delay"
        return families.pop()

    def _merged(self, family: int, calls: Sequence[KernelCall]) -> list[KernelOutput]:
        """The calls as one call of the family's lanes, and each call's share of it."""
        gains = np.concatenate([c.gains for c in calls])
        which = np.concatenate([np.array([self._seat_of(s)[1] for s in c.simulators],
                                         dtype=np.int64)[c.rows()] for c in calls])
        sizes = [c.gains.shape[0] for c in calls]
        columns = None if any(c.columns is None for c in calls) else frozenset().union(
            *(c.columns for c in calls if c.columns is not None))
        out = self._lanes[family].run(gains, which, _merged_abandon(calls, sizes), columns)
        parts, start = [], 0
        for size in sizes:
            rows = slice(start, start + size)
            parts.append(KernelOutput(out.acc[rows], out.div_step[rows], None, None,
                                      None if out.stop_step is None else out.stop_step[rows]))
            start += size
        return parts


def _grouped(indices: Iterable[int], same: Callable[[int, int], bool]) -> list[list[int]]:
    """``indices`` in groups of those ``same`` pairs with the group's first, in order."""
    groups: list[list[int]] = []
    for i in indices:
        for g in groups:
            if same(g[0], i):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def _same_loop(a: KernelCall | CoverageCall, b: KernelCall | CoverageCall) -> bool:
    """Two stability checks of one loop: the same plant and structure, by content."""
    assert isinstance(a, CoverageCall) and isinstance(b, CoverageCall)
    return a.plant == b.plant and a.structure == b.structure


def _merged_coverage(calls: Sequence[CoverageCall]) -> list[Coverage]:
    """Stability checks of one loop as one call (each row its own range)."""
    sizes = [c.gains.shape[0] for c in calls]
    low = np.concatenate([np.broadcast_to(np.asarray(c.low, dtype=float), (n,))
                          for c, n in zip(calls, sizes, strict=True)])
    high = np.concatenate([np.broadcast_to(np.asarray(c.high, dtype=float), (n,))
                           for c, n in zip(calls, sizes, strict=True)])
    first = calls[0]
    both = delay_coverage(first.plant, first.structure,
                          np.concatenate([c.gains for c in calls]), low, high)
    parts, start = [], 0
    for n in sizes:
        rows = slice(start, start + n)
        parts.append(Coverage(both.share[rows], both.gap[rows], both.roots[rows]))
        start += n
    return parts


def _thresholds(limits: Sequence[ArrayLike | None],
                candidates: Sequence[FloatArray]) -> FloatArray | None:
    """Items' thresholds end to end (an item without: inf), None when none has any."""
    if all(t is None for t in limits):
        return None
    return np.concatenate([np.full(len(x), np.inf) if t is None else np.asarray(t, dtype=float)
                           for t, x in zip(limits, candidates, strict=True)])


def _merged_abandon(calls: Sequence[KernelCall], sizes: Sequence[int]) -> Abandon | None:
    """Every call's thresholds and running-cost terms, per row (a call without
    thresholds: infinite ones, no terms); shorter rows padded with weight 0."""
    if all(c.abandon is None for c in calls):
        return None
    terms = max(np.shape(c.abandon.columns)[-1] for c in calls if c.abandon is not None)
    thresholds, columns, weights = [], [], []
    for call, n in zip(calls, sizes, strict=True):
        col = np.zeros((n, terms), dtype=np.int64)
        wts = np.zeros((n, terms))
        if call.abandon is None:
            thresholds.append(np.full(n, np.inf))
        else:
            a = call.abandon
            k = np.shape(a.columns)[-1]
            col[:, :k] = a.columns
            wts[:, :k] = a.weights
            thresholds.append(np.asarray(a.thresholds, dtype=float))
        columns.append(col)
        weights.append(wts)
    return Abandon(np.concatenate(thresholds), np.concatenate(columns), np.concatenate(weights))
