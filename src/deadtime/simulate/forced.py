"""The open-loop response of a plant to a sampled input held between samples.

y_k = C x_k, x_{k+1} = Φ x_k + Γ0 v_{k−m} + Γ1 v_{k−m−1}: the exact
discretization of ``deadtime.simulate.discretize`` for a zero-order-hold input
and a fractional delay θ = m·dt + τ, from rest (v = 0 before the first sample).
Identification runs it for every trial model, so the whole of it (the
controllable canonical form, the matrix exponentials of the augmented
[[A, B], [0, 0]] by scaling and squaring of a Taylor series, the recursion) is
compiled.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.discretize import split_delay
from deadtime.small_matrices import expm, matmul, zoh

FloatArray = NDArray[np.float64]

@njit(cache=True)
def _companion(den):  # type: ignore[no-untyped-def]
    """A of the controllable canonical form of a monic den: x0' = −Σ a_j x_j, x_i' = x_{i−1}
    (x_{n−1} is the lowest derivative, the others its derivatives up to n − 1)."""
    n = den.shape[0] - 1
    a = np.zeros((n, n))
    for j in range(n):
        a[0, j] = -den[j + 1]
    for i in range(1, n):
        a[i, i - 1] = 1.0
    return a


@njit(cache=True)
def _respond(num, den, m, tau, dt, v):  # type: ignore[no-untyped-def]
    """num, den: descending coefficients, den monic of degree n > deg num."""
    n = den.shape[0] - 1
    a = _companion(den)
    b = np.zeros(n)
    b[0] = 1.0
    c = np.zeros(n)
    for j in range(num.shape[0]):
        c[n - num.shape[0] + j] = num[j]
    phi, gamma = zoh(a, b, dt)
    if tau == 0.0:
        g0 = gamma
        g1 = np.zeros(n)
    else:
        rest, g0 = zoh(a, b, dt - tau)
        _, part = zoh(a, b, tau)
        g1 = np.zeros(n)
        for i in range(n):
            for j in range(n):
                g1[i] += rest[i, j] * part[j]
    x = np.zeros(n)
    nxt = np.zeros(n)
    y = np.empty(v.shape[0])
    for k in range(v.shape[0]):
        out = 0.0
        for i in range(n):
            out += c[i] * x[i]
        y[k] = out
        v0 = v[k - m] if k >= m else 0.0
        v1 = v[k - m - 1] if k >= m + 1 else 0.0
        for i in range(n):
            s = g0[i] * v0 + g1[i] * v1
            for j in range(n):
                s += phi[i, j] * x[j]
            nxt[i] = s
        for i in range(n):
            x[i] = nxt[i]
    return y


def forced_response(plant: Plant, v: ArrayLike, dt: float) -> FloatArray:
    """y at t_k = k·dt of ``plant`` driven from rest by v_k held over [t_k, t_{k+1}).

    Raises:
        DeadtimeError: the plant is not strictly proper.
    """
    return forced_response_tf(np.asarray(plant.num), np.asarray(plant.den), plant.delay, v, dt)


def forced_response_tf(num: FloatArray, den: FloatArray, delay: float, v: ArrayLike,
                       dt: float) -> FloatArray:
    """``forced_response`` of num/den·e^{−θs} (descending coefficients), no Plant built."""
    u = np.ascontiguousarray(v, dtype=np.float64)
    if u.ndim != 1:
        raise DeadtimeError("the input must be one sequence of samples")
    den = np.trim_zeros(np.asarray(den, dtype=np.float64), "f")
    num = np.trim_zeros(np.asarray(num, dtype=np.float64), "f")
    if den.size < 2 or num.size >= den.size:
        raise DeadtimeError("a forced response needs a strictly proper plant (deg num < deg den)")
    m, tau = split_delay(delay, dt)
    return _respond(np.ascontiguousarray(num / den[0]),  # type: ignore[no-any-return]
                    np.ascontiguousarray(den / den[0]), m, tau, float(dt), u)


@njit(cache=True)
def _free(den, dt, samples):  # type: ignore[no-untyped-def]
    """The n free responses w_i(t_k) of den(d/dt) w = 0 from the unit initial states."""
    n = den.shape[0] - 1
    phi = expm(_companion(den) * dt)
    x = np.eye(n)
    out = np.empty((samples, n))
    for k in range(samples):
        for i in range(n):
            out[k, i] = x[n - 1, i]  # w is the last state; the others its derivatives
        x = matmul(phi, x)
    return out


def free_responses(den: FloatArray, dt: float, samples: int) -> FloatArray:
    """A basis (samples, n) of the output's free motion for a denominator of degree n.

    Whatever the numerator, the output of num/den from an initial state (with the
    input held at its steady value) is a combination of these n columns: the
    solutions of den(d/dt) w = 0, sampled every dt.
    """
    den = np.trim_zeros(np.asarray(den, dtype=np.float64), "f")
    if den.size < 2:
        raise DeadtimeError("a free response needs a denominator of degree >= 1")
    return _free(np.ascontiguousarray(den / den[0]), float(dt), int(samples))  # type: ignore[no-any-return]

