"""A filtered Smith predictor on an unstable model, realized as one stable system.

The controller's feedback is yf = Fr·y + S·u with S = Gn − Fr·Gn·e^{−Ls}. Simulated
as written — the model and its delayed copy apart — an unstable pole p of Gn is a
mode of the controller whatever Fr. When Fr(p)·e^{−Lp} = 1 (the unstable rule's β,
``tuning.rules.fsp_filter_unstable``) S has no pole at p, and splits into parts that
are each stable (Normey-Rico & Camacho 2007, §6.4; docs/structures.md §4b):

    Gn = Gu + Gs,  Fr·Gn = Hu + Hs   (Gu, Hu: the poles with Re > 0),
    S  = Gs − Hs·e^{−Ls} + [Gu − Hu·e^{−Ls}],

and the bracket, with Gu = Cu(sI − Au)^{-1}Bu and Hu = Cu(sI − Au)^{-1}e^{Au L}Bu
(what the cancellation means), has the impulse response Cu·e^{Au t}·Bu on [0, L)
and nothing after: a finite impulse response. Everything here is exact for an
input held over each sample: Gs on the current input, Hs on the input delayed by L
(the fractional-delay ZOH), the FIR as integrals of its kernel over each sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import schur, solve_sylvester

from deadtime.plant.model import Plant
from deadtime.simulate.discretize import split_delay, zoh
from deadtime.small_matrices import dot, matmul, matvec
from deadtime.structures.filters import UNSTABLE, PredictionFilter, cancelled_poles

FloatArray = NDArray[np.float64]


def _series(model: Plant, fr: PredictionFilter) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(A, B, C) of Fr·Gn: the model's canonical states, then Fr's driven by its output."""
    a, b, c, _ = model.to_ss()
    af, bf, cf, df = fr.state_space()
    n, nf = a.shape[0], af.shape[0]
    big = np.zeros((n + nf, n + nf))
    big[:n, :n] = a
    big[n:, :n] = np.outer(bf, c)
    big[n:, n:] = af
    return big, np.concatenate([b, np.zeros(nf)]), np.concatenate([df * c, cf])


def _split(a: FloatArray, b: FloatArray, c: FloatArray,
           ) -> tuple[tuple[FloatArray, FloatArray, FloatArray], tuple[FloatArray, ...]]:
    """(unstable part, stable part) of C(sI − A)^{-1}B, each (A, B, C): an ordered real
    Schur form, decoupled by the Sylvester equation of its off-diagonal block."""
    t, z, k = schur(a, output="real", sort=lambda re, im: re > UNSTABLE)
    t11, t12, t22 = t[:k, :k], t[:k, k:], t[k:, k:]
    x = solve_sylvester(t11, -t22, -t12)  # T11·X − X·T22 = −T12
    bz, cz = z.T @ b, c @ z
    unstable = (t11, bz[:k] - x @ bz[k:], cz[:k])
    stable = (t22, bz[k:], cz[k:] + cz[:k] @ x)
    return unstable, stable


@dataclass(frozen=True)
class StablePredictor:
    """S = Gs − Hs·e^{−Ls} + FIR as the kernel runs it: one stable system M =
    diag(Gs, Hs) whose copy on the current input gives Gs·u (output ``c_now``) and
    whose copy on the delayed input gives Hs·u(t − L) (output ``c_delayed``), and the
    FIR's unstable kernel Cu·e^{Au t}·Bu on [0, L).

    Attributes:
        a, b: M's state matrix (block diagonal) and input vector.
        c_now, c_delayed: the outputs read from the two copies ([Cs, 0] and [0, Ch]).
        fir_a, fir_b, fir_c: Au, Bu, Cu.
        delay: L, the model's delay.
    """

    a: FloatArray
    b: FloatArray
    c_now: FloatArray
    c_delayed: FloatArray
    fir_a: FloatArray
    fir_b: FloatArray
    fir_c: FloatArray
    delay: float

    @property
    def order(self) -> int:
        return int(self.a.shape[0])

    def taps(self, dt: float) -> FloatArray:
        """The FIR's weights for held inputs: tap j multiplies u_{k−1−j} in yf_k,
        ∫ over [j·dt, (j+1)·dt] of Cu·e^{Au t}·Bu (the last over [m·dt, L] when L is not
        a multiple of dt): m or m + 1 taps for L = m·dt + τ."""
        m, tau = split_delay(self.delay, dt)
        step, gamma = zoh(self.fir_a, self.fir_b, dt)
        out = np.empty(m + (1 if tau > 0.0 else 0))
        power = np.eye(self.fir_a.shape[0])  # e^{Au·j·dt}
        c = np.ascontiguousarray(self.fir_c, dtype=float)
        for j in range(m):
            out[j] = dot(c, matvec(power, gamma))
            power = matmul(step, power)
        if tau > 0.0:
            out[m] = dot(c, matvec(power, zoh(self.fir_a, self.fir_b, tau)[1]))
        return out


def stable_predictor(model: Plant, fr: PredictionFilter) -> StablePredictor | None:
    """The stable realization of S for an unstable model whose poles Fr cancels, or
    None when the predictor needs none (a model without unstable poles) or cannot have
    one (``cancelled_poles`` is 0)."""
    if not cancelled_poles(model, fr):
        return None
    a, b, c, _ = model.to_ss()
    (au, bu, cu), (a_s, b_s, c_s) = _split(a, b, c)
    _, (a_h, b_h, c_h) = _split(*_series(model, fr))
    ns, nh = a_s.shape[0], a_h.shape[0]
    big = np.zeros((ns + nh, ns + nh))
    big[:ns, :ns] = a_s
    big[ns:, ns:] = a_h
    return StablePredictor(
        a=big, b=np.concatenate([b_s, b_h]),
        c_now=np.concatenate([c_s, np.zeros(nh)]), c_delayed=np.concatenate([np.zeros(ns), c_h]),
        fir_a=au, fir_b=bu, fir_c=cu, delay=float(model.delay))
