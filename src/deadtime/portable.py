"""Elementwise math whose bits do not depend on the machine (docs/campaigns.md,
"Reproducible where").

numpy picks its loops by CPU: its complex multiply and ``abs`` use fused
multiply-adds where the CPU has them (other bits than its baseline loops), and on
AVX-512 CPUs its float64 ``power``, ``exp``, ``log``, ``sin`` … are SVML's, not the C
library's. Here complex products and quotients are written out in real arithmetic
(numpy's real ``+ − × ÷`` are single IEEE operations whatever the loop, and nothing
fuses two ufunc calls), and transcendental functions are the C library's, called per
element through ``math``. No compiling: these run where a fresh process needs them.

Only what decides a result goes through here: frequency responses, Ms and margins,
the frequency grids, delay profiles, the FPA's Lévy steps, the local stage's
coordinates.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


def _parts(z: ArrayLike) -> tuple[FloatArray, FloatArray]:
    c = np.asarray(z)
    if np.iscomplexobj(c):
        return np.real(c).astype(float), np.imag(c).astype(float)
    r = c.astype(float)
    return r, np.zeros_like(r)


def _complex(re: FloatArray, im: FloatArray) -> ComplexArray:
    out = np.empty(np.broadcast(re, im).shape, dtype=np.complex128)
    out.real, out.imag = re, im
    return out


def multiply(a: ArrayLike, b: ArrayLike) -> ComplexArray:
    """a·b = (ac − bd) + (ad + bc)j, each product rounded, nothing fused."""
    ar, ai = _parts(a)
    br, bi = _parts(b)
    return _complex(ar * br - ai * bi, ar * bi + ai * br)


def divide(a: ArrayLike, b: ArrayLike) -> ComplexArray:
    """a/b by Smith's algorithm (numpy's scalar one: no overflow for large |b|); a
    division by 0 gives inf or nan parts, as numpy's."""
    ar, ai = _parts(a)
    br, bi = _parts(b)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        wide = np.abs(br) >= np.abs(bi)  # |c| ≥ |d|: divide through by c, else by d
        ratio = np.where(wide, bi / br, br / bi)
        denom = np.where(wide, br + bi * ratio, br * ratio + bi)
        re = np.where(wide, (ar + ai * ratio) / denom, (ar * ratio + ai) / denom)
        im = np.where(wide, (ai - ar * ratio) / denom, (ai * ratio - ar) / denom)
        zero = (br == 0.0) & (bi == 0.0)
        if np.any(zero):
            re = np.where(zero, ar / np.abs(br), re)
            im = np.where(zero, ai / np.abs(br), im)
    return _complex(re, im)


def absolute(z: ArrayLike) -> FloatArray:
    """|z| = hypot(Re z, Im z) (numpy's hypot is the C library's, on every CPU)."""
    re, im = _parts(z)
    return np.asarray(np.hypot(re, im), dtype=float)


def _each(function: object, *args: ArrayLike) -> FloatArray:
    """``function`` of ``math`` per element (the C library's), broadcast like a ufunc."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in args))
    flat = [a.ravel().tolist() for a in arrays]
    values = list(map(function, *flat))  # type: ignore[call-overload]
    return np.asarray(values, dtype=float).reshape(arrays[0].shape)


def _log(x: float) -> float:
    return math.log(x) if x > 0.0 else (-math.inf if x == 0.0 else math.nan)


def _log10(x: float) -> float:
    return math.log10(x) if x > 0.0 else (-math.inf if x == 0.0 else math.nan)


def power(x: ArrayLike, y: ArrayLike) -> FloatArray:
    """x^y, real (the C library's pow)."""
    return _each(math.pow, x, y)


def exp10(x: ArrayLike) -> FloatArray:
    """10^x elementwise."""
    return power(10.0, x)


def log(x: ArrayLike) -> FloatArray:
    """ln x, real (−inf at 0, nan below)."""
    return _each(_log, x)


def log10(x: ArrayLike) -> FloatArray:
    """log10 x, real (−inf at 0, nan below)."""
    return _each(_log10, x)


def sin(x: ArrayLike) -> FloatArray:
    return _each(math.sin, x)


def sinh(x: ArrayLike) -> FloatArray:
    return _each(math.sinh, x)


def arcsinh(x: ArrayLike) -> FloatArray:
    return _each(math.asinh, x)


def arctan2(y: ArrayLike, x: ArrayLike) -> FloatArray:
    return _each(math.atan2, y, x)


def delay_factor(phase: ArrayLike) -> ComplexArray:
    """e^{-j·phase} = cos(phase) − j·sin(phase), real phase."""
    return _complex(_each(math.cos, phase), -_each(math.sin, phase))


def logspace(start: float, stop: float, num: int) -> FloatArray:
    """``np.logspace(start, stop, num)`` (base 10) with the C library's pow."""
    return exp10(np.linspace(start, stop, num))


def geomspace(start: float, stop: float, num: int) -> FloatArray:
    """``np.geomspace`` for positive ends, the ends exact."""
    out = exp10(np.linspace(math.log10(start), math.log10(stop), num))
    if num > 0:
        out[0] = start
        if num > 1:
            out[-1] = stop
    return out


def polyval(p: ArrayLike, s: ArrayLike) -> ComplexArray:
    """p[0]·s^(n−1) + … + p[n−1] by Horner's rule, complex ``s``."""
    x = np.asarray(s, dtype=np.complex128)
    y = np.zeros_like(x)
    for c in np.asarray(p, dtype=float):
        y = multiply(y, x) + c
    return y
