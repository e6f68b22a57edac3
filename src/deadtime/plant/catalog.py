"""Named plants: the paper's G1–G3 and the usual low-order families."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.plant.parser import parse_plant


def _check_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise DeadtimeError(f"{name} must be finite and > 0, got {value!r}")


def fopdt(gain: float, time_constant: float, delay: float) -> Plant:
    """First order plus dead time: K e^{-θs}/(T s + 1)."""
    _check_positive("time_constant", time_constant)
    return Plant((gain,), (time_constant, 1.0), delay)


def sopdt(gain: float, t1: float, t2: float, delay: float) -> Plant:
    """Second order plus dead time: K e^{-θs}/((T1 s + 1)(T2 s + 1))."""
    _check_positive("t1", t1)
    _check_positive("t2", t2)
    return Plant((gain,), tuple(np.polymul([t1, 1.0], [t2, 1.0])), delay)


def integrating(gain: float, delay: float, time_constant: float = 0.0) -> Plant:
    """Integrating plant K e^{-θs}/s, or K e^{-θs}/(s (T s + 1)) when T > 0."""
    den = (1.0, 0.0) if time_constant == 0.0 else (time_constant, 1.0, 0.0)
    if time_constant < 0.0:
        raise DeadtimeError(f"time_constant must be >= 0, got {time_constant!r}")
    return Plant((gain,), den, delay)


def unstable_fopdt(gain: float, time_constant: float, delay: float) -> Plant:
    """Open-loop unstable first order plus dead time: K e^{-θs}/(T s − 1)."""
    _check_positive("time_constant", time_constant)
    return Plant((gain,), (time_constant, -1.0), delay)


# The paper's three test processes (eqs. 2–4).
G1 = Plant((1.0,), (1.0, 2.0, 1.0), 4.0)
G2 = Plant((1.0,), (1.0, 3.0, 3.0, 1.0), 5.0)
G3 = Plant((1.0,), tuple(np.polymul(np.polymul([1.0, 1.0], [0.25, 1.0]), [0.125, 1.0])), 5.0)

_NAMED: dict[str, Callable[[], Plant]] = {
    "G1": lambda: G1,
    "G2": lambda: G2,
    "G3": lambda: G3,
}

PAPER_PLANTS: dict[str, Plant] = {"G1": G1, "G2": G2, "G3": G3}


def catalog_names() -> tuple[str, ...]:
    return tuple(_NAMED)


def get_plant(spec: str) -> Plant:
    """A catalog name (``"G1"``, ``"G2"``, ``"G3"``) or a plant expression."""
    key = spec.strip()
    if key.upper() in _NAMED:
        return _NAMED[key.upper()]()
    return parse_plant(key)
