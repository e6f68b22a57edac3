"""The plant: a rational transfer function G(s) times an input delay e^{-θs}.

Three ways to build one, and only these: ``Plant(num, den, delay)`` from
coefficients (descending powers of s), ``Plant.from_ss(A, B, C, D, delay)`` from
a state-space realization, and ``deadtime.plant.get_plant(text)`` from a catalog
name (``"G2"``) or an expression (``"exp(-5s)/(s+1)^3"``, see
``deadtime.plant.parser``). ``str(plant)`` is an expression that parses back to
the same plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime import portable
from deadtime.errors import DeadtimeError

FloatArray = NDArray[np.float64]

# Coefficients smaller than this (relative to the largest) are treated as exact
# zeros when stripping leading terms; parsers and ss2tf leave such residue.
_ZERO_RTOL = 1e-14


def _as_coefficients(values: ArrayLike, field: str) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise DeadtimeError(f"{field} must be a non-empty 1-D sequence of coefficients")
    if not np.all(np.isfinite(arr)):
        raise DeadtimeError(f"{field} has non-finite coefficients: {arr.tolist()}")
    scale = float(np.max(np.abs(arr)))
    if scale == 0.0:
        return (0.0,)
    nonzero = np.flatnonzero(np.abs(arr) > _ZERO_RTOL * scale)
    return tuple(float(v) for v in arr[nonzero[0] :])


@dataclass(frozen=True)
class Plant:
    """A SISO plant G(s)·e^{-θs} with a rational, proper G.

    Coefficients are in descending powers of s; the denominator is stored
    monic. The delay is any finite θ ≥ 0 (it need not be a multiple of the
    simulation step).

    Attributes:
        num: numerator coefficients of G(s), highest power first.
        den: denominator coefficients of G(s), highest power first, monic.
        delay: input dead time θ in seconds.
    """

    num: tuple[float, ...]
    den: tuple[float, ...]
    delay: float = 0.0

    def __post_init__(self) -> None:
        num = _as_coefficients(self.num, "num")
        den = _as_coefficients(self.den, "den")
        if den == (0.0,):
            raise DeadtimeError("den is identically zero: G(s) has no denominator")
        if len(num) > len(den):
            raise DeadtimeError(
                f"improper transfer function: numerator degree {len(num) - 1} exceeds "
                f"denominator degree {len(den) - 1}; a physical plant has deg num <= deg den"
            )
        lead = den[0]
        object.__setattr__(self, "num", tuple(c / lead for c in num))
        object.__setattr__(self, "den", tuple(c / lead for c in den))
        delay = float(self.delay)
        if not math.isfinite(delay) or delay < 0.0:
            raise DeadtimeError(f"delay must be finite and >= 0, got {self.delay!r}")
        object.__setattr__(self, "delay", delay)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_ss(
        cls, A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike = 0.0, delay: float = 0.0
    ) -> Plant:
        """Plant from a SISO state-space realization (A, B, C, D) and an input delay."""
        from scipy import signal

        a = np.atleast_2d(np.asarray(A, float))
        n = a.shape[0]
        if a.shape != (n, n):
            raise DeadtimeError(f"A must be square, got shape {a.shape}")
        b = np.asarray(B, float).reshape(n, 1) if n else np.zeros((0, 1))
        c = np.asarray(C, float).reshape(1, n) if n else np.zeros((1, 0))
        d = np.asarray(D, float).reshape(1, 1)
        if not all(np.all(np.isfinite(m)) for m in (a, b, c, d)):
            raise DeadtimeError("state-space matrices must be finite")
        num, den = signal.ss2tf(a, b, c, d)
        return cls(tuple(num[0]), tuple(den), delay)

    def with_delay(self, delay: float) -> Plant:
        """The same G(s) with another delay."""
        return replace(self, delay=delay)

    # ------------------------------------------------------------------ properties
    @property
    def order(self) -> int:
        """Number of poles of G(s)."""
        return len(self.den) - 1

    @property
    def strictly_proper(self) -> bool:
        return len(self.num) < len(self.den) or self.num == (0.0,)

    @property
    def dc_gain(self) -> float:
        """G(0); ±inf for a plant with a pole at the origin."""
        if self.den[-1] == 0.0:
            return math.copysign(math.inf, self.num[-1]) if self.num[-1] else math.nan
        return self.num[-1] / self.den[-1]

    @property
    def poles(self) -> NDArray[np.complexfloating[Any, Any]] | NDArray[np.floating[Any]]:
        return np.roots(self.den)

    @property
    def is_stable(self) -> bool:
        """True when every pole of G has a strictly negative real part."""
        return bool(self.order == 0 or np.all(np.real(self.poles) < 0.0))

    def to_ss(self) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """A controllable-canonical realization (A, B, C, D) of G(s), B and C as 1-D."""
        n = self.order
        den = np.asarray(self.den)
        num = np.zeros(n + 1)
        num[n + 1 - len(self.num) :] = self.num
        d = float(num[0])
        # Remove the direct feed-through so that C acts on the strictly proper rest.
        rest = num[1:] - d * den[1:]
        a = np.zeros((n, n))
        if n:
            a[0, :] = -den[1:]
            a[1:, :-1] = np.eye(n - 1)
        b = np.zeros(n)
        if n:
            b[0] = 1.0
        return a, b, rest.copy(), d

    def frequency_response(self, omega: ArrayLike) -> NDArray[np.complex128]:
        """G(jω)·e^{-jωθ}, exact in the delay."""
        w = np.asarray(omega, float)
        s = 1j * w
        rational = portable.divide(portable.polyval(self.num, s), portable.polyval(self.den, s))
        return portable.multiply(rational, portable.delay_factor(w * self.delay))

    def step_response(self, t: ArrayLike) -> FloatArray:
        """Exact open-loop unit-step response y(t) in continuous time.

        Uses y(τ) = [C 0]·expm([[A, B], [0, 0]]·τ)·[0; 1] + D, τ = t − θ ≥ 0,
        which needs no invertible A (integrating plants included), in a fixed order of
        operations (``deadtime.small_matrices``).
        """
        from deadtime.small_matrices import step_values

        times = np.asarray(t, float)
        out = np.zeros_like(times)
        shifted = times - self.delay
        mask = shifted >= 0.0
        n = self.order
        a, b, c, d = self.to_ss()
        if n == 0:
            out[mask] = d
            return out
        def f64(m: ArrayLike) -> FloatArray:
            return np.ascontiguousarray(m, dtype=float)

        out[mask] = step_values(f64(a), f64(b), f64(c), float(d), f64(shifted[mask]))
        return out

    def __str__(self) -> str:
        return format_plant(self)


def _number(value: float) -> str:
    text = repr(value)
    return text[:-2] if text.endswith(".0") else text


def _format_poly(coefs: tuple[float, ...]) -> str:
    degree = len(coefs) - 1
    text = ""
    for i, c in enumerate(coefs):
        if c == 0.0:
            continue
        power = degree - i
        mono = "" if power == 0 else ("s" if power == 1 else f"s^{power}")
        mag = abs(c)
        body = mono if (mono and mag == 1.0) else f"{_number(mag)}*{mono}" if mono else _number(mag)
        if not text:
            text = f"-{body}" if c < 0 else body
        else:
            text += f" - {body}" if c < 0 else f" + {body}"
    return text or "0"


def format_plant(plant: Plant) -> str:
    """Render a plant as an expression that :func:`parse_plant` reads back exactly."""
    num = _format_poly(plant.num)
    if len(plant.num) > 1 or num.startswith("-"):
        num = f"({num})"
    den = _format_poly(plant.den)
    text = num if den == "1" else f"{num}/({den})"
    if plant.delay:
        delay = f"exp(-{_number(plant.delay)}*s)"
        text = delay + text[1:] if text.startswith("1/") else f"{delay}*{text}"
    return text
