"""Certified optima: every structure's global-search result refined to a local optimum,
the structures that contain others started from those others' optima
(docs/benchmark.md, "Certified optima").

Per plant and objective (one Ms target, one experiment) the structures are refined
in an order in which a structure comes after the ones it contains (``CONTAINS``) and
the stand-alone structure with its law (``STAND_ALONE``) and the one with the same
feedback (``SAME_FEEDBACK``): PI before PID before PI-PD,
SP-PI before SP-PI-PD before MSP-PI-PD, FSP-PI before FSP-PI-PD; per structure the
Ms bounds from the tightest up. Each is refined (``deadtime.tuning.local.refine``, the
box's upper bounds dropped: only a gain's structural lower bound 0 is kept) from
every seed's result and from the contained structure's refined optimum as gains of
its own (the extra gains at 0) — a start no worse than the contained optimum, so the
refined one is never worse: nesting holds by construction, and ``violations``
checks it anyway. A second refinement, apart, from starts in other basins (the
tighter bound's optimum, the stand-alone law's, the same feedback's, screened random
controllers) can only improve on the first. A loop that has not settled at the
experiment's end counts as infeasible there (``Settling``), as the criteria count it a
failure.

A plant is one task (its cells are few and the nesting makes them sequential), run
on the benchmark's executor while the campaigns of later plants are still tuning.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime import portable
from deadtime.benchmark.criteria import SETTLED
from deadtime.cost.joint import Plan
from deadtime.cost.objective import Objective
from deadtime.cost.sensitivity import SensitivityConstrainedCost
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.simulate.simulator import Simulator
from deadtime.structures.base import Structure
from deadtime.tuning.local import SCALE, Certificate, embedded, refine
from deadtime.tuning.tune import tuning_cost

#: structure → the structure it contains (its gains, the extra ones at 0)
CONTAINS: dict[str, str] = {"PID": "PI", "PI-PD": "PI", "SP-PI-PD": "SP-PI",
                            "MSP-PI-PD": "SP-PI-PD", "FSP-PI-PD": "FSP-PI"}
#: structure → the stand-alone structure with its law (a start: the predictor's gains
#: as the stand-alone loop's, an MSP's Kc1 = Kc2 = 0)
STAND_ALONE: dict[str, str] = {"SP-PI": "PI", "FSP-PI": "PI", "SP-PI-PD": "PI-PD",
                               "MSP-PI-PD": "PI-PD", "FSP-PI-PD": "PI-PD"}
#: structure → a structure with the same feedback on y (its optimum a start): with no
#: set-point change the PI-PD's u = −(Kp1 + Kp2 + Ki/s + Kd·s)·y is the PID's with
#: Kp = Kp1 + Kp2 and the same derivative filter (docs/benchmark.md, "Certified optima")
SAME_FEEDBACK: dict[str, str] = {"PI-PD": "PID"}
FloatArray = NDArray[np.float64]
NESTING_TOLERANCE = 1e-9  # relative: a containing structure may not cost more than this
UNSETTLED = 1e-3  # the penalty of an unsettled loop above the base (relative), at most
SCREENED_DRAWS, SCREENED_STARTS = 64, 4  # random controllers per free gain; kept
SCREEN_LIMIT = 5.0  # a random controller costing more than this × the seeds' optimum: dropped
SCREEN_SPREAD = 0.3  # screened starts at least this far apart (``_screened``)


@dataclass(frozen=True)
class Cell:
    """One structure to refine at one objective: what it is tuned for, its seeds'
    results (each seed's gains, all of them; empty: no seed met the constraints), and
    the other experiments in which it must settle too (the criteria's set-point step)."""

    label: str
    structure: Structure
    scenario_label: str
    scenario: Scenario
    objective_label: str
    objective: Objective
    seeds: tuple[Mapping[str, float], ...]
    settle: tuple[Scenario, ...] = ()


@dataclass(frozen=True)
class Certified:
    """A cell's refined optimum: every gain, its cost, the certificate, the starts
    (as ``"seed 1"``, ``"PI's optimum"``), and the gains that ended above the global
    search's box (the box did not decide them)."""

    label: str
    gains: Mapping[str, float]
    fun: float
    certificate: Certificate
    starts: tuple[str, ...]
    beyond_box: tuple[str, ...]


class Settling:
    """An Ms-constrained tuning cost that also counts a loop that has not settled at the
    end of its experiment or of another (|e| there above ``criteria.SETTLED`` of its
    peak: the criteria's set-point step too) as infeasible,
    as the criteria count it a failure: the IAE over a finite horizon rewards a slow,
    small tail, and an optimum that does not settle is not one the benchmark can use.
    Only candidates that are feasible otherwise are simulated again for their trace;
    the Ms constraint stays visible to the local stage's polish (``inner``, ``bound``,
    ``sensitivity``)."""

    def __init__(self, cost: SensitivityConstrainedCost, plant: Plant,
                 structure: Structure, scenarios: Sequence[Scenario]) -> None:
        self.cost, self.inner, self.bound = cost, cost.inner, cost.bound
        self.structure = structure
        self._sims = [Simulator(plant, structure, s) for s in scenarios]

    @property
    def names(self) -> tuple[str, ...]:
        return self.cost.names

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return self.cost.bounds

    def sensitivity(self, free: ArrayLike, *, stable: bool = False) -> FloatArray:
        return self.cost.sensitivity(free, stable=stable)

    def feasible(self, free: ArrayLike) -> NDArray[np.bool_]:
        x = np.atleast_2d(np.asarray(free, dtype=float))
        ok = self.cost.feasible(x)
        if ok.any():
            ok[ok] = self._tail(x[ok]) <= SETTLED
        return ok

    def _tail(self, x: FloatArray) -> FloatArray:
        """|e| at the end of each experiment relative to its peak, the largest (inf:
        not finite)."""
        worst = np.zeros(x.shape[0])
        for sim in self._sims:
            # the trace only: no integrals beyond IAE and ∫|u|, no step-response figures
            out = sim.run(self.structure.expand(x), trace=True, columns=frozenset())
            assert out.y is not None
            e = np.abs(sim.reference()[None, :] - out.y)
            with np.errstate(invalid="ignore", divide="ignore"):
                tail = e[:, -1] / np.maximum(e.max(axis=1), 1e-300)
            worst = np.maximum(worst, np.where(np.isfinite(e).all(axis=1), tail, np.inf))
        return worst

    def below(self, free: FloatArray, thresholds: FloatArray) -> FloatArray:
        x = np.atleast_2d(np.asarray(free, dtype=float))
        values = np.array(self.cost.below(x, thresholds), dtype=float)
        return self._checked(x, values, thresholds)

    def __call__(self, free: ArrayLike, /) -> FloatArray:
        x = np.atleast_2d(np.asarray(free, dtype=float))
        return self._checked(x, np.array(self.cost(x), dtype=float), None)

    def plan(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> Plan[FloatArray]:
        x = np.atleast_2d(np.asarray(free, dtype=float))
        values = np.array((yield from self.cost.plan(x, thresholds)), dtype=float)
        return self._checked(x, values, None if thresholds is None
                             else np.asarray(thresholds, dtype=float))

    def within_bound(self, free: ArrayLike, values: FloatArray) -> FloatArray:
        """The value of candidates known to be within the Ms bound from their inner
        cost's ``values``: only their settling is simulated."""
        x = np.atleast_2d(np.asarray(free, dtype=float))
        return self._checked(x, self.cost.within_bound(x, values), None)

    def infeasibility(self, free: ArrayLike) -> str:
        x = np.atleast_2d(np.asarray(free, dtype=float))
        reason = self.cost.infeasibility(x)
        if reason or self._tail(x)[0] <= SETTLED:
            return reason
        return "the loop has not settled at the experiment's end"

    def _checked(self, x: FloatArray, values: FloatArray, thresholds: FloatArray | None
                 ) -> FloatArray:
        """``values`` with the unsettled feasible candidates (those that matter: below
        their threshold) penalized just above the cost's base, graded by their tail
        (base·(1 + 10⁻³·min(tail, 1))): worse than every feasible candidate, better
        than one with Ms 0.1 % above the bound, so a search from an unsettled start
        descends towards settling within the Ms bound."""
        look = values < self.cost.base
        if thresholds is not None:
            look &= values <= thresholds
        rows = np.flatnonzero(look)
        if rows.size:
            tail = self._tail(x[rows])
            bad = tail > SETTLED
            values[rows[bad]] = self.cost.base * (1.0 + UNSETTLED * np.minimum(tail[bad], 1.0))
        return values


def _order(labels: Sequence[str]) -> list[str]:
    """``labels`` with every contained structure before the one containing it."""
    out: list[str] = []

    def visit(label: str) -> None:
        for before in (CONTAINS.get(label), STAND_ALONE.get(label), SAME_FEEDBACK.get(label)):
            if before is not None and before in labels:
                visit(before)
        if label not in out:
            out.append(label)

    for label in labels:
        visit(label)
    return out


def _seed(plant: Plant, label: str, objective: Objective) -> int:
    """The local stage's random directions: from what the cell is, nothing else."""
    return zlib.crc32(f"{plant}|{label}|{objective.ms_max}|{objective.weights}".encode())


def _screened(cost: Settling, structure: Structure, seed: int, limit: float
              ) -> list[FloatArray]:
    """Up to ``SCREENED_STARTS`` random controllers that meet the cell's constraints
    and cost less than ``limit``, spread out: of ``SCREENED_DRAWS`` per free gain drawn
    uniformly in the local stage's coordinates over the global search's box (one
    batch, abandoned above ``limit``), the cheapest, then each next cheapest at least
    ``SCREEN_SPREAD`` of the box's span (in those coordinates, along some gain) from
    every one kept: starts in other basins than the seeds' (a seed's population
    gathers in one), and than each other's (the cheapest draws crowd into one)."""
    box = np.asarray(structure.bounds, dtype=float)
    scale = SCALE * (box[:, 1] - box[:, 0])
    low, high = portable.arcsinh(box[:, 0] / scale), portable.arcsinh(box[:, 1] / scale)
    draws = np.random.default_rng(seed).uniform(
        low, high, size=(SCREENED_DRAWS * box.shape[0], box.shape[0]))
    x = scale * portable.sinh(draws)
    values = np.asarray(cost.below(x, np.full(x.shape[0], limit)), dtype=float)
    where = draws / (high - low)
    kept: list[int] = []
    for i in np.argsort(values, kind="stable"):
        if len(kept) == SCREENED_STARTS or not values[i] < limit:
            break
        if all(np.abs(where[i] - where[k]).max() >= SCREEN_SPREAD for k in kept):
            kept.append(int(i))
    return [x[i] for i in kept]


def certify_cells(plant: Plant, cells: Sequence[Cell]) -> list[Certified | None]:
    """Each cell's certified optimum (None: no start, or none that the local stage
    brought within the Ms bound and settling, so no controller), in the order given.

    The cells are refined in nesting order and, per structure and experiment, from the
    tightest Ms bound up. Each is refined from its seeds' results and the contained
    structure's optimum; then, separately (so that they can only improve on it), from
    the same structure's optimum at the next tighter bound (which meets this one: a
    looser bound never costs more) and the screened random controllers
    (``_screened``); the better of the two is the cell's optimum."""
    done: dict[tuple[str, str, str], Certified] = {}
    tighter: dict[tuple[str, str], Certified] = {}
    order = _order([c.label for c in cells])
    def rank(cell: Cell) -> tuple[int, float]:
        bound = cell.objective.ms_max
        return order.index(cell.label), math.inf if bound is None else bound

    for cell in sorted(cells, key=rank):
        structure = cell.structure
        names = structure.free_names
        starts = [np.array([g[n] for n in names]) for g in cell.seeds]
        what = [f"seed {k + 1}" for k in range(len(starts))]
        inner = CONTAINS.get(cell.label)
        key = (inner, cell.scenario_label, cell.objective_label) if inner else None
        if key in done:
            starts.append(embedded(dict(done[key].gains), names))
            what.append(f"{inner}'s optimum")
        if not starts:
            continue
        constrained = tuning_cost(plant, structure, cell.scenario, cell.objective)
        assert isinstance(constrained, SensitivityConstrainedCost)
        constrained = replace(constrained, ms_first=True)  # a local search's candidates
        others = tuple(s for s in cell.settle if s != cell.scenario)
        cost = Settling(constrained, plant, structure, (cell.scenario, *others))
        seed = _seed(plant, cell.label, cell.objective)
        result = refine(cost, np.array(starts), seed=seed, keep_upper=False)
        extra = _screened(cost, structure, seed, min(SCREEN_LIMIT * result.fun,
                                                     constrained.base))
        named = [f"screened {k + 1}" for k in range(len(extra))]
        for law in (STAND_ALONE, SAME_FEEDBACK):  # another structure's optimum
            source = (law.get(cell.label), cell.scenario_label, cell.objective_label)
            if source in done:
                extra.insert(0, embedded(dict(done[source].gains), names))
                named.insert(0, f"{source[0]}'s optimum")
        if (cell.label, cell.scenario_label) in tighter:
            extra.insert(0, embedded(dict(tighter[(cell.label, cell.scenario_label)].gains),
                                     names))
            named.insert(0, "the tighter bound's optimum")
        if extra:
            other = refine(cost, np.array(extra), seed=seed + 1, keep_upper=False)
            if other.fun < result.fun:
                result = replace(other, certificate=replace(
                    other.certificate, starts=other.certificate.starts + len(starts)))
                starts, what = extra + starts, named + what
            else:
                starts, what = starts + extra, what + named
        if not result.fun < constrained.base:  # no start reached a feasible, settled loop
            continue
        full = structure.expand(result.x[None, :])[0]
        gains = dict(zip(structure.gain_names, map(float, full), strict=True))
        beyond = tuple(n for n, (_, hi) in zip(names, structure.bounds, strict=True)
                       if gains[n] > hi)
        certified = Certified(cell.label, gains, result.fun, result.certificate, tuple(what),
                              beyond)
        done[(cell.label, cell.scenario_label, cell.objective_label)] = certified
        tighter[(cell.label, cell.scenario_label)] = certified
    return [done.get((c.label, c.scenario_label, c.objective_label)) for c in cells]


def violations(costs: Mapping[str, float]) -> list[tuple[str, str, float]]:
    """(structure, contained one, ratio > 1) for every pair of ``costs`` (label → load
    IAE at one objective; inf: no working controller) where the containing structure
    costs more than the one it contains."""
    out = []
    for outer, inner in CONTAINS.items():
        a, b = costs.get(outer), costs.get(inner)
        if a is None or b is None or not math.isfinite(b):
            continue
        if a > b * (1.0 + NESTING_TOLERANCE):
            out.append((outer, inner, a / b))
    return out


__all__ = ["CONTAINS", "Cell", "Certified", "certify_cells", "violations"]
