"""The methods the benchmark compares: rules at their published settings, the same
rules detuned to each Ms target, and every structure tuned for load IAE at Ms ≤
each target (docs/benchmark.md, "Methods").

Every rule sees the plant's identified model (``models.PlantModel``), not the
plant. Rules, on an FOPDT K·e^{−Ls}/(1 + Ts) (integrating: K·e^{−Ls}/s, the
rules' limits as T → ∞ with K/T → K):

* SIMC PI, τc = L (Skogestad 2003): Kc = T/(K(τc + L)), Ti = min(T, 4(τc + L));
  integrating Kc = 1/(K(τc + L)), Ti = 4(τc + L). Detuned by τc.
* AMIGO PI and PID (Åström & Hägglund 2004; "Advanced PID Control" eqs. 7.5, 7.6);
  integrating PI Kc = 0.35/(KL), Ti = 13.35L; PID Kc = 0.45/(KL), Ti = 8L, Td = 0.5L.
  Not detuned (AMIGO aims at Ms ≈ 1.4 itself).
* λ-tuning PI, λ = T (stable; Kc = T/(K(λ + L)), Ti = T) or λ = 2L (integrating;
  Ti = 2λ + L, Kc = Ti/(K(λ + L)²)). Detuned by λ.
* the FSP rule (Normey-Rico & Camacho; ``tuning.rules.fsp_rule``: T0 = L, Tf = T0/2,
  the FOPDT as the predictor's model). Detuned by T0 (with Tf = T0/2), as long as β,
  which cancels the slow pole, stays ≥ 0.
* the PPI (Hägglund 1996; ``ppi_rule``), stable models only.

A rule's PID has the filtered derivative D = s/(1 + s·Td/10) (N = 10/Td); the
tuned structures with a derivative filter it at N = 10/L (``FILTER_PER_DELAY``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from deadtime.analysis.delay_stability import delay_coverage
from deadtime.analysis.sensitivity import max_sensitivity
from deadtime.benchmark.models import PlantModel
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.structures import Structure, make_structure
from deadtime.tuning.rules import amigo_pi, amigo_pid, fsp_rule, ppi_rule, simc_pi

MS_TOLERANCE = 1e-4  # a detuned rule's Ms is its target to this (relative)


@dataclass(frozen=True)
class Design:
    """A controller a method gives for one plant.

    Attributes:
        method: "SIMC PI", "AMIGO PID", … (a detuned one: "SIMC PI").
        structure: its structure (a predictor's model is the identified one).
        gains: every gain of the structure.
        parameter: the rule's tuning parameter (τc, λ, T0) when it has one.
        ms_target: the Ms the design was detuned to (None: the published setting).
        note: why there is no design (then ``structure`` is None).
    """

    method: str
    structure: Structure | None
    gains: Mapping[str, float] = field(default_factory=dict)
    parameter: float | None = None
    ms_target: float | None = None
    note: str = ""


def _pid(kp: float, ki: float, kd: float) -> tuple[Structure, dict[str, float]]:
    if kd == 0.0:
        return make_structure("pid", fixed={"Kd": 0.0}), {"Kp": kp, "Ki": ki, "Kd": 0.0}
    td = kd / kp
    return (make_structure("pid", filter_n=10.0 / td),
            {"Kp": kp, "Ki": ki, "Kd": kd})


def simc(model: PlantModel, tau_c: float | None = None) -> tuple[Structure, dict[str, float]]:
    tc = model.delay if tau_c is None else tau_c
    if model.kind == "integrating":
        kc = 1.0 / (model.gain * (tc + model.delay))
        return _pid(kc, kc / (4.0 * (tc + model.delay)), 0.0)
    g = simc_pi(model.fopdt, tc)
    return _pid(g["Kp"], g["Ki"], 0.0)


def amigo(model: PlantModel, pid: bool) -> tuple[Structure, dict[str, float]]:
    k, L = model.gain, model.delay
    if model.kind == "integrating":
        if pid:
            kc = 0.45 / (k * L)
            return _pid(kc, kc / (8.0 * L), kc * 0.5 * L)
        kc = 0.35 / (k * L)
        return _pid(kc, kc / (13.35 * L), 0.0)
    g = amigo_pid(model.fopdt) if pid else amigo_pi(model.fopdt)
    return _pid(g["Kp"], g["Ki"], g["Kd"])


def lambda_tuning(model: PlantModel, lam: float | None = None
                  ) -> tuple[Structure, dict[str, float]]:
    k, t, L = model.gain, model.tau, model.delay
    if model.kind == "integrating":
        lam = 2.0 * L if lam is None else lam
        ti = 2.0 * lam + L
        kc = ti / (k * (lam + L) ** 2)
        return _pid(kc, kc / ti, 0.0)
    lam = t if lam is None else lam
    kc = t / (k * (lam + L))
    return _pid(kc, kc / t, 0.0)


def _fsp_model(model: PlantModel) -> Plant:
    if model.kind == "integrating":
        return Plant((model.gain,), (1.0, 0.0), model.delay)
    return Plant((model.gain,), (model.tau, 1.0), model.delay)


def fsp(model: PlantModel, t0: float | None = None) -> tuple[Structure, dict[str, float]]:
    t0 = model.delay if t0 is None else t0
    design = fsp_rule(_fsp_model(model), t0=t0, tf=t0 / 2.0)
    if design.beta is not None and design.beta < 0.0:
        raise DeadtimeError(f"T0 = {t0:.3g}: the filter's zero β < 0 (T0 too slow for the "
                            "slow pole it cancels)")
    return design.structure, dict(design.gains)


def ppi(model: PlantModel) -> tuple[Structure, dict[str, float]]:
    if model.kind != "stable":
        raise DeadtimeError("the PPI needs a stable FOPDT model")
    design = ppi_rule(_fsp_model(model))
    return design.structure, dict(design.gains)


@dataclass(frozen=True)
class Rule:
    """A rule: its design at the published setting, and, when it has a tuning
    parameter, the design at any value of it (a larger value: a slower loop)."""

    name: str
    published: Callable[[PlantModel], tuple[Structure, dict[str, float]]]
    detune: Callable[[PlantModel, float], tuple[Structure, dict[str, float]]] | None = None
    default: Callable[[PlantModel], float] | None = None
    upper: Callable[[PlantModel], float] | None = None  # the parameter's largest value


RULES: dict[str, Rule] = {
    "simc-pi": Rule("SIMC PI", simc, simc, lambda m: m.delay),
    "amigo-pi": Rule("AMIGO PI", lambda m: amigo(m, False)),
    "amigo-pid": Rule("AMIGO PID", lambda m: amigo(m, True)),
    "lambda-pi": Rule("λ-tuning PI", lambda_tuning, lambda_tuning,
                      lambda m: 2.0 * m.delay if m.kind == "integrating" else m.tau),
    "fsp": Rule("FSP rule", fsp, fsp, lambda m: m.delay),
    "ppi": Rule("PPI", ppi),
}


def ms_of(plant: Plant, structure: Structure, gains: Mapping[str, float]) -> float:
    return float(max_sensitivity(plant, structure, structure.gains_from_mapping(gains)).ms[0])


def published(plant: Plant, model: PlantModel, key: str) -> Design:
    rule = RULES[key]
    try:
        structure, gains = rule.published(model)
    except (DeadtimeError, ValueError) as exc:
        return Design(rule.name, None, note=str(exc))
    value = rule.default(model) if rule.default else None
    return Design(rule.name, structure, gains, value)


def _stable_ms(plant: Plant, structure: Structure, gains: Mapping[str, float]) -> float:
    """Ms of a loop that is stable at its nominal delay (exactly), else inf (Ms of an
    unstable loop means nothing)."""
    x = structure.gains_from_mapping(gains)
    if delay_coverage(plant, structure, x, plant.delay, plant.delay).share[0] != 1.0:
        return math.inf
    value = float(max_sensitivity(plant, structure, x).ms[0])
    return value if math.isfinite(value) else math.inf


STEP = 2.0  # the factor p is walked by from p0 to bracket the target
RANGE = 1e3  # p is searched within [p0/RANGE, p0·RANGE]


def _bracket(ms: Callable[[float], float], p0: float, top: float, target: float
             ) -> tuple[float, float] | None:
    """(low, high) with Ms(low) > target >= Ms(high), low < high, the nearest to p0:
    from p0, slower (p × 2) while Ms is above the target, faster (p / 2) while it is
    below; None when the range ends first."""
    bottom = p0 / RANGE
    p = min(p0, top)
    if ms(p) > target:
        while p < top:
            q = min(p * STEP, top)
            if ms(q) <= target:
                return p, q
            p = q
        return None
    while p > bottom:
        q = max(p / STEP, bottom)
        if ms(q) > target:
            return q, p
        p = q
    return None


def detuned(plant: Plant, model: PlantModel, key: str, target: float) -> Design:
    """The rule with its parameter p chosen so that Ms on the true plant is ``target``
    (to ``MS_TOLERANCE``; the loop stable at θ0, else Ms counts as inf): the crossing
    of the target nearest the published p0 is bracketed by walking p by factors of 2
    within [10⁻³, 10³]·p0 (up to the rule's ``upper``), then bisected in log p. When
    Ms stays below the target over that range (the rule cannot get that aggressive)
    its fastest setting there is the design (it meets Ms ≤ target); when it stays
    above, there is none."""
    rule = RULES[key]
    assert rule.detune is not None and rule.default is not None
    detune = rule.detune
    p0 = rule.default(model)

    def ms(p: float) -> float:
        try:
            structure, gains = detune(model, p)
            return _stable_ms(plant, structure, gains)
        except (DeadtimeError, ValueError):
            return math.inf

    top = min(RANGE * p0, rule.upper(model) if rule.upper else math.inf)
    bracket = _bracket(ms, p0, top, target)
    if bracket is None:
        fastest = p0 / RANGE
        if ms(fastest) <= target:  # the rule never gets this aggressive: its fastest
            structure, gains = detune(model, fastest)  # setting meets Ms <= target
            return Design(rule.name, structure, gains, fastest, target,
                          note=f"Ms stays below {target:g} for {rule.name}'s parameter "
                               f"down to {fastest:.3g}: its fastest setting there")
        return Design(rule.name, None, ms_target=target,
                      note=f"Ms stays above {target:g} for {rule.name}'s parameter in "
                           f"[{fastest:.3g}, {top:.3g}]")
    low, high = bracket  # Ms(low) > target >= Ms(high)
    p = high
    for _ in range(100):
        mid = math.sqrt(low * high)
        value = ms(mid)
        if abs(value - target) <= MS_TOLERANCE * target:
            p = mid
            break
        if value > target:
            low = mid
        else:
            high = p = mid
        if high / low < 1 + 1e-12:
            break
    structure, gains = detune(model, p)
    return Design(rule.name, structure, gains, p, target)


def reference_gains(model: PlantModel) -> dict[str, float]:
    """The SIMC PI's gains (τc = L), the scale of the optimal tunings' search boxes."""
    return dict(simc(model)[1])


def search_bounds(model: PlantModel, key: str) -> dict[str, tuple[float, float]]:
    """The search box of each structure, scaled to the plant (docs/benchmark.md): Kp in
    [0, 5·Kc], Ki in [0, 5·Kc/Ti], Kd and Kp2 from Kc·L, ×4 for a predictor's primary
    controller (it sees the delay-free model), Kc1 in [0, 5/K], Kc2 in [0, 1/K]."""
    ref = reference_gains(model)
    kc, ki = ref["Kp"], ref["Ki"]
    structure = make_structure(key)
    scale = 4.0 if structure.uses_predictor else 1.0
    k = abs(model.gain)
    box = {"Kp": (0.0, 5.0 * scale * kc), "Kp1": (0.0, 5.0 * scale * kc),
           "Ki": (0.0, 5.0 * scale * ki), "Kd": (0.0, 5.0 * scale * kc * model.delay),
           "Kp2": (0.0, 5.0 * scale * kc), "Kc1": (0.0, 5.0 / k), "Kc2": (0.0, 1.0 / k)}
    return {n: box[n] for n in structure.gain_names if n in box}


FILTER_PER_DELAY = 10.0  # the tuned structures' derivative filter N = 10/L


__all__ = ["FILTER_PER_DELAY", "RULES", "Design", "detuned", "ms_of", "published",
           "search_bounds"]
