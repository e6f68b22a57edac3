"""Exact ZOH discretization of a plant with a fractional input delay.

References:
    Modified z-transform / fractional-delay ZOH: Åström & Wittenmark,
    "Computer-Controlled Systems", 3rd ed., §2.3 (systems with time delay).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from deadtime.plant.model import Plant

FloatArray = NDArray[np.float64]

# θ/dt within this of an integer is treated as an exact multiple of dt.
_MULTIPLE_TOL = 1e-9


@dataclass(frozen=True)
class DelayedZOH:
    """x_{k+1} = Φ x_k + Γ0 v_{k−m} + Γ1 v_{k−m−1}, y_k = C x_k, for θ = m·dt + τ.

    Attributes:
        phi: Φ = e^{A dt}.
        gamma: Γ = ∫_0^dt e^{As} ds B (the delay-free input matrix).
        gamma0: ∫_0^{dt−τ} e^{As} ds B.
        gamma1: e^{A(dt−τ)} ∫_0^τ e^{As} ds B.
        c: output row C.
        ca, cb: C·A and C·B, for the exact output derivative dy/dt = CA x + CB v.
        m: whole samples of delay.
        fractional: True when τ > 0 (then the input seen at t_k is v_{k−m−1}).
    """

    phi: FloatArray
    gamma: FloatArray
    gamma0: FloatArray
    gamma1: FloatArray
    c: FloatArray
    ca: FloatArray
    cb: float
    m: int
    fractional: bool


def _zoh(a: FloatArray, b: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """(e^{Ah}, ∫_0^h e^{As} ds B) from one matrix exponential of [[A, B], [0, 0]]."""
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    block = expm(aug * h)
    return block[:n, :n], block[:n, n].copy()


def split_delay(delay: float, dt: float) -> tuple[int, float]:
    """θ = m·dt + τ with 0 ≤ τ < dt; τ is exactly 0 for multiples of dt."""
    ratio = delay / dt
    nearest = round(ratio)
    if abs(ratio - nearest) <= _MULTIPLE_TOL * max(1.0, ratio):
        return int(nearest), 0.0
    m = int(np.floor(ratio))
    return m, delay - m * dt


def discretize(plant: Plant, dt: float, delay: float | None = None) -> DelayedZOH:
    """Discretize G(s)e^{-θs} exactly for a ZOH input (θ = plant.delay unless given).

    Raises:
        ValueError: the plant is biproper (direct feed-through would close an
            algebraic loop in feedback) or has no states.
    """
    if not plant.strictly_proper or plant.order == 0:
        raise ValueError(
            f"closed-loop simulation needs a strictly proper plant or model "
            f"(deg num < deg den); {plant} has direct feed-through"
        )
    theta = plant.delay if delay is None else delay
    a, b, c, _ = plant.to_ss()
    m, tau = split_delay(theta, dt)
    phi, gamma = _zoh(a, b, dt)
    if tau == 0.0:
        gamma0, gamma1 = gamma, np.zeros_like(gamma)
    else:
        e_rest, gamma0 = _zoh(a, b, dt - tau)
        _, int_tau = _zoh(a, b, tau)
        gamma1 = e_rest @ int_tau
    return DelayedZOH(
        phi=np.ascontiguousarray(phi),
        gamma=gamma,
        gamma0=np.ascontiguousarray(gamma0),
        gamma1=np.ascontiguousarray(gamma1),
        c=np.ascontiguousarray(c),
        ca=np.ascontiguousarray(c @ a),
        cb=float(c @ b),
        m=m,
        fractional=tau > 0.0,
    )
