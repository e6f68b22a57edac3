"""SIMC and AMIGO PI/PID rules on FOPDT/SOPDT models from Skogestad's half rule.

References:
    S. Skogestad, "Simple analytic rules for model reduction and PID controller
    tuning", J. Process Control 13 (2003) 291–309: half rule (§3), SIMC (eqs. 21–23,
    series PID), τc = θ for tight control.
    K. J. Åström, T. Hägglund, "Advanced PID Control", ISA 2006, §7.6: AMIGO
    PI (eq. 7.5) and PID (eq. 7.6) on an FOPDT model.

Gains are returned in parallel form (Kp, Ki, Kd) for ``deadtime.PID``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant


@dataclass(frozen=True)
class FOPDTFit:
    """K e^{-θs}/(τ s + 1)."""

    gain: float
    tau: float
    delay: float


@dataclass(frozen=True)
class SOPDTFit:
    """K e^{-θs}/((τ1 s + 1)(τ2 s + 1)), τ1 ≥ τ2."""

    gain: float
    tau1: float
    tau2: float
    delay: float


def _lags(plant: Plant) -> tuple[float, list[float]]:
    """Gain and time constants (descending) of a plant with real stable poles and no zeros."""
    if len(plant.num) != 1:
        raise DeadtimeError(f"the half rule here needs a plant without zeros; {plant} has some")
    poles = plant.poles
    # Repeated roots come back from np.roots split by ~eps^(1/m): tolerate that.
    if np.any(np.abs(np.imag(poles)) > 1e-4 * np.abs(poles)) or np.any(np.real(poles) >= 0.0):
        raise DeadtimeError(f"the half rule needs real, stable poles; {plant} has {poles}")
    taus = sorted((-1.0 / float(np.real(p)) for p in poles), reverse=True)
    return plant.dc_gain, taus


def half_rule_fopdt(plant: Plant) -> FOPDTFit:
    """τ = τ1 + τ2/2, θ = θ0 + τ2/2 + Σ_{i≥3} τi."""
    gain, taus = _lags(plant)
    tau2 = taus[1] if len(taus) > 1 else 0.0
    return FOPDTFit(gain, taus[0] + tau2 / 2, plant.delay + tau2 / 2 + sum(taus[2:]))


def half_rule_sopdt(plant: Plant) -> SOPDTFit:
    """τ1, τ2 + τ3/2, θ = θ0 + τ3/2 + Σ_{i≥4} τi."""
    gain, taus = _lags(plant)
    if len(taus) < 2:
        raise DeadtimeError("an SOPDT fit needs at least two lags")
    tau3 = taus[2] if len(taus) > 2 else 0.0
    return SOPDTFit(gain, taus[0], taus[1] + tau3 / 2, plant.delay + tau3 / 2 + sum(taus[3:]))


def simc_pi(fit: FOPDTFit, tau_c: float | None = None) -> dict[str, float]:
    """SIMC PI: Kc = τ/(K(τc + θ)), τI = min(τ, 4(τc + θ)); τc = θ by default."""
    tc = fit.delay if tau_c is None else tau_c
    kc = fit.tau / (fit.gain * (tc + fit.delay))
    ti = min(fit.tau, 4.0 * (tc + fit.delay))
    return {"Kp": kc, "Ki": kc / ti, "Kd": 0.0}


def simc_pid(fit: SOPDTFit, tau_c: float | None = None) -> dict[str, float]:
    """SIMC series PID (τD = τ2) on an SOPDT fit, converted to parallel form."""
    tc = fit.delay if tau_c is None else tau_c
    kc = fit.tau1 / (fit.gain * (tc + fit.delay))
    ti = min(fit.tau1, 4.0 * (tc + fit.delay))
    td = fit.tau2
    # series Kc(1 + 1/(τI s))(1 + τD s) = Kc(1 + τD/τI) + Kc/(τI s) + Kc τD s
    return {"Kp": kc * (1.0 + td / ti), "Ki": kc / ti, "Kd": kc * td}


def amigo_pi(fit: FOPDTFit) -> dict[str, float]:
    """AMIGO PI on an FOPDT model (Åström & Hägglund 2006, eq. 7.5)."""
    k, t, L = fit.gain, fit.tau, fit.delay
    kp = 0.15 / k + (0.35 - L * t / (L + t) ** 2) * t / (k * L)
    ti = 0.35 * L + 13.0 * L * t**2 / (t**2 + 12.0 * L * t + 7.0 * L**2)
    return {"Kp": kp, "Ki": kp / ti, "Kd": 0.0}


def amigo_pid(fit: FOPDTFit) -> dict[str, float]:
    """AMIGO PID on an FOPDT model (Åström & Hägglund 2006, eq. 7.6)."""
    k, t, L = fit.gain, fit.tau, fit.delay
    kp = (0.2 + 0.45 * t / L) / k
    ti = (0.4 * L + 0.8 * t) / (L + 0.1 * t) * L
    td = 0.5 * L * t / (0.3 * L + t)
    return {"Kp": kp, "Ki": kp / ti, "Kd": kp * td}
