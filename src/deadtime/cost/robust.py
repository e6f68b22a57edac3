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
    delay_coverage,
    stability_interval,
    stable_fractions,
)
from deadtime.cost.delay_range import Aggregate
from deadtime.cost.objective import BatchCost, Objective
from deadtime.delay.profiles import ConstantDelay, DelayProfile
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class RobustCost:
    """Aggregates the costs (n,) of several BatchCosts over the same free gains.

    Attributes:
        members: the scenario costs, all with the same structure (same gains).
        aggregate: "max" (worst case) or "mean".
    """

    members: tuple[BatchCost, ...]
    aggregate: Aggregate = "max"

    def __post_init__(self) -> None:
        if not self.members:
            raise DeadtimeError("a robust cost needs at least one scenario")
        if self.aggregate not in ("max", "mean"):
            raise DeadtimeError(f"aggregate must be 'max' or 'mean', got {self.aggregate!r}")
        names = {m.names for m in self.members}
        if len(names) != 1:
            raise DeadtimeError("every scenario of a robust cost must tune the same gains")
        object.__setattr__(self, "members", tuple(self.members))

    @property
    def names(self) -> tuple[str, ...]:
        return self.members[0].names

    @property
    def bounds(self) -> list[tuple[float, float]]:
        return self.members[0].bounds

    @property
    def structure(self) -> Structure:
        return self.members[0].structure

    def each(self, free: ArrayLike) -> FloatArray:
        """Costs per scenario, shape (scenarios, n)."""
        return np.array([m(free) for m in self.members])

    def __call__(self, free: ArrayLike) -> FloatArray:
        per = self.each(free)
        out: FloatArray = per.max(axis=0) if self.aggregate == "max" else per.mean(axis=0)
        return out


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

    def __post_init__(self) -> None:
        robustness = self.objective.robustness
        if robustness is None:
            raise DeadtimeError("a guaranteed robust cost needs an objective with a delay range")
        low, high = robustness.bounds(self.plant.delay)
        if low <= 0.0:
            raise DeadtimeError(f"delay range {robustness.describe()} reaches a delay <= 0 "
                                f"for θ0 = {self.plant.delay:g} s")
        nominal = replace(self.objective, robustness=None)
        scenarios = [replace(self.scenario, plant_delay=ConstantDelay(d))
                     for d in robustness.delays(self.plant.delay)]
        scenarios += [replace(self.scenario, plant_delay=p)
                      for p in robustness.delay_profiles(self.plant.delay)]
        members = tuple(BatchCost(self.plant, self.structure, sc, nominal) for sc in scenarios)
        object.__setattr__(self, "_members", RobustCost(members, robustness.aggregate))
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

    def __call__(self, free: ArrayLike) -> FloatArray:
        x = np.atleast_2d(np.asarray(free, dtype=float))
        coverage = delay_coverage(self.plant, self.structure, self.structure.expand(x),
                                  *self._range)
        share = coverage.share
        out = self.penalty(coverage)
        covered = share == 1.0
        if covered.any():
            out[covered] = self._members(x[covered])
        self.log.evaluated += len(x)
        self.log.rejected += int((~covered).sum())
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
