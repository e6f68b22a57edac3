"""Stability margins of a structure's loop broken at the plant input, exact in the delay.

The loop gain L(jω) at the plant input is ``deadtime.analysis.loop_frequency``'s
(e^{-jωθ} exact: no Padé approximation). Margins are those of the continuous-time
law; the sampled implementation adds about dt/2 of delay.

References:
    K. J. Åström, R. M. Murray, "Feedback Systems", 2nd ed., §10.3 (margins),
    §12.2 (maximum sensitivity); delay margin = PM/ω_gc.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime import portable
from deadtime.analysis.loop_frequency import LoopFrequency, derivative
from deadtime.analysis.roots import illinois
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure

ComplexArray = NDArray[np.complex128]


def controller_response(structure: Structure, gains: Mapping[str, float],
                        omega: ArrayLike) -> ComplexArray:
    """H(jω) = kpy + ki/s + kd·D(s): the law's feedback block, the primary controller
    acting on yf (D = s, or s/(1 + s/N) for the filtered derivative)."""
    s = (1j * np.asarray(omega, dtype=float)).astype(np.complex128)
    law = structure.law_blocks(structure.gains_from_mapping(gains))
    with np.errstate(divide="ignore", invalid="ignore"):
        h = (law.kpy[0] + portable.divide(law.ki[0], s)
             + portable.multiply(law.kd[0], derivative(structure, s)))
    return np.asarray(h, dtype=np.complex128)


def loop_response(plant: Plant, structure: Structure, gains: Mapping[str, float],
                  omega: ArrayLike) -> ComplexArray:
    """L(jω) of the loop broken at the plant input (``LoopFrequency``)."""
    loop = LoopFrequency(plant, structure, omega).loop(structure.gains_from_mapping(gains))
    return np.asarray(loop[0], dtype=np.complex128)


@dataclass(frozen=True)
class Margins:
    """Classical margins at the crossing closest to instability, with their frequencies.

    Attributes:
        gain_margin: 1/|L| at the phase crossover (inf if the phase never crosses −180°).
        phase_margin: degrees, 180° + ∠L at the gain crossover (inf if |L| never crosses 1).
        delay_margin: seconds of extra plant delay the loop tolerates, min PM_i/ω_i.
        ms: maximum sensitivity max |1/(1 + L)|.
        gain_crossover, phase_crossover, ms_frequency: rad/s (NaN when absent).
        gain_crossings: how many gain crossovers (|L| = 1) the loop has. With
            several, a negative phase margin at one of them does not mean the loop
            is unstable: ``deadtime.analysis.stability_interval`` says whether it is.
    """

    gain_margin: float
    phase_margin: float
    delay_margin: float
    ms: float
    gain_crossover: float
    phase_crossover: float
    ms_frequency: float
    gain_crossings: int = 0

    def to_dict(self) -> dict[str, float]:
        """Floats, inf and NaN included (``deadtime.files.jsonable`` makes them JSON)."""
        return asdict(self)


def _brackets(f: NDArray[np.float64]) -> NDArray[np.intp]:
    """Indices i where f changes sign between grid points i and i + 1."""
    sign = np.sign(f)
    return np.flatnonzero(sign[:-1] * sign[1:] < 0)


def margins(plant: Plant, structure: Structure, gains: Mapping[str, float], *,
            omega_min: float = 1e-4, omega_max: float = 1e3,
            points: int = 200_001) -> Margins:
    """Gain, phase and delay margins and Ms of the loop broken at the plant input.

    Crossings are located on a log grid of ``points`` frequencies and refined all
    at once (Illinois regula falsi in log ω); the sensitivity peak by golden-section
    search around the grid's maximum.
    """
    logw = np.linspace(math.log10(omega_min), math.log10(omega_max), points)

    def L(lw: NDArray[np.float64]) -> ComplexArray:
        return loop_response(plant, structure, gains, portable.exp10(lw))

    resp = L(logw)
    with np.errstate(divide="ignore"):
        log_mag = portable.log(portable.absolute(resp))  # |L| = 0 gives −inf: no crossing there
    # gain crossovers: |L| = 1
    i = _brackets(np.where(np.isfinite(log_mag), log_mag, -1e300))
    lw = illinois(lambda x: portable.log(portable.absolute(L(x))), logw[i], logw[i + 1], log_mag[i],
                  log_mag[i + 1])
    value = L(lw)
    pm = np.degrees(portable.arctan2(value.imag, value.real)) + 180.0  # in (0, 360]
    pms = (pm + 180.0) % 360.0 - 180.0  # in [-180, 180)
    wgs = portable.exp10(lw)
    dms = np.radians(pms % 360.0) / wgs
    # phase crossovers: Im L = 0 with Re L < 0
    i = _brackets(resp.imag)
    i = i[(resp.real[i] < 0) | (resp.real[i + 1] < 0)]
    lp = illinois(lambda x: L(x).imag, logw[i], logw[i + 1], resp.imag[i], resp.imag[i + 1])
    value = L(lp)
    left = value.real < 0
    gms, wps = 1.0 / portable.absolute(value[left]), portable.exp10(lp[left])
    ms, wms = _sensitivity_peak(L, logw, resp)
    # With several crossings (predictor loops have many), report the one closest to
    # instability, as python-control's stability_margins does: the phase margin
    # nearest 0° and the gain margin nearest 1. The delay margin is the least
    # PM_i/ω_i over all gain crossovers (PM_i taken in [0°, 360°)).
    ig = int(np.argmin(np.abs(pms))) if pms.size else -1
    ip = int(np.argmin(np.abs(portable.log(gms)))) if gms.size else -1
    return Margins(
        gain_margin=float(gms[ip]) if gms.size else math.inf,
        phase_margin=float(pms[ig]) if pms.size else math.inf,
        delay_margin=float(dms.min()) if dms.size else math.inf,
        ms=ms,
        gain_crossover=float(wgs[ig]) if pms.size else math.nan,
        phase_crossover=float(wps[ip]) if gms.size else math.nan,
        ms_frequency=wms,
        gain_crossings=int(pms.size),
    )


def _sensitivity_peak(L: Any, logw: NDArray[np.float64],
                      resp: ComplexArray) -> tuple[float, float]:
    """max |1/(1 + L)|: the grid's maximum, refined by golden-section search."""
    sens = portable.absolute(portable.divide(1.0, 1.0 + resp))
    k = int(np.argmax(sens))
    if not 0 < k < len(logw) - 1:
        return float(sens[k]), 10.0 ** float(logw[k])
    a, b = float(logw[k - 1]), float(logw[k + 1])
    ratio = (math.sqrt(5.0) - 1.0) / 2.0

    def value(x: float) -> float:
        return float(portable.absolute(portable.divide(1.0, 1.0 + L(np.array([x])))[0]))

    c, d = b - ratio * (b - a), a + ratio * (b - a)
    fc, fd = value(c), value(d)
    while b - a > 1e-12:
        if fc > fd:
            b, d, fd = d, c, fc
            c = b - ratio * (b - a)
            fc = value(c)
        else:
            a, c, fc = c, d, fd
            d = a + ratio * (b - a)
            fd = value(d)
    x = 0.5 * (a + b)
    return max(value(x), float(sens[k])), 10.0**x
