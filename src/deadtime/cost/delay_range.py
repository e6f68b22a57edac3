"""Robustness to the true plant delay, as part of what tuning minimizes.

A ``DelayRobustness`` says: the tuned controller must be stable for every true
delay in a range (checked exactly, ``deadtime.analysis.delay_stability``), and
its cost is the worst case (or mean) of F over a grid of delays in that range
and over time-varying delay profiles. The range is absolute (seconds) or
relative to the plant's nominal delay; profiles may give delays in percent of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from deadtime.delay import ConstantDelay, DelayProfile, parse_profile
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario

Aggregate = Literal["max", "mean"]
MAX_GRID = 101


def _bound(text: str, what: str) -> tuple[float, bool]:
    """"−20%" → (−0.2, relative); "4.5" → (4.5, absolute)."""
    t = text.strip()
    relative = t.endswith("%")
    try:
        value = float(t[:-1]) / 100.0 if relative else float(t)
    except ValueError:
        raise DeadtimeError(f"{what}: {text!r} is not a delay such as 4.5 (seconds) or "
                            "-20% (of the nominal delay)") from None
    if not math.isfinite(value):
        raise DeadtimeError(f"{what}: {text!r} must be finite")
    return value, relative


@dataclass(frozen=True)
class DelayRobustness:
    """The delay range a tuned controller must be stable over, and how F counts in it.

    Attributes:
        low, high: the range's ends: seconds, or fractions of the nominal delay θ0
            when ``relative`` (−0.2 and 0.2 for θ0·[0.8, 1.2]).
        relative: whether the ends are relative to θ0.
        grid: delays of the range simulated for the cost, evenly spaced, ends
            included (the nominal delay is added when inside).
        profiles: time-varying delay profiles also simulated (``parse_profile``
            text; delays in % are relative to θ0).
        aggregate: "max" (worst case over the grid and profiles) or "mean".
    """

    low: float
    high: float
    relative: bool = True
    grid: int = 5
    profiles: tuple[str, ...] = field(default=())
    aggregate: Aggregate = "max"

    def __post_init__(self) -> None:
        for name in ("low", "high"):
            if not math.isfinite(getattr(self, name)):
                raise DeadtimeError(f"delay range: {name} must be finite")
        if self.high < self.low:
            raise DeadtimeError(f"delay range {self.describe()} is inverted (low > high)")
        if self.relative and self.low <= -1.0:
            raise DeadtimeError(f"delay range {self.describe()} reaches a delay <= 0: the "
                                "true delay must stay positive")
        if not self.relative and self.low <= 0.0:
            raise DeadtimeError(f"delay range {self.describe()} reaches a delay <= 0: the "
                                "true delay must stay positive")
        if not (isinstance(self.grid, int) and not isinstance(self.grid, bool)
                and 1 <= self.grid <= MAX_GRID):
            raise DeadtimeError(f"delay grid must be an int in [1, {MAX_GRID}], "
                                f"got {self.grid!r}")
        if self.aggregate not in ("max", "mean"):
            raise DeadtimeError(f"aggregate must be 'max' or 'mean', got {self.aggregate!r}")
        object.__setattr__(self, "profiles", tuple(self.profiles))
        for text in self.profiles:
            parse_profile(text, 1.0)  # names a bad profile now, not in a worker

    @classmethod
    def parse(cls, text: str, **options: object) -> DelayRobustness:
        """``"-20%:+20%"`` (relative) or ``"4:6"`` (seconds), both ends alike; ``"20%"``
        or ``"±20%"`` is the symmetric ``"-20%:+20%"``."""
        symmetric = text.strip().lstrip("±")
        if ":" not in text and symmetric.endswith("%"):
            width, _ = _bound(symmetric, "delay range")
            return cls(-abs(width), abs(width), True, **options)  # type: ignore[arg-type]
        low_text, sep, high_text = text.partition(":")
        if not sep or not low_text.strip() or not high_text.strip():
            raise DeadtimeError(f"delay range: expected LOW:HIGH such as -20%:+20% or 4:6, "
                                f"got {text!r}")
        low, rel_low = _bound(low_text, "delay range")
        high, rel_high = _bound(high_text, "delay range")
        if rel_low != rel_high:
            raise DeadtimeError(f"delay range {text!r}: give both ends in % or both in "
                                "seconds")
        return cls(low, high, rel_low, **options)  # type: ignore[arg-type]

    def describe(self) -> str:
        if self.relative:
            return f"{100 * self.low:+g}%:{100 * self.high:+g}%"
        return f"{self.low:g}:{self.high:g} s"

    def bounds(self, nominal: float) -> tuple[float, float]:
        """The range in seconds for a plant of nominal delay θ0."""
        if not self.relative:
            return self.low, self.high
        if nominal <= 0.0:
            raise DeadtimeError("a relative delay range needs a plant with a delay > 0")
        return nominal * (1.0 + self.low), nominal * (1.0 + self.high)

    def delays(self, nominal: float) -> tuple[float, ...]:
        """The grid of the range in seconds, with the nominal delay when inside."""
        low, high = self.bounds(nominal)
        points = np.linspace(low, high, self.grid) if self.grid > 1 else np.array([low])
        values = set(points.tolist())
        if low <= nominal <= high:
            values.add(nominal)
        return tuple(sorted(values))

    def delay_profiles(self, nominal: float) -> tuple[DelayProfile, ...]:
        return tuple(parse_profile(text, nominal) for text in self.profiles)


def delay_cases(plant: Plant, scenario: Scenario, delay_range: DelayRobustness | None = None,
                deltas: Sequence[float] = (), profiles: Sequence[DelayProfile] = ()
                ) -> list[tuple[str, Scenario]]:
    """The other true delays a tuning over delays covered, labelled, as scenarios to show
    it in: the two ends of the delay range (or of the set of delay errors ``deltas``)
    as constant delays, and each delay profile; none for a nominal tuning (the
    response figure of ``deadtime tune``, the app's plots)."""
    theta = plant.delay
    if delay_range is not None:
        ends = list(delay_range.bounds(theta))
        profiles = delay_range.delay_profiles(theta)
    else:
        ends = [theta * (1.0 + min(deltas)), theta * (1.0 + max(deltas))] if deltas else []
    cases = []
    for end in dict.fromkeys(ends):  # unique, in order
        if end != theta:
            share = f" ({100.0 * (end / theta - 1.0):+.0f} %)" if theta > 0.0 else ""
            cases.append((f"θ = {end:.4g} s{share}",
                          replace(scenario, plant_delay=ConstantDelay(end))))
    cases += [(p.describe(), replace(scenario, plant_delay=p)) for p in profiles]
    return cases
