"""One loop as the page describes it, and everything the page shows of it.

The page sends its whole state as a plain dict; ``page_loop`` translates it into
the tables of ``deadtime.spec`` (the same readers as the CLI's and a spec's), so
every field is checked by the project's own validators, and a bad one comes back
as a ``FieldError`` keyed by the page's field, never an exception out of the
server. ``evaluate`` then gives the response, the costs, the margins with the
exact delay-stability interval, and the loop's Bode data, exactly as ``deadtime
simulate`` and ``deadtime margins`` compute them (``Loop.evaluate``,
``Loop.margins``), and with a delay range filled in, the response and F at its
two ends.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from deadtime.cost.delay_range import DelayRobustness
from deadtime.cost.loop import Evaluation, Loop
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.spec import SpecError
from deadtime.spec.values import is_blank

#: Samples per plotted trace at most (the costs use every sample).
PLOT_POINTS = 2000
#: Samples per simulation at most: the page redraws on every change.
MAX_SAMPLES = 200_000


class FieldError(DeadtimeError):
    """A bad value in one field of the page: ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(message)
        self.field = field


# The page's field for a spec key (the longest key it starts with; "gain:" + name for
# a gain or a fixed gain).
FIELDS = {"plant": "plant", "structure": "structure", "structure.model": "model",
          "structure.model_delay": "model_delay", "structure.filter_n": "filter_n",
          "structure.fr": "fr",
          "structure.fixed": "gains", "gains": "gains", "scenario": "scenario",
          "scenario.plant_delay": "delay_profile", "scenario.noise_seed": "noise",
          "objective": "weights", "objective.delay_range": "delay_range",
          "objective.ms_max": "ms_max"}


def field_of(key: str) -> str:
    """The page field a spec key is shown under."""
    for prefix in ("structure.fixed.", "gains."):
        if key.startswith(prefix):
            return "gain:" + key[len(prefix):]
    if key.startswith("scenario.") and key not in FIELDS:
        return key.split(".", 1)[1]
    for prefix in sorted(FIELDS, key=len, reverse=True):
        if key == prefix or key.startswith(prefix + "."):
            return FIELDS[prefix]
    return "page"


def _tables(data: Mapping[str, object]) -> dict[str, object]:
    """The page's state as the spec's tables."""
    from deadtime.spec import structure_has_model

    name = str(data.get("structure", "msp-pipd"))
    structure: dict[str, object] = {"name": name, "fixed": data.get("fixed"),
                                 "filter_n": data.get("filter_n")}
    if data.get("derivative") in ("ideal", "filtered"):
        structure["derivative"] = data["derivative"]
    try:
        predictor = structure_has_model(name)
    except DeadtimeError:
        predictor = False  # an unknown structure: read_structure names it
    if predictor:  # the model fields are hidden (and ignored) for the other structures
        structure |= {"model": data.get("model"), "model_delay": data.get("model_delay")}
        if not is_blank(data.get("fr")) and _has_filter(name):
            structure["fr"] = data.get("fr")
    scenario = data.get("scenario")
    if isinstance(scenario, Mapping):
        scenario = {("plant_delay" if k == "delay_profile" else k): v
                    for k, v in scenario.items()}
    return {"plant": str(data.get("plant", "")).strip() or "G2", "structure": structure,
            "gains": data.get("gains"), "scenario": scenario,
            "objective": {"w1": data.get("w1"), "w2": data.get("w2"),
                          "delay_range": data.get("delay_range"),
                          "ms_max": data.get("ms_max")}}


def _has_filter(name: str) -> bool:
    """Whether a structure of this name filters its prediction error (an ``fr`` field)."""
    from deadtime.structures import make_structure

    return "fr" in {f.name for f in dataclasses.fields(make_structure(name))}


def page_loop(data: object) -> Loop:
    """Check the page's state field by field (``FieldError`` names the first bad one)."""
    if not isinstance(data, Mapping):
        raise FieldError("page", "the page's state must be names with values")
    from deadtime.spec import (
        read_gains,
        read_objective,
        read_plant,
        read_scenario,
        read_structure,
    )

    tables = _tables(data)
    try:
        plant = read_plant(tables["plant"])
        structure = read_structure(tables["structure"])
        gains = read_gains(tables["gains"], structure)
        scenario = read_scenario(tables["scenario"], nominal=plant.delay)
        objective = read_objective(tables["objective"])
    except SpecError as exc:
        raise FieldError(field_of(exc.key), exc.detail) from None
    if scenario.steps + 1 > MAX_SAMPLES:
        raise FieldError("t_final", f"more than {MAX_SAMPLES:,} samples: raise dt or shorten "
                                    "the horizon (the page redraws on every change)")
    return Loop(plant, structure, gains, scenario, objective)


def parse_delay_range(text: str) -> DelayRobustness | None:
    """The page's "robust over delays" field (empty: None)."""
    from deadtime.spec import read_delay_range

    try:
        return read_delay_range({"delay_range": text}, "objective")
    except SpecError as exc:
        raise FieldError("delay_range", exc.detail) from None


def _thin(values: np.ndarray, step: int) -> list[float | None]:
    out = values[::step]
    if (values.size - 1) % step:
        out = np.r_[out, values[-1]]
    return [None if not math.isfinite(v) else float(v) for v in out]


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _trace(run: Evaluation, step: int) -> dict[str, object]:
    return {"y": _thin(run.response.y[0], step), "u": _thin(run.response.u[0], step)}


def evaluate(loop: Loop) -> dict[str, object]:
    """Response, costs, margins, stability interval and Bode data of the loop (and its
    responses at the ends of the page's delay range)."""
    from deadtime.analysis import loop_response

    runs = loop.cases() if loop.objective.delay_range is not None else [loop.evaluate()]
    run = runs[0]
    response = run.response
    step = max(1, math.ceil(response.t.size / PLOT_POINTS))
    robust = loop.margins(points=20_001)
    m = robust.margins
    iv = robust.interval
    w = np.logspace(-3, 1.5, 400)
    with np.errstate(all="ignore"):
        L = loop_response(loop.plant, loop.structure, loop.gains, w)
        mag = 20.0 * np.log10(np.abs(L))
        phase = np.degrees(np.unwrap(np.angle(L)))
    at = run.metrics
    ends = []
    for end in runs[1:]:  # constant true delays: the page gives no delay profiles
        delay = end.scenario.plant_delay
        assert delay is not None
        ends.append({"label": end.label, "theta": delay.max_delay, "F": end.F,
                     "diverged": end.diverged, **_trace(end, step)})
    return {
        "F": run.F,
        "metrics": {"iae": at.iae, "iau": at.iau, "overshoot": _finite(at.overshoot),
                    "settling_time": _finite(at.settling_time), "ise": at.ise},
        "diverged": run.diverged,
        "response": {"t": _thin(response.t, step), "r": _thin(response.r, step),
                     **_trace(run, step)},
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
        "range_ends": ends,
    }


def structure_info() -> dict[str, dict[str, object]]:
    """Every structure's gains, default bounds and derivative, for the page's controls."""
    from deadtime.structures import make_structure, structure_names

    out = {}
    for key in structure_names():
        s = make_structure(key)
        out[key] = {"title": s.title, "gains": list(s.gain_names),
                    "bounds": {n: list(b) for n, b in zip(s.free_names, s.bounds, strict=True)},
                    "derivative": s.derivative, "predictor": s.uses_predictor,
                    "filter": _has_filter(key)}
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
