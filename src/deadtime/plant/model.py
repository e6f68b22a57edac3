"""The plant: a rational transfer function G(s) times an input delay e^{-θs}."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

# Coefficients smaller than this (relative to the largest) are treated as exact
# zeros when stripping leading terms; parsers and ss2tf leave such residue.
_ZERO_RTOL = 1e-14


def _as_coefficients(values: ArrayLike, field: str) -> tuple[float, ...]:
    arr = np.atleast_1d(np.asarray(values, dtype=float))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{field} must be a non-empty 1-D sequence of coefficients")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{field} has non-finite coefficients: {arr.tolist()}")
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
            raise ValueError("den is identically zero: G(s) has no denominator")
        if len(num) > len(den):
            raise ValueError(
                f"improper transfer function: numerator degree {len(num) - 1} exceeds "
                f"denominator degree {len(den) - 1}; a physical plant has deg num <= deg den"
            )
        lead = den[0]
        object.__setattr__(self, "num", tuple(c / lead for c in num))
        object.__setattr__(self, "den", tuple(c / lead for c in den))
        delay = float(self.delay)
        if not math.isfinite(delay) or delay < 0.0:
            raise ValueError(f"delay must be finite and >= 0, got {self.delay!r}")
        object.__setattr__(self, "delay", delay)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_tf(cls, num: ArrayLike, den: ArrayLike, delay: float = 0.0) -> Plant:
        """Plant from numerator/denominator coefficients (descending powers)."""
        return cls(tuple(np.atleast_1d(np.asarray(num, float))),
                   tuple(np.atleast_1d(np.asarray(den, float))), delay)

    @classmethod
    def from_ss(
        cls, A: ArrayLike, B: ArrayLike, C: ArrayLike, D: ArrayLike = 0.0, delay: float = 0.0
    ) -> Plant:
        """Plant from a SISO state-space realization (A, B, C, D) and an input delay."""
        from scipy import signal

        a = np.atleast_2d(np.asarray(A, float))
        n = a.shape[0]
        if a.shape != (n, n):
            raise ValueError(f"A must be square, got shape {a.shape}")
        b = np.asarray(B, float).reshape(n, 1) if n else np.zeros((0, 1))
        c = np.asarray(C, float).reshape(1, n) if n else np.zeros((1, 0))
        d = np.asarray(D, float).reshape(1, 1)
        if not all(np.all(np.isfinite(m)) for m in (a, b, c, d)):
            raise ValueError("state-space matrices must be finite")
        num, den = signal.ss2tf(a, b, c, d)
        return cls(tuple(num[0]), tuple(den), delay)

    @classmethod
    def parse(cls, text: str) -> Plant:
        """Plant from an expression such as ``"exp(-5s)/(s+1)^3"`` (see ``parse_plant``)."""
        from deadtime.plant.parser import parse_plant

        return parse_plant(text)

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
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay)

    def step_response(self, t: ArrayLike) -> FloatArray:
        """Exact open-loop unit-step response y(t) in continuous time.

        Uses y(τ) = [C 0]·expm([[A, B], [0, 0]]·τ)·[0; 1] + D, τ = t − θ ≥ 0,
        which needs no invertible A (integrating plants included).
        """
        from scipy.linalg import expm

        times = np.asarray(t, float)
        out = np.zeros_like(times)
        shifted = times - self.delay
        mask = shifted >= 0.0
        n = self.order
        a, b, c, d = self.to_ss()
        if n == 0:
            out[mask] = d
            return out
        aug = np.zeros((n + 1, n + 1))
        aug[:n, :n] = a
        aug[:n, n] = b
        blocks = expm(shifted[mask][:, None, None] * aug[None, :, :])
        out[mask] = blocks[:, :n, n] @ c + d
        return out

    def __str__(self) -> str:
        from deadtime.plant.parser import format_plant

        return format_plant(self)


def plant_from_any(value: Plant | str | Sequence[Sequence[float]]) -> Plant:
    """Accept a Plant, an expression string or a (num, den[, delay]) tuple."""
    if isinstance(value, Plant):
        return value
    if isinstance(value, str):
        return Plant.parse(value)
    parts = tuple(value)
    if len(parts) in (2, 3):
        return Plant.from_tf(*parts)  # type: ignore[arg-type]
    raise TypeError(f"cannot make a Plant from {value!r}")
