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
from collections.abc import Callable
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
        shape = self.omega.shape
        w = self.omega.ravel()
        model = (structure.model_for(plant) or plant) if structure.uses_predictor else None
        # the delays' factors through the C library (portable); the rational parts
        # compiled, operation for operation as portable's polyval, divide, multiply
        if delay_factors is None:
            plant_factor = portable.delay_factor(w * plant.delay)
            model_factor = (portable.delay_factor(w * model.delay) if model is not None
                            else plant_factor)
        else:
            plant_factor, model_factor = (
                np.ascontiguousarray(np.broadcast_to(np.asarray(z, np.complex128), shape)).ravel()
                for z in delay_factors)
        fr = structure.error_filter if model is not None else None
        filtered = fr is not None and not fr.is_identity
        empty = np.zeros(1)

        def coefficients(p: object) -> FloatArray:
            return np.ascontiguousarray(np.asarray(p, dtype=float))

        self._filtered = filtered
        self._coefficients = (
            coefficients(plant.num), coefficients(plant.den), float(plant.delay),
            coefficients(model.num) if model is not None else empty,
            coefficients(model.den) if model is not None else empty,
            float(model.delay) if model is not None else 0.0,
            coefficients(fr.num) if filtered and fr is not None else empty,
            coefficients(fr.den) if filtered and fr is not None else empty)
        num, den, _, mnum, mden, _, fnum, fden = self._coefficients
        parts = np.empty((5, w.size), dtype=np.complex128)
        _frequency_parts(w, plant_factor, num, den, mnum, mden, fnum, fden,
                         structure.derivative == "ideal", float(structure.filter_n),
                         model is not None, filtered, parts)
        self._inv_s, self._deriv, self._g = (parts[k].reshape(shape) for k in range(3))
        self._gm: ComplexArray | None = None
        self._dm: ComplexArray | None = None
        self._f: ComplexArray | None = None  # None: Fr = 1
        if model is not None:
            self._gm = parts[3].reshape(shape)
            self._dm = np.asarray(model_factor).reshape(shape)
            if filtered:
                self._f = parts[4].reshape(shape)
        # the kernels' per-frequency arrays, flattened once (every call passes them)
        gm = self._gm if self._gm is not None else self._g
        dm = self._dm if self._dm is not None else self._g
        f = self._f if self._f is not None else np.ones_like(self._g)
        self._per_frequency = tuple(
            np.ascontiguousarray(np.broadcast_to(v, shape).ravel(), dtype=np.complex128)
            for v in (self._inv_s, self._deriv, self._g, gm, dm, f))

    def loop(self, gains: ArrayLike, *, pairwise: bool = False) -> ComplexArray:
        """L(jω) for candidates ``gains`` (n, d): (n, *omega.shape), or with ``pairwise``
        (omega of shape (n,)) candidate i at omega[i] only, (n,)."""
        loop: ComplexArray = self._evaluate(gains, pairwise, magnitude=False)
        return loop

    def sensitivity(self, gains: ArrayLike, *, pairwise: bool = False) -> FloatArray:
        """|S(jω)| = 1/|1 + L(jω)|, shaped as ``loop`` (inf where 1 + L = 0)."""
        sens: FloatArray = self._evaluate(gains, pairwise, magnitude=True)
        return sens

    def sensitivity_peak(self, gains: ArrayLike, *, law: tuple[FloatArray, ...] | None = None
                         ) -> tuple[FloatArray, NDArray[np.int64]]:
        """Per candidate, the largest |S| over the (flattened) frequencies and the first
        index where it is, nan counted as inf: ``sensitivity`` followed by that
        reduction, the same bits, without the (n, m) array in between. ``law``: the
        candidates' ``law(gains)``, if computed already."""
        args = self._arguments(gains, law)
        n = args[0].shape[0]
        peak, index = np.empty(n), np.empty(n, dtype=np.int64)
        kernel: Callable[..., None] = _sensitivity_peaks
        kernel(*args, self.structure.uses_predictor, np.empty(self.omega.size), peak, index)
        return peak, index

    def zoom_peak(self, gains: ArrayLike, a: FloatArray, b: FloatArray, points: int,
                  levels: int, *, law: tuple[FloatArray, ...] | None = None
                  ) -> tuple[FloatArray, FloatArray]:
        """Per candidate i, the largest |S| over [a[i], b[i]] (log10 ω) by ``levels``
        zooms of ``points`` samples, each on the bracket of the previous level's best
        sample and its neighbours: (|S|, its log10 ω), (-inf, the middle) where no
        sample beats -inf. Only the loop's coefficients are taken from this object (its
        own frequencies are not used): each sample's parts are those ``__init__``
        computes, the delays' factors and 10^x the C library's, in compiled code.
        ``law``: as ``sensitivity_peak``'s."""
        gains_law = self.law(gains) if law is None else law
        n = gains_law[0].shape[0]
        best, where = np.empty(n), np.empty(n)
        kernel: Callable[..., None] = _zoom_peaks
        kernel(*gains_law, *self._coefficients, self.structure.derivative == "ideal",
               float(self.structure.filter_n), self.structure.uses_predictor, self._filtered,
               np.ascontiguousarray(a, dtype=float), np.ascontiguousarray(b, dtype=float),
               np.linspace(0.0, 1.0, points), levels, 10.0, best, where)
        return best, where

    def law(self, gains: ArrayLike) -> tuple[FloatArray, ...]:
        """The law's five gains (kpy, ki, kd, kc1, kc2) per candidate, as the kernels
        take them: computed once, they may be passed to several calls (``law=``)."""
        law = self.structure.law_blocks(np.atleast_2d(np.asarray(gains, dtype=float)))
        return tuple(np.ascontiguousarray(v, dtype=float)
                     for v in (law.kpy, law.ki, law.kd, law.kc1, law.kc2))

    def _arguments(self, gains: ArrayLike, law: tuple[FloatArray, ...] | None = None
                   ) -> tuple[Any, ...]:
        """The kernels' arrays: the law's five gains per candidate (``law``, or from
        ``gains``), then the parts (1/s, D, G, Gm, e^{-sθm}, Fr) per flattened
        frequency."""
        return (*(self.law(gains) if law is None else law), *self._per_frequency)

    def _evaluate(self, gains: ArrayLike, pairwise: bool, magnitude: bool) -> Any:
        args = self._arguments(gains)
        n = args[0].shape[0]
        if pairwise and self.omega.shape != (n,):
            raise ValueError(f"pairwise: omega of shape ({n},) expected, got {self.omega.shape}")
        m = 1 if pairwise else self.omega.size
        values = np.empty((n, m), dtype=float if magnitude else np.complex128)
        kernel: Callable[..., None] = _sensitivity_values if magnitude else _loop_values
        kernel(*args, self.structure.uses_predictor, pairwise, values)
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


@njit(cache=True)
def _times(a, b):  # type: ignore[no-untyped-def]
    """a·b as ``portable.multiply``: (ac − bd) + (ad + bc)j, each product rounded."""
    return complex(a.real * b.real - a.imag * b.imag, a.real * b.imag + a.imag * b.real)


@njit(cache=True)
def _plus(a, c):  # type: ignore[no-untyped-def]
    """a + c for a real c, as numpy adds it (c + 0j: the imaginary part gets + 0.0)."""
    return complex(a.real + c, a.imag + 0.0)


@njit(cache=True)
def _polyval(p, s):  # type: ignore[no-untyped-def]
    """``portable.polyval``: Horner's rule from y = 0, y = y·s + c."""
    y = complex(0.0, 0.0)
    for c in p:
        y = _plus(_times(y, s), c)
    return y


@njit(cache=True, error_model="numpy")
def _frequency_parts(omega, plant_factor, num, den, mnum, mden,  # type: ignore[no-untyped-def]
                     fnum, fden, ideal, filter_n, predictor, filtered, out):
    """The gain-independent parts at each ω: ``out`` rows 1/s, D(s), G(s)·e^{-sθ}
    (the delay's factor given), and with a predictor Gm(s) and (``filtered``) Fr(s) —
    the operations of ``derivative``, ``Plant.frequency_response`` and ``portable``
    in their order, so the same bits as those numpy expressions."""
    for k in range(omega.shape[0]):
        s = complex(0.0 * omega[k] - 1.0 * 0.0, 0.0 * 0.0 + 1.0 * omega[k])  # 1j·ω
        out[0, k] = _divide(complex(1.0, 0.0), s)
        if ideal:
            out[1, k] = s
        else:
            out[1, k] = _divide(s, _plus(_divide(s, complex(filter_n, 0.0)), 1.0))
        out[2, k] = _times(_divide(_polyval(num, s), _polyval(den, s)), plant_factor[k])
        if predictor:
            out[3, k] = _divide(_polyval(mnum, s), _polyval(mden, s))
            if filtered:
                out[4, k] = _divide(_polyval(fnum, s), _polyval(fden, s))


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
def _sensitivity_one(kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm,  # type: ignore[no-untyped-def]
                     dm, f, predictor):
    """|1/(1 + L)| of one candidate at one frequency, without a division: with
    L = (N/Δ + kc2)·G, 1 + L = (Δ + (N + kc2·Δ)·G)/Δ. (A |1 + L| below ~1e-154 or above
    ~1e154 has a square out of range: |S| is then inf or 0.)"""
    h = kpy + ki * inv_s + kd * deriv
    if predictor:
        delta = 1.0 + h * gm * (1.0 - f * dm) + kc1 * gm
        w = delta + (h * f * (1.0 + kc2 * gm * dm) + kc2 * delta) * g
        return math.sqrt((delta.real * delta.real + delta.imag * delta.imag)
                         / (w.real * w.real + w.imag * w.imag))
    w = 1.0 + h * g
    return 1.0 / math.sqrt(w.real * w.real + w.imag * w.imag)


@njit(cache=True, error_model="numpy")
def _sensitivity_at(i, k, kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm,  # type: ignore[no-untyped-def]
                    dm, f, predictor):
    """``_sensitivity_one`` of candidate i at frequency k."""
    return _sensitivity_one(kpy[i], ki[i], kd[i], kc1[i], kc2[i], inv_s[k], deriv[k], g[k],
                            gm[k], dm[k], f[k], predictor)


@njit(cache=True, error_model="numpy")
def _sensitivity_values(kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm, dm, f,  # type: ignore[no-untyped-def]
                        predictor, pairwise, out):
    """|S| (real ``out``), placed as ``_loop_values`` places L."""
    n, m = out.shape
    for i in range(n):
        for j in range(m):
            out[i, j] = _sensitivity_at(i, i if pairwise else j, kpy, ki, kd, kc1, kc2, inv_s,
                                        deriv, g, gm, dm, f, predictor)


@njit(cache=True, error_model="numpy")
def _sensitivity_peaks(kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm, dm, f,  # type: ignore[no-untyped-def]
                       predictor, row, peak, index):
    """Per candidate i, |S| at every frequency into ``row``, then its maximum (nan as
    inf) into ``peak[i]`` and the first frequency where it is into ``index[i]``. The
    frequency loop is one per kind of loop, free of branches, so the compiler can
    vectorize it; each |S| is ``_sensitivity_at``'s expression, operation for
    operation (the same bits: no fast-math)."""
    n, m = kpy.shape[0], row.shape[0]
    for i in range(n):
        if predictor:
            for k in range(m):
                row[k] = _sensitivity_at(i, k, kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm,
                                         dm, f, True)
        else:
            for k in range(m):
                row[k] = _sensitivity_at(i, k, kpy, ki, kd, kc1, kc2, inv_s, deriv, g, gm,
                                         dm, f, False)
        best, at = math.inf if math.isnan(row[0]) else row[0], 0
        for k in range(1, m):
            value = math.inf if math.isnan(row[k]) else row[k]
            if value > best:
                best, at = value, k
        peak[i], index[i] = best, at


@njit(cache=True, error_model="numpy")
def _zoom_peaks(kpy, ki, kd, kc1, kc2, num, den, delay, mnum,  # type: ignore[no-untyped-def]
                mden, mdelay, fnum, fden, ideal, filter_n, predictor, filtered, a, b,
                steps, levels, ten, best, where):
    """``LoopFrequency.zoom_peak`` for every candidate, operation for operation as
    numpy would compute it: the samples a + (b − a)·step, ω = ten^x (``ten`` = 10 as an
    argument, so that the compiler keeps the C library's pow), the parts as
    ``_frequency_parts`` with the delays' factors cos(ωθ) − j·sin(ωθ), |S| as
    ``_sensitivity_at``, the best sample as numpy's argmax picks it (the first
    largest; the first nan if any)."""
    m = steps.shape[0]
    parts = np.empty((5, 1), dtype=np.complex128)
    omega, factor = np.empty(1), np.empty(1, dtype=np.complex128)
    lw, values = np.empty(m), np.empty(m)
    for i in range(kpy.shape[0]):
        lo, hi = a[i], b[i]
        top, at = -math.inf, 0.5 * (lo + hi)
        for _ in range(levels):
            for j in range(m):
                lw[j] = lo + (hi - lo) * steps[j]
                omega[0] = math.pow(ten, lw[j])
                phase = omega[0] * delay
                factor[0] = complex(math.cos(phase), -math.sin(phase))
                _frequency_parts(omega, factor, num, den, mnum, mden, fnum, fden, ideal,
                                 filter_n, predictor, filtered, parts)
                dm = 0j
                if predictor:
                    model_phase = omega[0] * mdelay
                    dm = complex(math.cos(model_phase), -math.sin(model_phase))
                values[j] = _sensitivity_one(kpy[i], ki[i], kd[i], kc1[i], kc2[i],
                                             parts[0, 0], parts[1, 0], parts[2, 0],
                                             parts[3, 0] if predictor else parts[2, 0],
                                             dm if predictor else parts[2, 0],
                                             parts[4, 0] if filtered else 1.0 + 0j,
                                             predictor)
            k = 0
            for j in range(1, m):
                if math.isnan(values[k]):
                    break
                if math.isnan(values[j]) or values[j] > values[k]:
                    k = j
            if values[k] > top:
                top, at = values[k], lw[k]
            lo, hi = lw[max(k - 1, 0)], lw[min(k + 1, m - 1)]
        best[i], where[i] = top, at
