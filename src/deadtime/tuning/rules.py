"""Tuning rules: SIMC and AMIGO PI/PID on FOPDT/SOPDT models from Skogestad's half
rule, and the dead-time compensators' rules (the filtered Smith predictor's,
Hägglund's predictive PI).

References:
    S. Skogestad, "Simple analytic rules for model reduction and PID controller
    tuning", J. Process Control 13 (2003) 291–309: half rule (§3), SIMC (eqs. 21–23,
    series PID), τc = θ for tight control.
    K. J. Åström, T. Hägglund, "Advanced PID Control", ISA 2006, §7.6: AMIGO
    PI (eq. 7.5) and PID (eq. 7.6) on an FOPDT model.

Gains are returned in parallel form (Kp, Ki, Kd) for ``deadtime.PID``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from deadtime import portable
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure
from deadtime.structures.filters import PredictionFilter, lead_lag

FloatArray = NDArray[np.float64]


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


# ---------------------------------------------------------------------- dead-time compensators
@dataclass(frozen=True)
class CompensatorDesign:
    """A dead-time compensator from a rule: the structure (its model and filter) and
    the primary controller's gains, with the rule's parameters.

    Attributes:
        structure: the compensator (an ``FilteredSmithPredictor`` or a Smith
            predictor), its model set to the rule's model.
        gains: the primary controller's gains by name.
        t0: the desired closed-loop time constant T0 the controller was designed for.
        tf: the filter's time constant Tf (None without a filter).
        beta: the filter's zero β (None without a filter).
        delay_uncertainty: the ±ΔL the filter was chosen for (None: Tf given).
        rule: which rule, in words.
    """

    structure: Structure
    gains: dict[str, float]
    t0: float
    tf: float | None
    beta: float | None
    delay_uncertainty: float | None
    rule: str


def _fopdt_model(fit: FOPDTFit) -> Plant:
    return Plant((fit.gain,), (fit.tau, 1.0), fit.delay)


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (np.isfinite(value) and value > 0.0):
            raise DeadtimeError(f"{name} must be finite and > 0, got {value!r}")


def fsp_filter_stable(fit: FOPDTFit, t0: float, tf: float) -> PredictionFilter:
    """Fr = (1 + βs)/(1 + Tf s), β = T[1 − (1 − Tf/T)(1 − T0/T)e^{−L/T}]: the slow pole
    s = −1/T of Pn cancelled in the load response (Normey-Rico & Camacho 2007, §5.4)."""
    t, L = fit.tau, fit.delay
    beta = t * (1.0 - (1.0 - tf / t) * (1.0 - t0 / t) * math.exp(-L / t))
    return lead_lag(float(beta), tf, 1)


def fsp_filter_integrating(gain: float, delay: float, t0: float,
                           tf: float) -> PredictionFilter:
    """Fr = (1 + βs)/(1 + Tf s)², β = T0 + 2Tf + L: no offset after a load step on
    K·e^{−Ls}/s (Normey-Rico & Camacho 2007, §6.3)."""
    return lead_lag(t0 + 2.0 * tf + delay, tf, 2)


def fsp_filter_unstable(gain: float, tau: float, delay: float, tf: float) -> PredictionFilter:
    """Fr = (1 + βs)/(1 + Tf s)², β = T[(1 + Tf/T)² e^{L/T} − 1]: the predictor
    S = Gn(1 − Fr e^{−Ls}) of K·e^{−Ls}/(Ts − 1) has no unstable pole, so the loop can
    be internally stable (Normey-Rico & Camacho 2007, §6.4)."""
    beta = tau * ((1.0 + tf / tau) ** 2 * math.exp(delay / tau) - 1.0)
    return lead_lag(float(beta), tf, 2)


def robustness_index(structure: Structure, gains: Mapping[str, float], model: Plant,
                     delay_uncertainty: float, omega: FloatArray | None = None) -> float:
    """max over ω of 2·sin(min(ω·ΔL, π)/2)·|C·Gn·Fr|/|1 + C·Gn|: below 1, the loop is
    stable for every delay error up to ±ΔL (the robust-stability condition
    |δP| < |1 + C·Gn|/|C·Gn·Fr| with |δP(jω)| ≤ 2 sin(min(ωΔL, π)/2)), computed on
    ``omega`` (default: 4000 points per decade from 10⁻⁴/L to 10³/L)."""
    from deadtime.analysis.margins import controller_response

    if omega is None:
        scale = 1.0 / max(model.delay, delay_uncertainty, 1e-9)
        omega = portable.logspace(math.log10(1e-4 * scale), math.log10(1e3 * scale), 28_001)
    c = controller_response(structure, gains, omega)
    gn = model.with_delay(0.0).frequency_response(omega)
    fr = structure.error_filter.frequency_response(omega)
    bound = 2.0 * portable.sin(np.minimum(omega * delay_uncertainty, np.pi) / 2.0)
    cgn = portable.multiply(c, gn)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = (bound * portable.absolute(portable.multiply(cgn, fr))
                 / portable.absolute(1.0 + cgn))
    return float(np.nanmax(ratio))


#: The largest gain |Fr(jω)| a rule's filter may have at any frequency: as a PID's
#: derivative filter limits its high-frequency gain to N ≈ 10, a lead filter faster
#: than this buys no robustness the condition asks for and amplifies the noise.
FILTER_GAIN_MAX = 10.0


def _smallest(meets: Callable[[float], bool], low: float, high: float) -> float:
    """The smallest x in [low, high] (to 0.1 %) with meets(x), meets monotone in x and
    true at high: a bisection on log x."""
    if meets(low):
        return low
    while high / low > 1.001:
        mid = float(np.sqrt(low * high))
        if meets(mid):
            high = mid
        else:
            low = mid
    return high


def _peak_gain(fr: PredictionFilter, scale: float) -> float:
    omega = portable.logspace(math.log10(1e-4 / scale), math.log10(1e6 / scale), 4001)
    return float(np.max(portable.absolute(fr.frequency_response(omega))))


def _filter_for(make: Callable[[float], Structure], gains: Mapping[str, float],
                model: Plant, delay_uncertainty: float, scale: float) -> float:
    """The smallest Tf (to 0.1 %) whose filter meets the robust-stability condition for
    ±ΔL, and no smaller than the one that keeps |Fr| ≤ ``FILTER_GAIN_MAX`` (which binds
    when the condition holds for every Tf): bisections on log Tf between 10⁻⁴ and 10³
    times ``scale``."""
    low, high = 1e-4 * scale, 1e3 * scale
    if robustness_index(make(high), gains, model, delay_uncertainty) >= 1.0:
        raise DeadtimeError(f"no filter time constant up to {high:.3g} s makes the loop "
                            f"robust to ±{delay_uncertainty:.3g} s of delay error: slow the "
                            "primary controller down (a larger T0)")
    robust = _smallest(lambda tf: robustness_index(make(tf), gains, model,
                                                   delay_uncertainty) < 1.0, low, high)
    quiet = _smallest(lambda tf: _peak_gain(make(tf).error_filter, scale)
                      <= FILTER_GAIN_MAX, low, high)
    return max(robust, quiet)


def fsp_rule(plant: Plant | FOPDTFit, *, t0: float | None = None, tf: float | None = None,
             delay_uncertainty: float | None = None, controller: str = "pi",
             kind: str | None = None) -> CompensatorDesign:
    """The filtered Smith predictor designed by Normey-Rico & Camacho's rules.

    The model Gn·e^{−Ls} is an FOPDT (a plant or its fit; ``kind`` "stable",
    "integrating" or "unstable" is read from its pole when not given):

    * stable K/(1 + Ts): PI C = (T/(K·T0))(1 + 1/(Ts)) (set-point response
      1/(1 + T0 s), delayed), Fr = (1 + βs)/(1 + Tf s), ``fsp_filter_stable``;
    * integrating K/s: C = 1/(K·T0) (P), Fr = (1 + βs)/(1 + Tf s)²,
      ``fsp_filter_integrating``;
    * unstable K/(Ts − 1): PI with both closed-loop poles at −1/T0
      (Kc = (1 + 2T/T0)/K, Ti = T0(T0 + 2T)/T), Fr = ``fsp_filter_unstable``.

    T0 defaults to L (a closed loop as fast as the delay). Tf is given, or the
    smallest (to 0.1 %) that meets the robust-stability condition for a delay
    error of ±ΔL (``robustness_index`` < 1) and keeps |Fr(jω)| ≤ 10
    (``FILTER_GAIN_MAX``: where the condition holds for any Tf, the noise gain
    decides), or L/2 when neither is given.

    References:
        J. E. Normey-Rico, E. F. Camacho, "Control of Dead-time Processes",
        Springer 2007, §5.4 (stable), §6.3 (integrating), §6.4 (unstable);
        "Unified approach for robust dead-time compensator design", J. Process
        Control 19 (2009) 38–47 (the filter from the robustness condition).
    """
    from deadtime.structures.library import FilteredSmithPredictor

    gain, tau, delay, kind = first_order(plant, kind)
    t0 = delay if t0 is None else t0
    _check_positive(T0=t0)
    if delay_uncertainty is not None and tf is not None:
        raise DeadtimeError("give Tf or the delay uncertainty it is chosen for, not both")
    if kind == "stable":
        kp = tau / (gain * t0)
        gains = {"Kp": kp, "Ki": kp / tau}
        model = Plant((gain,), (tau, 1.0), delay)
        fit = FOPDTFit(gain, tau, delay)

        def filter_of(x: float) -> PredictionFilter:
            return fsp_filter_stable(fit, t0, x)
    elif kind == "integrating":
        gains = {"Kp": 1.0 / (gain * t0), "Ki": 0.0}
        model = Plant((gain,), (1.0, 0.0), delay)

        def filter_of(x: float) -> PredictionFilter:
            return fsp_filter_integrating(gain, delay, t0, x)
    else:
        kc = (1.0 + 2.0 * tau / t0) / gain
        ti = t0 * (t0 + 2.0 * tau) / tau
        gains = {"Kp": kc, "Ki": kc / ti}
        model = Plant((gain,), (tau, -1.0), delay)

        def filter_of(x: float) -> PredictionFilter:
            return fsp_filter_unstable(gain, tau, delay, x)
    fixed = {"Ki": 0.0} if kind == "integrating" else {}

    def make(x: float) -> Structure:
        return FilteredSmithPredictor(controller="pi", model_plant=model, fr=filter_of(x),
                                      fixed=fixed)

    if tf is None:
        tf = (delay / 2.0 if delay_uncertainty is None else
              _filter_for(make, gains, model, _positive(delay_uncertainty), max(delay, t0)))
    _check_positive(Tf=tf)
    structure = make(tf)
    fr = structure.error_filter
    beta = fr.num[0] if len(fr.num) > 1 else None
    return CompensatorDesign(structure, {k: v for k, v in gains.items() if k not in fixed}
                             | fixed, t0, tf, beta, delay_uncertainty,
                             f"FSP ({kind} FOPDT), Normey-Rico & Camacho")


def _positive(value: float) -> float:
    _check_positive(delay_uncertainty=value)
    return value


def first_order(plant: Plant | FOPDTFit, kind: str | None) -> tuple[float, float, float, str]:
    """(K, T, L, kind) of a first-order model with delay: stable K/(Ts + 1), integrating
    K/s (T = 0), unstable K/(Ts − 1)."""
    if isinstance(plant, FOPDTFit):
        return plant.gain, plant.tau, plant.delay, kind or "stable"
    if len(plant.num) != 1 or len(plant.den) != 2:
        fit = half_rule_fopdt(plant)  # a higher-order stable plant: its half-rule FOPDT
        return fit.gain, fit.tau, fit.delay, "stable"
    a, b = plant.den  # a·s + b
    k = plant.num[0]
    if b == 0.0:
        return k / a, 0.0, plant.delay, "integrating"
    found = "stable" if a / b > 0 else "unstable"
    if kind is not None and kind != found:
        raise DeadtimeError(f"{plant} is {found}, not {kind}")
    return abs(k / b), abs(a / b), plant.delay, found


def ppi_rule(plant: Plant | FOPDTFit) -> CompensatorDesign:
    """Hägglund's predictive PI on an FOPDT model K·e^{−Ls}/(1 + Ts):

        u = K_c(1 + 1/(s·Ti))·e − (1/(s·Ti))·(1 − e^{−sL})·u,  K_c = 1/K, Ti = T,

    which is a Smith predictor with a PI controller and the FOPDT as its model (the
    prediction term is C·Gm·(1 − e^{−Ls})·u with C·Gm = 1/(s·Ti)).

    References:
        T. Hägglund, "An industrial dead-time compensating PI controller", Control
        Engineering Practice 4 (1996) 749–756.
    """
    from deadtime.structures.library import SmithPredictor

    gain, tau, delay, kind = first_order(plant, "stable")
    if kind != "stable":
        raise DeadtimeError("the predictive PI needs a stable FOPDT model")
    model = Plant((gain,), (tau, 1.0), delay)
    kp = 1.0 / gain
    return CompensatorDesign(SmithPredictor(controller="pi", model_plant=model),
                             {"Kp": kp, "Ki": kp / tau}, tau, None, None, None,
                             "PPI, Hägglund 1996")
