"""Weighted objectives and the batch cost an optimizer consumes."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.cost.delay_range import DelayRobustness
from deadtime.cost.joint import KernelCall, Plan, Pool, run_plan
from deadtime.cost.metrics import METRIC_NAMES, Metrics, evaluate_metrics
from deadtime.cost.protocol import Unconstrained
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.batch import KernelOutput
from deadtime.simulate.kernel import IAE, IAU, ISE, ISU, ITAE, ITSE
from deadtime.simulate.scenario import Scenario
from deadtime.simulate.simulator import Abandon, Simulator
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]

# Metrics that are kernel integrals, by their accumulator column.
ACCUMULATED = {"iae": IAE, "ise": ISE, "itae": ITAE, "itse": ITSE, "iau": IAU, "isu": ISU}


@dataclass(frozen=True)
class Objective:
    """F = Σ w_m · metric_m; the paper's F = w1·IAE + w2·∫|u| by default (eq. 19–21).

    Attributes:
        weights: metric name → weight (names from ``METRIC_NAMES``).
        delay_range: when set, tuning minimizes the worst case (or mean) of F over
            true delays in a range and delay profiles, and only controllers whose
            exact stability interval covers the range are simulated
            (``deadtime.cost.robust.GuaranteedRobustCost``). ``BatchCost`` itself
            always scores the one scenario it is given.
        ms_max: when set, tuning keeps only controllers whose maximum sensitivity
            Ms (at the nominal delay, exact) is at most this bound; one above it
            costs a graded penalty above every controller that meets it
            (``deadtime.cost.sensitivity.SensitivityConstrainedCost``). Like the
            range, ``BatchCost`` ignores it.
    """

    weights: Mapping[str, float] = field(default_factory=lambda: {"iae": 1.0, "iau": 1.0})
    delay_range: DelayRobustness | None = None
    ms_max: float | None = None

    def __post_init__(self) -> None:
        clean: dict[str, float] = {}
        for name, w in dict(self.weights).items():
            if name not in METRIC_NAMES:
                raise DeadtimeError(f"unknown metric {name!r}; choose from "
                                    f"{', '.join(METRIC_NAMES)}")
            w = float(w)
            if not math.isfinite(w) or w < 0.0:
                raise DeadtimeError(f"weight of {name} must be finite and >= 0, got {w!r}")
            if w:
                clean[name] = w
        if not clean:
            raise DeadtimeError("an objective needs at least one positive weight")
        object.__setattr__(self, "weights", clean)
        if self.ms_max is not None:
            bound = float(self.ms_max)
            if not (math.isfinite(bound) and bound > 1.0):
                raise DeadtimeError(f"ms_max must be a finite number > 1 (Ms >= 1 for every "
                                    f"loop with a proper controller), got {self.ms_max!r}")
            object.__setattr__(self, "ms_max", bound)

    @classmethod
    def paper(cls, w1: float = 1.0, w2: float = 1.0,
              delay_range: DelayRobustness | None = None,
              ms_max: float | None = None) -> Objective:
        """The seed paper's F = w1·∫|e| dt + w2·∫|u| dt."""
        return cls({"iae": w1, "iau": w2}, delay_range, ms_max)

    def penalty_base(self, scenario: Scenario) -> float:
        """An upper bound of F for any candidate that stays within the divergence bound.

        With |y|, |u| ≤ B the error is at most E = B + |r|, so e.g. IAE ≤ E·T.
        Diverged candidates cost between this and twice this, so they always
        rank below every candidate that stayed bounded.
        """
        big = scenario.signal_bound
        err = big + abs(scenario.reference)
        horizon = scenario.t_final
        bounds = {
            "iae": err * horizon, "ise": err**2 * horizon,
            "itae": err * horizon**2 / 2, "itse": err**2 * horizon**2 / 2,
            "iau": big * horizon, "isu": big**2 * horizon,
            "overshoot": 100.0 * (big / max(abs(scenario.reference), 1e-300) + 1.0),
            "rise_time": horizon, "settling_time": horizon,
        }
        return sum(w * bounds[name] for name, w in self.weights.items())

    def combine(self, result: Metrics | KernelOutput, scenario: Scenario,
                base: float | None = None) -> FloatArray:
        """F for every candidate; diverged ones get a finite penalty graded by how early.

        ``result``: the candidates' ``Metrics``, or straight the kernel's output when F
        needs only its integrals (``uses_accumulators_only``: the same sums in the same
        order, without building Metrics). ``base`` is ``penalty_base(scenario)``,
        passed in by callers that cache it.
        """
        if isinstance(result, KernelOutput):
            acc = result.acc
            diverged = result.div_step >= 0
            diverged_at = np.where(diverged, result.div_step * scenario.dt, np.nan)
            total = np.zeros(acc.shape[0])
            for name, w in self.weights.items():
                total += w * acc[:, ACCUMULATED[name]]
        else:
            diverged, diverged_at = result.diverged, result.diverged_at
            total = np.zeros_like(result.iae)
            for name, w in self.weights.items():
                value = getattr(result, name)
                if name in ("rise_time", "settling_time"):
                    # a rise that never reaches 90 % counts as the whole horizon
                    value = np.where(np.isnan(value), scenario.t_final, value)
                total += w * value
        if not diverged.any():
            return total
        if base is None:
            base = self.penalty_base(scenario)
        return _penalize(total, diverged, diverged_at, scenario, base)

    @property
    def abandoning(self) -> tuple[NDArray[np.int64], FloatArray]:
        """The integral terms of F (accumulator columns and weights, in F's order): their
        running sum is a lower bound of F at every step, which early abandoning uses."""
        terms = [(ACCUMULATED[name], w) for name, w in self.weights.items()
                 if name in ACCUMULATED]
        return (np.array([c for c, _ in terms], dtype=np.int64),
                np.array([w for _, w in terms], dtype=float))

    @property
    def uses_accumulators_only(self) -> bool:
        """True when F needs only the kernel's integrals (no step-response figures)."""
        return all(name in ACCUMULATED for name in self.weights)

    @property
    def columns(self) -> frozenset[int] | None:
        """The kernel's accumulator columns F needs (None: every output), so that a
        simulation for F alone skips the rest (``Simulator.run``)."""
        if not self.uses_accumulators_only:
            return None
        return frozenset(ACCUMULATED[name] for name in self.weights)


def _penalize(total: FloatArray, diverged: NDArray[np.bool_], diverged_at: FloatArray,
              scenario: Scenario, base: float) -> FloatArray:
    """Replace F of diverged candidates by base·(2 − t_div/T): earlier is worse."""
    if not diverged.any():
        return total
    at = np.where(diverged, diverged_at, scenario.t_final)
    early = 1.0 - at / scenario.t_final
    return np.where(diverged, base * (1.0 + early), total)


@dataclass
class AbandonLog:
    """What early abandoning saved: candidates simulated with a threshold, how many were
    abandoned, and the candidate-steps run against those a full run would take."""

    candidates: int = 0
    abandoned: int = 0
    steps_run: int = 0
    steps_full: int = 0

    def count(self, n: int, stop_step: NDArray[np.int64], steps: int) -> None:
        stopped = stop_step >= 0
        abandoned = int(np.count_nonzero(stopped))
        self.candidates += n
        self.abandoned += abandoned
        self.steps_run += (n * steps if not abandoned  # (the usual case, without numpy)
                           else int(np.where(stopped, stop_step + 1, steps).sum()))
        self.steps_full += n * steps

    def merge(self, other: AbandonLog) -> None:
        for name in ("candidates", "abandoned", "steps_run", "steps_full"):
            setattr(self, name, getattr(self, name) + getattr(other, name))

    @property
    def saved(self) -> float:
        """The share of candidate-steps not simulated."""
        return 1.0 - self.steps_run / self.steps_full if self.steps_full else 0.0


@dataclass(frozen=True)
class BatchCost(Unconstrained):
    """Maps free gains X (n, d_free) to costs (n,): what every optimizer minimizes.

    Picklable; the discretized loop is built once at construction.
    """

    plant: Plant
    structure: Structure
    scenario: Scenario = field(default_factory=Scenario)
    objective: Objective = field(default_factory=Objective)
    log: AbandonLog = field(default_factory=lambda: AbandonLog(), repr=False, compare=False)
    _sim: Simulator = field(init=False, repr=False, compare=False)
    _base: float = field(init=False, repr=False, compare=False)
    _abandoning: tuple[NDArray[np.int64], FloatArray] = field(init=False, repr=False,
                                                              compare=False)
    # the objective's kernel outputs and whether they are integrals only, built once
    # (a sequential optimizer's run asks for them at every evaluation)
    _columns: frozenset[int] | None = field(init=False, repr=False, compare=False)
    _integrals_only: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.scenario.reference == 0.0 and any(
            name in self.objective.weights for name in ("overshoot", "rise_time", "settling_time")
        ):
            raise DeadtimeError("overshoot, rise and settling time need a non-zero reference step")
        object.__setattr__(self, "_sim", Simulator(self.plant, self.structure, self.scenario))
        object.__setattr__(self, "_base", self.objective.penalty_base(self.scenario))
        object.__setattr__(self, "_abandoning", self.objective.abandoning)
        object.__setattr__(self, "_columns", self.objective.columns)
        object.__setattr__(self, "_integrals_only", self.objective.uses_accumulators_only)

    @property
    def names(self) -> tuple[str, ...]:
        return self.structure.free_names

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return self.structure.bounds

    @property
    def dim(self) -> int:
        return len(self.names)

    @property
    def simulator(self) -> Simulator:
        """The discretized loop it simulates (built once)."""
        return self._sim

    @property
    def columns(self) -> frozenset[int] | None:
        """The kernel outputs its F reads (``Objective.columns``; None: all)."""
        return self._columns

    @property
    def integrals_only(self) -> bool:
        """Whether its F comes from the kernel's integrals alone (no Metrics)."""
        return self._integrals_only

    def metrics(self, free: ArrayLike) -> Metrics:
        return evaluate_metrics(self._sim, self.structure.expand(np.atleast_2d(free)))

    def below(self, free: FloatArray, thresholds: FloatArray) -> FloatArray:
        """``__call__`` with thresholds (``TuningCost``)."""
        return self.evaluate(free, thresholds)[0]

    def __call__(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> FloatArray:
        """F of every candidate (n, d_free) → (n,).

        With ``thresholds`` (n,), a candidate whose running cost passes its threshold
        is abandoned: its value is then a lower bound of its F, above the threshold,
        which is all an optimizer comparing against that threshold needs. The
        others are exact, and equal to a call without thresholds.
        """
        return self.evaluate(free, thresholds)[0]

    def evaluate(self, free: ArrayLike,
                 thresholds: ArrayLike | None = None) -> tuple[FloatArray, NDArray[np.bool_]]:
        """``__call__``, and which candidates were abandoned (their value a lower bound):
        ``scored_plan`` run on its own."""
        return run_plan(self.scored_plan(free, thresholds))

    def plan(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> Plan[FloatArray]:
        """``__call__`` as a plan (``deadtime.cost.joint``): its kernel call can be merged
        with other costs' calls on the same loop."""
        values, _ = yield from self.scored_plan(free, thresholds)
        return values

    def scored_plan(self, free: ArrayLike, thresholds: ArrayLike | None = None,
                    pool: Pool = Pool.FULL) -> Plan[tuple[FloatArray, NDArray[np.bool_]]]:
        """``evaluate`` as a plan (its kernel call in ``pool``, see ``KernelCall``)."""
        abandon = self.abandon(thresholds)
        out = yield KernelCall(self._sim, self.structure.expand(np.atleast_2d(free)),
                               abandon=abandon, pool=pool, columns=self._columns)
        return self.score(out, abandon is not None)

    def abandon(self, thresholds: ArrayLike | None) -> Abandon | None:
        """The kernel's early-abandoning arguments for these thresholds (None: none)."""
        if thresholds is None:
            return None
        columns, weights = self._abandoning
        return Abandon(np.asarray(thresholds, dtype=float), columns, weights)

    def score(self, out: KernelOutput, abandoning: bool,
              count: bool = True) -> tuple[FloatArray, NDArray[np.bool_]]:
        """F of the candidates of a kernel run of this cost's loop, and which were
        abandoned (run with thresholds): their value is the running cost, a lower
        bound of F above the threshold. ``count``: add them to this cost's ``log``."""
        value = self.objective.combine(out if self._integrals_only
                                       else Metrics.from_kernel(out, self._sim),
                                       self.scenario, self._base)
        n = out.acc.shape[0]
        stopped = np.zeros(n, dtype=bool)
        if abandoning and out.stop_step is not None:
            stopped = out.stop_step >= 0
            if count:
                self.log.count(n, out.stop_step, self.scenario.steps + 1)
            if stopped.any():
                columns, weights = self._abandoning
                lower = np.zeros(n)
                for c, w in zip(columns, weights, strict=True):
                    lower += w * out.acc[:, c]
                value = np.where(stopped, lower, value)
        return value, stopped
