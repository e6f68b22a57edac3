"""The filter Fr of a filtered Smith predictor, on the prediction error y − Pn·u.

Fr is a proper, stable rational filter with Fr(0) = 1 (so that a constant load is
rejected without offset); ``Fr = 1`` is the classical Smith predictor. The usual
forms are (1 + βs)/(1 + Tf·s)^n, n = 1 or 2 (Normey-Rico & Camacho), built by
``lead_lag``; any other proper rational filter by ``PredictionFilter(num, den)``.

References:
    J. E. Normey-Rico, E. F. Camacho, "Control of Dead-time Processes", Springer
    2007, §5.3 (the filtered Smith predictor) and §5.4 (its tuning);
    "Unified approach for robust dead-time compensator design", J. Process Control
    19 (2009) 38–47.
"""

from __future__ import annotations

import cmath
import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from deadtime import portable
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant

FloatArray = NDArray[np.float64]


def _trimmed(coefficients: tuple[float, ...], what: str) -> tuple[float, ...]:
    values = [float(c) for c in coefficients]
    if not values or not all(math.isfinite(c) for c in values):
        raise DeadtimeError(f"prediction filter: the {what} must be finite numbers, got "
                            f"{coefficients!r}")
    while len(values) > 1 and values[0] == 0.0:
        values.pop(0)
    return tuple(values)


def _canonical(c: float) -> float:
    return float(f"{c:.12g}")


@dataclass(frozen=True)
class PredictionFilter:
    """Fr(s) = num(s)/den(s), coefficients in descending powers of s.

    Attributes:
        num, den: numerator and denominator; deg num ≤ deg den, den stable,
            num(0)/den(0) = 1.
    """

    num: tuple[float, ...] = (1.0,)
    den: tuple[float, ...] = (1.0,)

    def __post_init__(self) -> None:
        num, den = _trimmed(self.num, "numerator"), _trimmed(self.den, "denominator")
        if den == (0.0,):
            raise DeadtimeError("prediction filter: the denominator is zero")
        if len(num) > len(den):
            raise DeadtimeError("prediction filter: Fr must be proper (deg num <= deg den), "
                                f"got degrees {len(num) - 1} and {len(den) - 1}")
        if den[-1] == 0.0 or abs(num[-1] / den[-1] - 1.0) > 1e-12:
            raise DeadtimeError("prediction filter: Fr(0) must be 1 (a filter of another "
                                "static gain leaves an offset under a constant load), got "
                                f"{num[-1] / den[-1] if den[-1] else math.inf:g}")
        poles = np.roots(den) if len(den) > 1 else np.zeros(0)
        if np.any(np.real(poles) >= 0.0):
            raise DeadtimeError(f"prediction filter: Fr must be stable, its poles are "
                                f"{np.round(poles, 6).tolist()}")
        # normalized to den(0) = 1 (so num(0) = 1 too, and Fr = 1 is ((1.0,), (1.0,))),
        # to 12 significant digits: one filter written two ways ("(1+1.4s)/(1+0.6s)" is
        # parsed monic, 2.333.../1.666...) is one filter, one campaign run
        scale = den[-1]
        object.__setattr__(self, "num", tuple(_canonical(c / scale) for c in num))
        object.__setattr__(self, "den", tuple(_canonical(c / scale) for c in den))

    @property
    def order(self) -> int:
        return len(self.den) - 1

    @property
    def is_identity(self) -> bool:
        """Fr = 1: the classical Smith predictor."""
        return self.order == 0

    def frequency_response(self, omega: FloatArray) -> NDArray[np.complex128]:
        s = 1j * np.asarray(omega, dtype=float)
        return portable.divide(portable.polyval(self.num, s), portable.polyval(self.den, s))

    def state_space(self) -> tuple[FloatArray, FloatArray, FloatArray, float]:
        """(A, B, C, D) in controllable canonical form (empty for Fr = 1)."""
        n = self.order
        den = np.array(self.den) / self.den[0]  # monic
        num = np.zeros(n + 1)
        num[n + 1 - len(self.num):] = np.array(self.num) / self.den[0]
        d = float(num[0])
        c = (num[1:] - d * den[1:])[::-1].copy()  # for states x1 .. xn (x_{i+1} = x_i')
        a = np.eye(n, k=1)  # x_i' = x_{i+1}, and the last row from the denominator
        b = np.zeros(n)
        if n:
            a[-1, :] = -den[1:][::-1]
            b[-1] = 1.0
        return a, b, c, d

    def describe(self) -> str:
        if self.is_identity:
            return "Fr = 1"

        def poly(p: tuple[float, ...]) -> str:
            terms = []
            for k, coefficient in enumerate(p):
                power = len(p) - 1 - k
                if coefficient == 0.0:
                    continue
                s = "" if power == 0 else ("s" if power == 1 else f"s^{power}")
                terms.append(f"{coefficient:.4g}" + (f"·{s}" if s else ""))
            return " + ".join(terms) or "0"

        return f"Fr = ({poly(self.num)})/({poly(self.den)})"


IDENTITY = PredictionFilter()


def lead_lag(beta: float, tf: float, order: int = 1) -> PredictionFilter:
    """(1 + β·s)/(1 + Tf·s)^order, order 1 or 2 (the FSP rules' filters)."""
    if order not in (1, 2):
        raise DeadtimeError(f"prediction filter: order must be 1 or 2, got {order!r}")
    if not (math.isfinite(tf) and tf > 0.0):
        raise DeadtimeError(f"prediction filter: Tf must be finite and > 0, got {tf!r}")
    if not math.isfinite(beta):
        raise DeadtimeError(f"prediction filter: β must be finite, got {beta!r}")
    den = (tf, 1.0) if order == 1 else (tf * tf, 2.0 * tf, 1.0)
    return PredictionFilter((beta, 1.0), den)


# A model pole is unstable when Re p > this (the internal-stability check's threshold).
UNSTABLE = 1e-12
# Fr cancels p when |Fr(p)·e^{−Lp} − 1| is below this; the realization then drops the
# remaining term of S at p, (Fr(p)e^{−Lp} − 1)·Gu-residue, relatively this small.
CANCELLATION_TOL = 1e-6


def cancellation_errors(model: Plant, fr: PredictionFilter) -> NDArray[np.float64]:
    """|Fr(p)·e^{−Lp} − 1| for each unstable pole p of the model (empty: none)."""
    poles = np.asarray(model.poles, dtype=complex)
    bad = poles[poles.real > UNSTABLE]
    delay = np.array([cmath.exp(-model.delay * p) for p in bad], dtype=np.complex128)
    value = portable.multiply(portable.divide(portable.polyval(fr.num, bad),
                                              portable.polyval(fr.den, bad)), delay)
    return portable.absolute(value - 1.0)


@functools.lru_cache(maxsize=256)  # per stability check of a batch; both are frozen values
def cancelled_poles(model: Plant, fr: PredictionFilter) -> int:
    """How many unstable poles of the model Fr cancels in S, all or none: 0 when the
    model has none, when Fr = 1, when one is repeated or when Fr misses one."""
    if fr.is_identity or model.order == 0:
        return 0
    errors = cancellation_errors(model, fr)
    poles = np.asarray(model.poles, dtype=complex)
    bad = poles[poles.real > UNSTABLE]
    if not errors.size or np.any(errors > CANCELLATION_TOL):
        return 0
    gaps = np.abs(bad[:, None] - bad[None, :]) + np.eye(bad.size)
    if np.any(gaps < 1e-6 * max(1.0, float(np.max(np.abs(bad))))):
        return 0  # repeated: the cancellation would need Fr's derivatives too
    return int(bad.size)
