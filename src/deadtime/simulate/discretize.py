"""Exact ZOH discretization of a plant with a fractional input delay.

References:
    Modified z-transform / fractional-delay ZOH: Åström & Wittenmark,
    "Computer-Controlled Systems", 3rd ed., §2.3 (systems with time delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.small_matrices import dot, expm, matvec, vecmat
from deadtime.small_matrices import zoh as _zoh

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


def zoh(a: FloatArray, b: FloatArray, h: float) -> tuple[FloatArray, FloatArray]:
    """(e^{Ah}, ∫_0^h e^{As} ds B) from one matrix exponential of [[A, B], [0, 0]]·h
    (``deadtime.small_matrices``: the same bits on every machine)."""
    phi, gamma = _zoh(np.ascontiguousarray(a, dtype=float),
                      np.ascontiguousarray(b, dtype=float), float(h))
    return phi, gamma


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
        raise DeadtimeError(
            f"closed-loop simulation needs a strictly proper plant or model "
            f"(deg num < deg den); {plant} has direct feed-through"
        )
    theta = plant.delay if delay is None else delay
    a, b, c, _ = plant.to_ss()
    return discretize_system(a, b, c, theta, dt)


def discretize_system(a: FloatArray, b: FloatArray, c: FloatArray, delay: float,
                      dt: float) -> DelayedZOH:
    """``discretize`` of a state-space system C(sI − A)^{-1}B·e^{−θs} (B, C 1-D)."""
    m, tau = split_delay(delay, dt)
    phi, gamma = zoh(a, b, dt)
    if tau == 0.0:
        gamma0, gamma1 = gamma, np.zeros_like(gamma)
    else:
        e_rest, gamma0 = zoh(a, b, dt - tau)
        _, int_tau = zoh(a, b, tau)
        gamma1 = matvec(e_rest, int_tau)
    return DelayedZOH(
        phi=np.ascontiguousarray(phi),
        gamma=gamma,
        gamma0=np.ascontiguousarray(gamma0),
        gamma1=np.ascontiguousarray(gamma1),
        c=np.ascontiguousarray(c),
        ca=vecmat(np.ascontiguousarray(c, dtype=float), np.ascontiguousarray(a, dtype=float)),
        cb=float(dot(np.ascontiguousarray(c, dtype=float), np.ascontiguousarray(b, dtype=float))),
        m=m,
        fractional=tau > 0.0,
    )


@dataclass(frozen=True)
class VaryingDelayZOH:
    """Per-sample Γ0_k, Γ1_k, m_k for a delay θ_k held over [t_k, t_{k+1}).

    Row k is the fractional-delay split of θ_k, exactly as ``DelayedZOH`` does it
    for a constant delay (Γ1 = Γ − Γ0, since Γ0 + Γ1 integrates e^{As}B over dt).
    """

    gamma0: FloatArray  # (S, nx)
    gamma1: FloatArray  # (S, nx)
    m: NDArray[np.int64]  # (S,)
    fractional: NDArray[np.bool_]  # (S,)


def _integral_table(a: FloatArray, b: FloatArray, h: FloatArray) -> FloatArray:
    """W(h) = ∫_0^h e^{As} ds B for many h ∈ [0, dt] at once.

    A Taylor series Σ A^j B h^{j+1}/(j+1)! when ‖A‖h is small (it is for any
    sensible dt), else one batched matrix exponential per distinct h.
    """
    n = a.shape[0]
    norm = float(np.linalg.norm(a, 1)) * float(h.max(initial=0.0))
    if norm <= 0.5:
        out = np.zeros((h.size, n))
        term_vec = b.copy()  # A^j B
        power = h.copy()  # h^{j+1}/(j+1)!
        for j in range(60):
            out += power[:, None] * term_vec[None, :]
            term_vec = matvec(a, term_vec)
            power = power * h / (j + 2)
            if norm ** (j + 2) / math.factorial(j + 2) < 1e-18:
                break
        return out
    unique, inverse = np.unique(h, return_inverse=True)
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = b
    columns = np.array([expm(h_i * aug)[:n, n] for h_i in unique])
    return np.asarray(columns[inverse.reshape(-1)])


def discretize_varying(plant: Plant, dt: float, delays: FloatArray) -> VaryingDelayZOH:
    """The fractional-delay split for every sample's delay θ_k (``delays``, ≥ 0)."""
    discretize(plant, dt)  # same validation as the constant case
    a, b, _, _ = plant.to_ss()
    _, gamma = zoh(a, b, dt)
    theta = np.asarray(delays, dtype=float)
    ratio = theta / dt
    nearest = np.round(ratio)
    exact = np.abs(ratio - nearest) <= _MULTIPLE_TOL * np.maximum(1.0, ratio)
    m = np.where(exact, nearest, np.floor(ratio)).astype(np.int64)
    tau = np.where(exact, 0.0, theta - m * dt)
    gamma0 = _integral_table(a, b, dt - tau)
    gamma0[exact] = gamma
    return VaryingDelayZOH(gamma0=np.ascontiguousarray(gamma0),
                           gamma1=np.ascontiguousarray(gamma[None, :] - gamma0),
                           m=m, fractional=~exact)
