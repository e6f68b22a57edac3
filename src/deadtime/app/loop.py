"""One loop as the page describes it, and everything the page shows of it.

The page sends its whole state as a plain dict (``LoopConfig.from_page``); every
field is checked here with the project's own validators (the safe plant parser,
``make_structure``, ``Scenario``), and a bad field becomes an inline error keyed
by the field's name, never an exception out of the server. ``evaluate`` then
gives the response, the costs, the margins with the exact delay-stability
interval, and the loop's Bode data, exactly as ``deadtime simulate`` and
``deadtime margins`` compute them, and with a delay range filled in, the
response and F at its two ends.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from deadtime.cost.delay_range import DelayRobustness
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures.base import Structure

#: Samples per plotted trace at most (the costs use every sample).
PLOT_POINTS = 2000


class FieldError(DeadtimeError):
    """A bad value in one field of the page: ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


def _number(data: Mapping[str, Any], key: str, default: float, field: str) -> float:
    value = data.get(key, default)
    if value is None or value == "":
        return default
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise FieldError(field, f"{key}: {value!r} is not a number") from None
    if math.isnan(x):
        raise FieldError(field, f"{key}: not a number")
    return x


def _mapping(data: Mapping[str, Any], key: str, field: str) -> dict[str, Any]:
    value = data.get(key)
    if value is None or value == "":
        return {}
    if not isinstance(value, Mapping):
        raise FieldError(field, f"{key}: expected names with values, got {type(value).__name__}")
    return dict(value)


@dataclass(frozen=True)
class LoopConfig:
    """A plant, a structure with gains, a scenario and the cost weights."""

    plant: Plant
    structure: Structure
    gains: dict[str, float]
    scenario: Scenario
    weights: dict[str, float]
    # the page's "robust over delays" range (None: empty); the plot shows its ends too
    delay_range: DelayRobustness | None = None

    @classmethod
    def from_page(cls, data: Any) -> LoopConfig:
        """Check the page's state field by field (``FieldError`` names the first bad one)."""
        if not isinstance(data, Mapping):
            raise FieldError("page", "the page's state must be names with values")
        from deadtime.delay import parse_profile
        from deadtime.plant import get_plant
        from deadtime.structures import make_structure

        try:
            plant = get_plant(str(data.get("plant", "")).strip() or "G2")
        except DeadtimeError as exc:
            raise FieldError("plant", str(exc)) from None
        model = None
        model_text = str(data.get("model") or "").strip()
        key = str(data.get("structure", "msp-pipd"))
        predictor = key.startswith(("sp-", "msp-"))
        if predictor and model_text:
            try:
                model = get_plant(model_text)
            except DeadtimeError as exc:
                raise FieldError("model", str(exc)) from None
        model_delay = data.get("model_delay")
        if predictor and model_delay not in (None, ""):
            theta_m = _number(data, "model_delay", 0.0, "model_delay")
            if not (math.isfinite(theta_m) and theta_m >= 0.0):
                raise FieldError("model_delay", f"model delay must be finite and >= 0, got "
                                                f"{theta_m:g}")
            model = (model or plant).with_delay(theta_m)
        fixed_raw = _mapping(data, "fixed", "gains")
        fixed = {str(name): _number(fixed_raw, name, 0.0, f"gain:{name}") for name in fixed_raw}
        options: dict[str, Any] = {"model_plant": model, "fixed": fixed or None}
        if data.get("derivative") in ("ideal", "filtered"):
            options["derivative"] = data["derivative"]
        if data.get("filter_n") not in (None, ""):
            options["filter_n"] = _number(data, "filter_n", 100.0, "filter_n")
        try:
            structure = make_structure(key, **options)
        except DeadtimeError as exc:
            raise FieldError("filter_n" if "filter_n" in str(exc) else "structure",
                             str(exc)) from None
        raw = _mapping(data, "gains", "gains")
        gains: dict[str, float] = {}
        for name in structure.gain_names:
            if name in fixed:
                gains[name] = fixed[name]
                continue
            if name not in raw:
                raise FieldError(f"gain:{name}", f"{name}: no value")
            gains[name] = _number(raw, name, 0.0, f"gain:{name}")
            if not math.isfinite(gains[name]):
                raise FieldError(f"gain:{name}", f"{name} must be finite")
        s = _mapping(data, "scenario", "scenario")
        profile = None
        text = str(s.get("delay_profile") or "").strip()
        if text:
            try:
                profile = parse_profile(text, plant.delay)
            except DeadtimeError as exc:
                raise FieldError("delay_profile", str(exc)) from None
        values = {
            "t_final": _number(s, "t_final", 100.0, "t_final"),
            "dt": _number(s, "dt", 0.01, "dt"),
            "reference": _number(s, "reference", 1.0, "reference"),
            "reference_time": _number(s, "reference_time", 0.0, "reference_time"),
            "disturbance": _number(s, "disturbance", 0.1, "disturbance"),
            "disturbance_time": _number(s, "disturbance_time", 50.0, "disturbance_time"),
            "u_min": _number(s, "u_min", -math.inf, "u_min"),
            "u_max": _number(s, "u_max", math.inf, "u_max"),
            "noise_std": _number(s, "noise_std", 0.0, "noise_std"),
        }
        for name in ("t_final", "dt"):
            if not (math.isfinite(values[name]) and values[name] > 0.0):
                raise FieldError(name, f"{name} must be finite and > 0, got {values[name]:g}")
        if values["t_final"] / values["dt"] > 200_000:
            raise FieldError("t_final", "more than 200,000 samples: raise dt or shorten the "
                                        "horizon (the page redraws on every change)")
        seed = _number(s, "noise_seed", 0, "noise")
        if not (math.isfinite(seed) and seed == int(seed) and seed >= 0):
            raise FieldError("noise", f"noise_seed must be a whole number >= 0, got {seed:g}")
        try:
            scenario = Scenario(**values, noise_seed=int(seed), plant_delay=profile)
        except DeadtimeError as exc:
            raise FieldError(_scenario_field(str(exc)), str(exc)) from None
        w1 = _number(data, "w1", 1.0, "weights")
        w2 = _number(data, "w2", 1.0, "weights")
        if not (math.isfinite(w1) and math.isfinite(w2) and w1 >= 0 and w2 >= 0 and w1 + w2 > 0):
            raise FieldError("weights", "weights must be finite, >= 0 and not both 0")
        return cls(plant, structure, gains, scenario, {"iae": w1, "iau": w2},
                   parse_delay_range(str(data.get("delay_range") or ""), plant))


def parse_delay_range(text: str, plant: Plant) -> DelayRobustness | None:
    """The page's "robust over delays" field (empty: None), checked against the plant."""
    text = text.strip()
    if not text:
        return None
    try:
        robustness = DelayRobustness.parse(text)
        low, _ = robustness.bounds(plant.delay)
    except DeadtimeError as exc:
        raise FieldError("delay_range", str(exc)) from None
    if low <= 0.0:
        raise FieldError("delay_range", f"{text} reaches a delay <= 0 for θ = {plant.delay:g} s")
    return robustness


def _scenario_field(message: str) -> str:
    for name in ("t_final", "dt", "u_min", "u_max", "noise_std", "reference_time",
                 "disturbance_time"):
        if name in message:
            return name
    return "scenario"


def _thin(values: np.ndarray, step: int) -> list[float | None]:
    out = values[::step]
    if (values.size - 1) % step:
        out = np.r_[out, values[-1]]
    return [None if not math.isfinite(v) else float(v) for v in out]


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _simulated(config: LoopConfig, scenario: Scenario) -> tuple[Any, Any, float]:
    """The loop's traced response in ``scenario``, its metrics and its F."""
    from deadtime.cost import Metrics, Objective
    from deadtime.simulate import Response, Simulator

    sim = Simulator(config.plant, config.structure, scenario)
    g = sim.gains_array(config.gains)
    out = sim.run(g, trace=True)
    metrics = Metrics.from_kernel(out, sim)
    cost = float(Objective(config.weights).combine(metrics, scenario)[0])
    return Response.from_kernel(sim, g, out), metrics, cost


def _at_range_ends(config: LoopConfig, step: int) -> list[dict[str, Any]]:
    """The loop at the two ends of the page's delay range (constant true delays, the
    model keeping its own), as ``deadtime tune --delay-range`` tunes for them."""
    from deadtime.cost.delay_range import delay_cases

    if config.delay_range is None:
        return []
    rows = []
    for label, scenario in delay_cases(config.plant, config.scenario, config.delay_range):
        response, metrics, cost = _simulated(config, scenario)
        assert scenario.plant_delay is not None
        rows.append({"label": label, "theta": scenario.plant_delay.max_delay, "F": cost,
                     "diverged": bool(metrics.diverged[0]),
                     "y": _thin(response.y[0], step), "u": _thin(response.u[0], step)})
    return rows


def evaluate(config: LoopConfig) -> dict[str, Any]:
    """Response, costs, margins, stability interval and Bode data of the loop (and its
    responses at the ends of the page's delay range)."""
    from deadtime.analysis import loop_response, loop_robustness

    response, metrics, cost = _simulated(config, config.scenario)
    step = max(1, math.ceil(response.t.size / PLOT_POINTS))
    robust = loop_robustness(config.plant, config.structure, config.gains, points=20_001)
    m = robust.margins
    iv = robust.interval
    w = np.logspace(-3, 1.5, 400)
    with np.errstate(all="ignore"):
        L = loop_response(config.plant, config.structure, config.gains, w)
        mag = 20.0 * np.log10(np.abs(L))
        phase = np.degrees(np.unwrap(np.angle(L)))
    at = metrics.at(0)
    return {
        "F": cost,
        "metrics": {"iae": at.iae, "iau": at.iau, "overshoot": _finite(at.overshoot),
                    "settling_time": _finite(at.settling_time), "ise": at.ise},
        "diverged": bool(metrics.diverged[0]),
        "response": {"t": _thin(response.t, step), "r": _thin(response.r, step),
                     "y": _thin(response.y[0], step), "u": _thin(response.u[0], step)},
        "robustness": {
            "gain_margin": _finite(m.gain_margin), "phase_margin": _finite(m.phase_margin),
            "delay_margin": _finite(robust.delay_margin), "ms": _finite(m.ms),
            "gain_crossover": _finite(m.gain_crossover),
            "phase_crossover": _finite(m.phase_crossover),
            "gain_crossings": m.gain_crossings,
            "interval": ([_finite(iv.lo), _finite(iv.hi)]
                         if iv is not None and iv.nominal_stable else None),
            "nominal_stable": None if iv is None else iv.nominal_stable,
            "summary": robust.summary(),
        },
        "bode": {"w": w.tolist(), "mag_db": [_finite(x) for x in mag],
                 "phase_deg": [_finite(x) for x in phase]},
        "range_ends": _at_range_ends(config, step),
    }


def structure_info() -> dict[str, dict[str, Any]]:
    """Every structure's gains, default bounds and derivative, for the page's controls."""
    from deadtime.structures import STRUCTURE_NAMES, make_structure

    out = {}
    for key in STRUCTURE_NAMES:
        s = make_structure(key)
        out[key] = {"title": s.title, "gains": list(s.gain_names),
                    "bounds": {n: list(b) for n, b in zip(s.free_names, s.bounds, strict=True)},
                    "derivative": s.derivative, "predictor": s.uses_predictor}
    return out


def starting_gains(plant: Plant, key: str) -> dict[str, float]:
    """AMIGO PI settings on the plant's half-rule FOPDT model, as a stable place to
    start (zeros for the other gains; the open loop's gain 1), clipped to the bounds."""
    from deadtime.structures import make_structure
    from deadtime.tuning.rules import amigo_pi, half_rule_fopdt

    s = make_structure(key)
    try:
        pi = amigo_pi(half_rule_fopdt(plant))
    except (DeadtimeError, ZeroDivisionError, ValueError):
        pi = {"Kp": 0.1, "Ki": 0.01}
    if not all(math.isfinite(v) for v in pi.values()):
        pi = {"Kp": 0.1, "Ki": 0.01}
    values = {"K": 1.0, "Kp": pi["Kp"], "Kp1": pi["Kp"], "Ki": pi["Ki"]}
    bounds = dict(zip(s.free_names, s.bounds, strict=True))
    out = {}
    for name in s.gain_names:
        lo, hi = bounds.get(name, (-math.inf, math.inf))
        out[name] = float(min(max(values.get(name, 0.0), lo), hi))
    return out
