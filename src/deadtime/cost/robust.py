"""Robust costs: one controller scored over a set of scenarios (delay mismatch, varying delay)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.cost.objective import BatchCost, Objective
from deadtime.delay.profiles import ConstantDelay, DelayProfile
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]
Aggregate = Literal["max", "mean"]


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
