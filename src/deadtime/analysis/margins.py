"""Stability margins of a structure's loop broken at the plant input, exact in the delay.

With the law of ``deadtime.structures.base`` and r = 0, the controller maps the
measured y to the plant input u. Writing H(s) = kpy + ki/s + kd·D(s) (D = s or
s/(1 + s/N)), Gm the model and θm its delay, the loop gain at the plant input is

    L(s) = [H (1 + kc2·Gm e^{-θm s}) / Δ + kc2] · G(s) e^{-θs},
    Δ(s) = 1 + H·Gm·(1 − e^{-θm s}) + kc1·Gm,

which is H·G·e^{-θs} for the stand-alone loops. e^{-jωθ} is evaluated exactly:
no Padé approximation. Margins are those of the continuous-time law; the
sampled implementation adds about dt/2 of delay.

References:
    K. J. Åström, R. M. Murray, "Feedback Systems", 2nd ed., §10.3 (margins),
    §12.2 (maximum sensitivity); delay margin = PM/ω_gc.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from deadtime.plant.model import Plant
from deadtime.structures.base import KC1, KC2, KD, KI, KPY, Structure

ComplexArray = NDArray[np.complex128]


def loop_response(plant: Plant, structure: Structure, gains: Mapping[str, float],
                  omega: ArrayLike) -> ComplexArray:
    """L(jω) of the loop broken at the plant input (see the module docstring)."""
    w = np.asarray(omega, dtype=float)
    s = 1j * w
    law = structure.law(structure.gains_from_mapping(gains))[0]
    deriv = s if structure.derivative == "ideal" else s / (1.0 + s / structure.filter_n)
    with np.errstate(divide="ignore", invalid="ignore"):
        h = law[KPY] + law[KI] / s + law[KD] * deriv
    g = plant.frequency_response(w)
    if not structure.uses_predictor:
        return np.asarray(h * g)
    model = structure.model or plant
    gm = np.polyval(model.num, s) / np.polyval(model.den, s)
    dm = np.exp(-s * model.delay)
    delta = 1.0 + h * gm * (1.0 - dm) + law[KC1] * gm
    return np.asarray((h * (1.0 + law[KC2] * gm * dm) / delta + law[KC2]) * g)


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


def _crossings(x: NDArray[np.float64], f: NDArray[np.float64]) -> list[int]:
    sign = np.sign(f)
    return [int(i) for i in np.flatnonzero(sign[:-1] * sign[1:] < 0)]


def margins(plant: Plant, structure: Structure, gains: Mapping[str, float], *,
            omega_min: float = 1e-4, omega_max: float = 1e3,
            points: int = 200_001) -> Margins:
    """Gain, phase and delay margins and Ms of the loop broken at the plant input.

    Crossings are located on a log grid and refined with Brent's method.
    """
    logw = np.linspace(math.log10(omega_min), math.log10(omega_max), points)
    w = 10.0**logw

    def L(lw: float) -> complex:
        return complex(loop_response(plant, structure, gains, [10.0**lw])[0])

    resp = loop_response(plant, structure, gains, w)
    mag = np.abs(resp)
    # gain crossovers: |L| = 1
    pms, dms, wgs = [], [], []
    for i in _crossings(logw, np.log(np.maximum(mag, 1e-300))):  # |L| = 0: no crossing
        lw = brentq(lambda x: math.log(max(abs(L(x)), 1e-300)), logw[i], logw[i + 1],
                    xtol=1e-14)
        value = L(lw)
        pm = math.degrees(math.atan2(value.imag, value.real)) + 180.0  # in (0, 360)
        pm = (pm + 180.0) % 360.0 - 180.0  # in [-180, 180)
        wg = 10.0**lw
        pms.append(pm)
        wgs.append(wg)
        dms.append(math.radians(pm % 360.0) / wg)
    # phase crossovers: Im L = 0 with Re L < 0
    gms, wps = [], []
    for i in _crossings(logw, resp.imag):
        if resp.real[i] >= 0 and resp.real[i + 1] >= 0:
            continue
        lw = brentq(lambda x: L(x).imag, logw[i], logw[i + 1], xtol=1e-14)
        value = L(lw)
        if value.real < 0:
            gms.append(1.0 / abs(value))
            wps.append(10.0**lw)
    sens = np.abs(1.0 / (1.0 + resp))
    k = int(np.argmax(sens))
    if 0 < k < len(w) - 1:  # refine the peak
        from scipy.optimize import minimize_scalar

        res = minimize_scalar(lambda x: -abs(1.0 / (1.0 + L(x))), bounds=(logw[k - 1],
                              logw[k + 1]), method="bounded", options={"xatol": 1e-12})
        ms, wms = float(-res.fun), 10.0 ** float(res.x)
    else:
        ms, wms = float(sens[k]), float(w[k])
    # With several crossings (predictor loops have many), report the one closest to
    # instability, as python-control's stability_margins does: the phase margin
    # nearest 0° and the gain margin nearest 1. The delay margin is the least
    # PM_i/ω_i over all gain crossovers (PM_i taken in [0°, 360°)).
    ig = int(np.argmin(np.abs(pms))) if pms else -1
    ip = int(np.argmin(np.abs(np.log(gms)))) if gms else -1
    return Margins(
        gain_margin=gms[ip] if gms else math.inf,
        phase_margin=pms[ig] if pms else math.inf,
        delay_margin=min(dms) if dms else math.inf,
        ms=ms,
        gain_crossover=wgs[ig] if pms else math.nan,
        phase_crossover=wps[ip] if gms else math.nan,
        ms_frequency=wms,
        gain_crossings=len(pms),
    )
