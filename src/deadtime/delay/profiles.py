"""Delay profiles θ(t) for the true plant: constant, sine, piecewise-constant steps, random walk.

Semantics (used by the simulator): θ is sampled at every t_k and held over
[t_k, t_{k+1}); over that interval the plant's input is v(t − θ_k), read exactly
(fractional part included) from the history of held inputs. As dt → 0 this
tends to Simulink's Variable Time Delay, v(t − θ(t)); the error is O(dt·|θ'|).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from deadtime import portable
from deadtime.errors import DeadtimeError

FloatArray = NDArray[np.float64]


def _finite(name: str, value: float, *, minimum: float | None = None,
            positive: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise DeadtimeError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise DeadtimeError(f"{name} must be finite, got {value!r}")
    if positive and v <= 0.0:
        raise DeadtimeError(f"{name} must be > 0, got {value!r}")
    if minimum is not None and v < minimum:
        raise DeadtimeError(f"{name} must be >= {minimum:g}, got {value!r}")
    return v


@dataclass(frozen=True)
class DelayProfile:
    """Base: ``values(t)`` gives θ at the sample times t (all ≥ 0)."""

    kind = "profile"

    def values(self, t: FloatArray) -> FloatArray:
        raise NotImplementedError

    @property
    def max_delay(self) -> float:
        raise NotImplementedError

    def describe(self) -> str:
        return self.kind


@dataclass(frozen=True)
class ConstantDelay(DelayProfile):
    """θ(t) = value."""

    value: float

    kind = "constant"

    def __post_init__(self) -> None:
        object.__setattr__(self, "value", _finite("constant delay", self.value, minimum=0.0))

    def values(self, t: FloatArray) -> FloatArray:
        return np.full(np.shape(t), self.value)

    @property
    def max_delay(self) -> float:
        return self.value

    def describe(self) -> str:
        return f"constant θ = {self.value:g} s"


@dataclass(frozen=True)
class SineDelay(DelayProfile):
    """θ(t) = mean + amplitude·sin(2πt/period + phase), with 0 ≤ amplitude ≤ mean."""

    mean: float
    amplitude: float
    period: float
    phase: float = 0.0

    kind = "sine"

    def __post_init__(self) -> None:
        mean = _finite("sine: mean", self.mean, minimum=0.0)
        amplitude = _finite("sine: amplitude", self.amplitude, minimum=0.0)
        if amplitude > mean:
            raise DeadtimeError(f"sine: amplitude ({amplitude:g}) > mean ({mean:g}) would make "
                                "the delay negative")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "amplitude", amplitude)
        object.__setattr__(self, "period", _finite("sine: period", self.period, positive=True))
        object.__setattr__(self, "phase", _finite("sine: phase", self.phase))

    def values(self, t: FloatArray) -> FloatArray:
        if self.amplitude == 0.0:
            return np.full(np.shape(t), self.mean)
        out = self.mean + self.amplitude * portable.sin(2.0 * np.pi * np.asarray(t)
                                                        / self.period + self.phase)
        return np.maximum(out, 0.0)  # round-off at amplitude = mean

    @property
    def max_delay(self) -> float:
        return self.mean + self.amplitude

    def describe(self) -> str:
        return (f"sine θ = {self.mean:g} + {self.amplitude:g}·sin(2πt/{self.period:g}"
                + (f" + {self.phase:g}" if self.phase else "") + ") s")


@dataclass(frozen=True)
class StepsDelay(DelayProfile):
    """Piecewise constant: θ = values[i] from times[i] on; times start at 0 and increase."""

    times: tuple[float, ...]
    values_: tuple[float, ...] = field(metadata={"name": "values"})

    kind = "steps"

    def __post_init__(self) -> None:
        times = tuple(_finite("steps: time", t, minimum=0.0) for t in self.times)
        vals = tuple(_finite("steps: value", v, minimum=0.0) for v in self.values_)
        if not times or len(times) != len(vals):
            raise DeadtimeError("steps: give as many values as times (at least one)")
        if times[0] != 0.0:
            raise DeadtimeError("steps: the first time must be 0 (the delay from the start)")
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise DeadtimeError(f"steps: times must increase, got {list(times)}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values_", vals)

    def values(self, t: FloatArray) -> FloatArray:
        index = np.searchsorted(np.asarray(self.times), np.asarray(t), side="right") - 1
        return np.asarray(self.values_)[np.clip(index, 0, None)]

    @property
    def max_delay(self) -> float:
        return max(self.values_)

    def describe(self) -> str:
        return "steps θ = " + ", ".join(f"{v:g} s from {t:g} s"
                                        for t, v in zip(self.times, self.values_, strict=True))


@dataclass(frozen=True)
class RandomWalkDelay(DelayProfile):
    """A bounded, seeded random walk (networked-control jitter).

    θ starts at ``start``; every ``interval`` seconds it moves by N(0, step²) and
    is reflected into [low, high]; it is held in between.
    """

    start: float
    step: float
    low: float
    high: float
    interval: float = 1.0
    seed: int = 0

    kind = "walk"

    def __post_init__(self) -> None:
        for name in ("start", "step", "low", "high"):
            object.__setattr__(self, name, _finite(f"walk: {name}", getattr(self, name),
                                                   minimum=0.0))
        object.__setattr__(self, "interval", _finite("walk: interval", self.interval,
                                                     positive=True))
        if not self.low <= self.start <= self.high:
            raise DeadtimeError(f"walk: need low <= start <= high, got {self.low:g}, "
                                f"{self.start:g}, {self.high:g}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise DeadtimeError(f"walk: seed must be a non-negative int, got {self.seed!r}")

    def values(self, t: FloatArray) -> FloatArray:
        times = np.asarray(t, dtype=float)
        n = int(np.floor(times.max(initial=0.0) / self.interval)) + 1
        rng = np.random.default_rng(self.seed)
        path = np.empty(n)
        value = self.start
        span = self.high - self.low
        for i in range(n):
            path[i] = value
            value += rng.normal(0.0, self.step)
            if span > 0.0:  # reflect into [low, high]
                value = self.low + abs((value - self.low) % (2 * span))
                if value > self.high:
                    value = 2 * self.high - value
            else:
                value = self.low
        held: FloatArray = path[np.minimum((times / self.interval).astype(np.int64), n - 1)]
        return held

    @property
    def max_delay(self) -> float:
        return self.high

    def describe(self) -> str:
        return (f"random walk θ from {self.start:g} s, step {self.step:g} s every "
                f"{self.interval:g} s, within [{self.low:g}, {self.high:g}] s, seed {self.seed}")


_KINDS: dict[str, type[DelayProfile]] = {
    "sine": SineDelay, "steps": StepsDelay, "walk": RandomWalkDelay, "constant": ConstantDelay,
}


# Parameters that are delays (seconds), which may be given in % of a nominal delay.
_DELAY_PARAMETERS = {"mean", "amplitude", "values", "start", "step", "low", "high", "value"}


def _number(kind: str, key: str, text: str, nominal: float | None) -> float:
    """A parameter value; "N%" is N/100 of the nominal delay, for delay parameters."""
    text = text.strip()
    if text.endswith("%"):
        if key not in _DELAY_PARAMETERS:
            raise DeadtimeError(f"{kind}: {key} cannot be given in % (only delays can)")
        if nominal is None:
            raise DeadtimeError(f"{kind}: {key}={text} is relative to a nominal delay, and "
                                "none is known here; give seconds")
        scale, text = nominal / 100.0, text[:-1]
    else:
        scale = 1.0
    try:
        return float(text) * scale
    except ValueError:
        raise DeadtimeError(f"{kind}: {key}={text!r} is not a number") from None


def parse_profile(text: str, nominal: float | None = None) -> DelayProfile:
    """``"sine:mean=5,amplitude=0.5,period=30"``, ``"steps:times=0;30,values=5;6"``,
    ``"walk:start=5,step=0.1,low=4,high=6,seed=1"``, ``"constant:value=5"``.

    With ``nominal`` (a plant's delay), delay parameters may be given in percent of
    it: ``"sine:mean=100%,amplitude=10%,period=30"`` is θ(1 + 0.1·sin(2πt/30)).
    """
    kind, _, rest = text.strip().partition(":")
    if kind not in _KINDS:
        raise DeadtimeError(f"unknown delay profile {kind!r}; choose one of {', '.join(_KINDS)}")
    fields_: dict[str, object] = {}
    for part in filter(None, (p.strip() for p in rest.split(","))):
        key, sep, value = part.partition("=")
        if not sep:
            raise DeadtimeError(f"{kind}: expected KEY=VALUE, got {part!r}")
        key = key.strip()
        if key in ("times", "values"):
            fields_["values_" if key == "values" else key] = tuple(
                _number(kind, key, v, nominal) for v in value.split(";"))
        elif key == "seed":
            try:
                fields_[key] = int(value)
            except ValueError:
                raise DeadtimeError(f"{kind}: seed must be an int, got {value!r}") from None
        else:
            fields_[key] = _number(kind, key, value, nominal)
    cls = _KINDS[kind]
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(fields_) - allowed)
    if unknown:
        names = sorted(f if f != "values_" else "values" for f in allowed)
        raise DeadtimeError(f"{kind}: unknown parameter(s) {unknown}; it takes {names}")
    try:
        profile: DelayProfile = cls(**fields_)
        return profile
    except TypeError as exc:
        raise DeadtimeError(f"{kind}: missing parameters ({exc})") from None


def profile_from_content(content: Mapping[str, object]) -> DelayProfile:
    """The inverse of a profile's content (``campaign.keys.profile_content``): the
    ``kind`` and every field by its public name, as stored in result.json."""
    kind = content.get("kind")
    if kind not in _KINDS:
        raise DeadtimeError(f"unknown delay profile {kind!r}; choose one of {', '.join(_KINDS)}")
    cls = _KINDS[str(kind)]
    values: dict[str, Any] = {}
    for f in fields(cls):
        name = f.metadata.get("name", f.name)
        if name not in content:
            raise DeadtimeError(f"{kind} delay profile: missing {name!r}")
        value = content[name]
        values[f.name] = tuple(value) if isinstance(value, list) else value
    profile: DelayProfile = cls(**values)
    return profile
