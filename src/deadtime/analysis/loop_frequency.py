"""The loop broken at the plant input, at fixed frequencies, for a batch of gains.

With the law of ``deadtime.structures.base`` and r = 0, the controller maps the
measured y to the plant input u. Writing H(s) = kpy + ki/s + kd·D(s) (D = s or
s/(1 + s/N)), Gm the model and θm its delay, the loop gain at the plant input is

    L(s) = [H·Fr (1 + kc2·Gm e^{-θm s}) / Δ + kc2] · G(s) e^{-θs},
    Δ(s) = 1 + H·Gm·(1 − Fr·e^{-θm s}) + kc1·Gm,

Fr the prediction filter of a filtered Smith predictor (1 otherwise), which is
H·G·e^{-θs} for the stand-alone loops (docs/structures.md §5). Every
part but the five law gains is independent of the gains: ``LoopFrequency``
evaluates the parts once per frequency grid, and then L for any number of
candidates costs a few complex multiply-adds per frequency (what Ms-constrained
tuning does once per population). e^{-jωθ} is exact: no Padé approximation.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from deadtime import portable
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure

ComplexArray = NDArray[np.complex128]
FloatArray = NDArray[np.float64]


def derivative(structure: Structure, s: ComplexArray) -> ComplexArray:
    """D(s) of the law's derivative: s (ideal) or s/(1 + s/N) (filtered)."""
    if structure.derivative == "ideal":
        return s
    return portable.divide(s, 1.0 + portable.divide(s, structure.filter_n))


class LoopFrequency:
    """The gain-independent parts of L(jω) of a plant and structure at frequencies ω.

    Attributes:
        plant, structure: the loop.
        omega: the frequencies [rad/s], any shape.

    ``delay_factors`` (e^{-jωθ}, e^{-jωθm}), when given, replace the delays' own
    values at ω (the high-frequency limit of ``deadtime.analysis.practical`` puts
    them anywhere on the unit circle); they broadcast with ω.
    """

    def __init__(self, plant: Plant, structure: Structure, omega: ArrayLike,
                 delay_factors: tuple[ArrayLike, ArrayLike] | None = None) -> None:
        self.plant, self.structure = plant, structure
        self.omega: FloatArray = np.asarray(omega, dtype=float)
        s = (1j * self.omega).astype(np.complex128)
        self._s = s
        self._deriv = derivative(structure, s)
        self._inv_s = portable.divide(1.0, s)  # 1/(jω) = −j/ω
        if delay_factors is None:
            self._g = plant.frequency_response(self.omega)
        else:
            rational = portable.divide(portable.polyval(plant.num, s),
                                       portable.polyval(plant.den, s))
            self._g = portable.multiply(rational, delay_factors[0])
        self._gm: ComplexArray | None = None
        self._dm: ComplexArray | None = None
        self._f: ComplexArray | None = None  # None: Fr = 1
        if structure.uses_predictor:
            model = structure.model_for(plant) or plant
            self._gm = portable.divide(portable.polyval(model.num, s),
                                       portable.polyval(model.den, s))
            self._dm = (portable.delay_factor(self.omega * model.delay)
                        if delay_factors is None
                        else np.broadcast_to(np.asarray(delay_factors[1], np.complex128),
                                             self._g.shape))
            fr = structure.error_filter
            if not fr.is_identity:
                self._f = fr.frequency_response(self.omega)

    def loop(self, gains: ArrayLike, *, pairwise: bool = False) -> ComplexArray:
        """L(jω) for candidates ``gains`` (n, d): (n, *omega.shape), or with ``pairwise``
        (omega of shape (n,)) candidate i at omega[i] only, (n,)."""
        loop: ComplexArray = self._evaluate(gains, pairwise, magnitude=False)
        return loop

    def sensitivity(self, gains: ArrayLike, *, pairwise: bool = False) -> FloatArray:
        """|S(jω)| = 1/|1 + L(jω)|, shaped as ``loop`` (inf where 1 + L = 0)."""
        sens: FloatArray = self._evaluate(gains, pairwise, magnitude=True)
        return sens

    def _evaluate(self, gains: ArrayLike, pairwise: bool, magnitude: bool) -> Any:
        law = self.structure.law_blocks(np.atleast_2d(np.asarray(gains, dtype=float)))
        n = law.kpy.shape[0]
        if pairwise and self.omega.shape != (n,):
            raise ValueError(f"pairwise: omega of shape ({n},) expected, got {self.omega.shape}")
        m = 1 if pairwise else self.omega.size
        values = np.empty((n, m), dtype=float if magnitude else np.complex128)
        gm = self._gm if self._gm is not None else self._g
        dm = self._dm if self._dm is not None else self._g
        f = self._f if self._f is not None else np.ones_like(self._g)

        def per_candidate(v: FloatArray) -> FloatArray:
            return np.ascontiguousarray(v, dtype=float)

        def per_frequency(v: ComplexArray) -> ComplexArray:
            flat = np.broadcast_to(v, self.omega.shape).ravel()
            return np.ascontiguousarray(flat, dtype=np.complex128)

        kernel = _sensitivity_values if magnitude else _loop_values
        kernel(per_candidate(law.kpy), per_candidate(law.ki), per_candidate(law.kd),
               per_candidate(law.kc1), per_candidate(law.kc2), per_frequency(self._inv_s),
               per_frequency(self._deriv), per_frequency(self._g), per_frequency(gm),
               per_frequency(dm), per_frequency(f), self.structure.uses_predictor, pairwise,
               values)
        if pairwise:
            return values[:, 0]
        return values.reshape((n, *self.omega.shape))


@njit(cache=True, error_model="numpy")
def _divide(a, b):  # type: ignore[no-untyped-def]
    """a/b by Smith's algorithm; a zero b gives inf or nan parts, as numpy does (numba's
    own complex division raises)."""
    c, d = b.real, b.imag
    if c == 0.0 and d == 0.0:
        return complex(a.real / abs(c), a.imag / abs(c))
    if abs(c) >= abs(d):
        r = d / c
        den = c + d * r
        return complex((a.real + a.imag * r) / den, (a.imag - a.real * r) / den)
    r = c / d
    den = c * r + d
    return complex((a.real * r + a.imag) / den, (a.imag * r - a.real) / den)


@njit(cache=True, error_model="numpy")
def _loop_at(i, k, kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm, dm, f,  # type: ignore[no-untyped-def]
             predictor):
    """L of candidate i at frequency k: complex products in the written order, compiled
    without fast-math, so the same bits on every machine (numpy's complex loops fuse
    multiply-adds where the CPU has them)."""
    h = kpy[i] + ki[i] * inv_s[k] + kd[i] * deriv[k]
    if not predictor:
        return h * g[k]
    delta = 1.0 + h * gm[k] * (1.0 - f[k] * dm[k]) + kc1[i] * gm[k]  # yf = ym + Fr·(y − ymd)
    return (_divide(h * f[k] * (1.0 + kc2[i] * gm[k] * dm[k]), delta) + kc2[i]) * g[k]


@njit(cache=True, error_model="numpy")
def _loop_values(kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm, dm, f,  # type: ignore[no-untyped-def]
                 predictor, pairwise, out):
    """L (complex ``out``, (n, m)) of candidate i at frequency j of the flattened grid,
    or at its own frequency i when ``pairwise`` (m = 1)."""
    n, m = out.shape
    for i in range(n):
        for j in range(m):
            out[i, j] = _loop_at(i, i if pairwise else j, kpy, ki, kd, kc1, kc2, inv_s,
                                 deriv, g, gm, dm, f, predictor)


@njit(cache=True, error_model="numpy")
def _sensitivity_values(kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm, dm, f,  # type: ignore[no-untyped-def]
                        predictor, pairwise, out):
    """|1/(1 + L)| (real ``out``), as ``_loop_values`` places L, without a division:
    with L = (N/Δ + kc2)·G, 1 + L = (Δ + (N + kc2·Δ)·G)/Δ. (A |1 + L| below ~1e-154 or
    above ~1e154 has a square out of range: |S| is then inf or 0.)"""
    n, m = out.shape
    for i in range(n):
        for j in range(m):
            k = i if pairwise else j
            h = kpy[i] + ki[i] * inv_s[k] + kd[i] * deriv[k]
            if predictor:
                delta = 1.0 + h * gm[k] * (1.0 - f[k] * dm[k]) + kc1[i] * gm[k]
                w = delta + (h * f[k] * (1.0 + kc2[i] * gm[k] * dm[k]) + kc2[i] * delta) * g[k]
                out[i, j] = math.sqrt((delta.real * delta.real + delta.imag * delta.imag)
                                      / (w.real * w.real + w.imag * w.imag))
            else:
                w = 1.0 + h * g[k]
                out[i, j] = 1.0 / math.sqrt(w.real * w.real + w.imag * w.imag)

