"""Ms-constrained tuning: any tuning cost, kept to controllers with Ms ≤ a bound.

Practitioners compare tunings at a stated robustness, the maximum sensitivity
Ms = max_ω |1/(1 + L(jω))| (Åström & Hägglund's AMIGO work; Garpinger, Hägglund &
Åström 2014; Grimholt & Skogestad 2018 compare at Ms = 1.4, 1.6, 2.0).
``SensitivityConstrainedCost`` wraps a ``TuningCost`` (``BatchCost``,
``RobustCost``, ``GuaranteedRobustCost``) and adds the constraint: Ms at the
nominal delay, exact (``deadtime.analysis.sensitivity``), of a loop that is
stable there (checked exactly, ``delay_coverage`` at θ0; Ms of an unstable loop
means nothing).

Its values, with ``base`` the objective's bound on every bounded F
(``Objective.penalty_base``) — docs/robustness.md, "Ms-constrained tuning":

* a controller that meets the constraint: its F from the wrapped cost (< base);
* one that is bounded in the wrapped cost but has Ms above the bound, or is
  unstable at θ0: base·(1 + min(1 − bound/Ms, 0.999)) ∈ [base, 2·base), graded by
  how far Ms is above the bound (an unstable loop counts as Ms = ∞);
* one the wrapped cost already penalizes (diverged, or not stable over a required
  delay range; values in [base, 3·base)): that penalty + base, so it ranks below
  every candidate of the two kinds above.

With ``ms_first`` and thresholds below base (``below``: only a feasible candidate can
win), a candidate whose Ms is above the bound is graded by its Ms without the stability
check: any
value above its threshold will do (benchmarks/README.md, "The constrained cost's
checks in the order that decides").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.analysis.sensitivity import Sensitivity
from deadtime.cost.joint import CoverageCall, Plan, run_plan
from deadtime.cost.protocol import TuningCost
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]


@dataclass
class SensitivityLog:
    """How many candidates were checked for Ms and how many exceeded the bound."""

    checked: int = 0
    above: int = 0


@dataclass(frozen=True)
class SensitivityConstrainedCost:
    """A tuning cost with the constraint Ms ≤ ``bound`` (see the module docstring).

    Attributes:
        inner: the cost whose F the feasible candidates get.
        plant, structure: the nominal loop (Ms is at the plant's own delay).
        bound: the largest Ms allowed (> 1).
        base: the bound on the inner cost's bounded values (its penalty base).
        stability_known: the inner cost already guarantees stability at θ0 for
            every candidate it gives a value below ``base`` (a required delay
            range that contains θ0), so the exact check at θ0 is skipped.
        ms_first: under thresholds below base, Ms before the stability check (see
            the module docstring): for a local search, whose candidates are mostly
            stable; a global search's are often unstable, and their Ms would cost
            more than the checks it spares.
    """

    inner: TuningCost
    plant: Plant
    structure: Structure
    bound: float
    base: float
    stability_known: bool = False
    ms_first: bool = False
    log: SensitivityLog = field(default_factory=SensitivityLog, compare=False)
    _sensitivity: Sensitivity = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.bound) and self.bound > 1.0):
            raise DeadtimeError(f"the Ms bound must be a finite number > 1, got {self.bound!r}")
        object.__setattr__(self, "_sensitivity", Sensitivity(self.plant, self.structure))

    @property
    def names(self) -> tuple[str, ...]:
        return self.inner.names

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return self.inner.bounds

    def __call__(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> FloatArray:
        return run_plan(self.plan(free, thresholds))

    def below(self, free: FloatArray, thresholds: FloatArray) -> FloatArray:
        """``__call__`` with thresholds (``TuningCost``)."""
        return run_plan(self.plan(free, thresholds))

    def plan(self, free: ArrayLike, thresholds: ArrayLike | None = None) -> Plan[FloatArray]:
        """The value of each candidate (see the module docstring), as a plan.

        With ``thresholds``, the inner cost may abandon a candidate: its value is
        then above its threshold, which stays true after the shift (the inner
        cost's thresholds are mapped into its own scale for that)."""
        x = np.atleast_2d(np.asarray(free, dtype=float))
        inner_thr = None
        if thresholds is not None:
            thr = np.asarray(thresholds, dtype=float)
            # below base: the same comparisons; above it, every bounded inner value
            # may still win (so none is abandoned: thresholds >= base), and a
            # penalized one wins only below thr - base
            inner_thr = np.where(thr < self.base, thr, np.maximum(thr - self.base, self.base))
        values = np.array((yield from self.inner.plan(x, inner_thr)), dtype=float)
        out = np.where(values >= self.base, values + self.base, values)
        bounded = np.flatnonzero(values < self.base)
        if thresholds is not None:  # an abandoned one's value is above its threshold
            bounded = bounded[values[bounded] <= np.asarray(inner_thr)[bounded]]
        if bounded.size:
            # under a threshold below base every penalized value is above it, whatever
            # Ms it has: such a candidate needs its stability checked only within the bound
            any_above = (None if thresholds is None or not self.ms_first else
                         np.broadcast_to(np.asarray(thresholds, dtype=float),
                                         (x.shape[0],))[bounded] < self.base)
            ms = yield from self._ms_plan(x[bounded], any_above)
            above = ms > self.bound
            out[bounded[above]] = self.penalty(ms[above])
            self.log.checked += int(bounded.size)
            self.log.above += int(above.sum())
        return out

    def within_bound(self, free: ArrayLike, values: FloatArray) -> FloatArray:
        """The value of candidates known to be stable at θ0 with Ms ≤ bound, from their
        inner cost's ``values`` (``plan`` without its simulations)."""
        values = np.asarray(values, dtype=float)
        out: FloatArray = np.where(values >= self.base, values + self.base, values)
        return out

    def _ms_plan(self, x: FloatArray, any_above: NDArray[np.bool_] | None = None
                 ) -> Plan[FloatArray]:
        """Ms of candidates (free gains), inf for one unstable at θ0. ``any_above``: the
        candidates for which any Ms above the bound will do (``plan``: they cannot beat
        their thresholds then, stable or not): their Ms comes first, and only those
        within the bound are checked for stability, so one above it keeps its Ms even
        if its loop is unstable."""
        full = self.structure.expand(x)
        n = x.shape[0]
        ms = np.full(n, np.inf)
        early = (np.zeros(n, dtype=bool) if any_above is None or self.stability_known
                 else any_above)
        if early.any():
            ms[early] = self._sensitivity.peak(full[early]).ms
        check = ~early | (ms <= self.bound)
        stable = check.copy()
        if not self.stability_known and check.any():
            theta = self.plant.delay
            coverage = yield CoverageCall(self.plant, self.structure, full[check], theta, theta)
            stable[check] = coverage.share == 1.0
        ms[check & ~stable] = np.inf
        if (late := stable & ~early).any():
            ms[late] = self._sensitivity.peak(full[late]).ms
        return ms

    def penalty(self, ms: FloatArray) -> FloatArray:
        """What a bounded candidate with Ms above the bound costs (see the module)."""
        with np.errstate(divide="ignore"):
            excess = np.minimum(1.0 - self.bound / ms, 0.999)
        out: FloatArray = self.base * (1.0 + excess)
        return out

    def sensitivity(self, free: ArrayLike, *, stable: bool = False) -> FloatArray:
        """Ms of each candidate (inf: unstable at the nominal delay). ``stable``: the
        candidates are known to be stable there (each within a finite-difference step
        of a loop with a finite Ms, whose Nyquist curve such a step cannot move across
        −1), so the exact check is skipped."""
        x = np.atleast_2d(np.asarray(free, dtype=float))
        if stable:
            ms: FloatArray = self._sensitivity.peak(self.structure.expand(x)).ms
            return ms
        return run_plan(self._ms_plan(x))

    def feasible(self, free: ArrayLike) -> NDArray[np.bool_]:
        """The inner cost's constraints, stability at θ0 and Ms ≤ bound."""
        x = np.atleast_2d(np.asarray(free, dtype=float))
        ok = self.inner.feasible(x)
        if ok.any():
            ok[ok] = self.sensitivity(x[ok]) <= self.bound
        return ok

    def infeasibility(self, free: ArrayLike) -> str:
        """Why a run found no controller: the inner cost's reason, or the best Ms."""
        x = np.atleast_2d(np.asarray(free, dtype=float))
        reason = self.inner.infeasibility(x)
        if reason:
            return reason
        ms = float(self.sensitivity(x)[0])
        if np.isinf(ms):
            return (f"no {self.structure.key} controller found with Ms <= {self.bound:g}: the "
                    "best one found is unstable at the nominal delay")
        return (f"no {self.structure.key} controller found with Ms <= {self.bound:g}: the "
                f"best one found has Ms = {ms:.4g}")
