"""Every structure tuned for load IAE at Ms ≤ each target: one campaign per plant.

A campaign underneath, so the runs are content-keyed, resumable from a store and
run on any executor (``deadtime.campaign``). Per plant: the structures below
(the predictors' model is the plant's identified model; the FSP's Fr the one for
a tuned controller, ``tuned_fsp_filter``; every derivative filtered at N = 10/L),
each tuned by HBO on the load experiment (unit load step, F = load IAE) with Ms ≤
each target, and the paper's MSP + PI-PD also without a bound (the HBO-tuned MSP
at its published setting, unconstrained) — docs/benchmark.md, "Optimal at equal Ms".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from deadtime.benchmark.batches import BatchPlant
from deadtime.benchmark.methods import FILTER_PER_DELAY, search_bounds
from deadtime.benchmark.models import Experiments, PlantModel
from deadtime.campaign.spec import Campaign, campaign_from_mapping
from deadtime.structures import make_structure
from deadtime.structures.filters import PredictionFilter, lead_lag

#: label → (structure key, options): the structures compared at equal Ms.
STRUCTURES: dict[str, tuple[str, dict[str, object]]] = {
    "PI": ("pid", {"fixed": {"Kd": 0.0}}),
    "PID": ("pid", {}),
    "PI-PD": ("pipd", {}),
    "SP-PI": ("sp-pi", {}),
    "SP-PI-PD": ("sp-pipd", {}),
    "MSP-PI-PD": ("msp-pipd", {}),
    "FSP-PI": ("fsp-pi", {}),
    "FSP-PI-PD": ("fsp-pipd", {}),
}
PAPER_STRUCTURE = "MSP-PI-PD"  # also tuned without a bound: the paper's method
#: what the structures are tuned for: the load IAE, or the IAE of a set-point step
#: followed, once it has settled (after the experiment's horizon T), by a load step
OBJECTIVES = {"load": "load IAE", "combined": "set-point + load IAE"}
FREE = "free"


def unusable(label: str, model: PlantModel) -> str | None:
    """Why a structure is not tuned for this plant (None: it is)."""
    if model.kind == "integrating" and not make_structure(STRUCTURES[label][0]).signals\
            .integrating_loads:
        return ("the classical Smith predictor is not internally stable on an integrating "
                "plant (a load leaves a drift): not tuned, counted as a failure")
    return None


def ms_label(bound: float) -> str:
    return f"ms-{bound:g}"


@dataclass(frozen=True)
class OptimalSettings:
    """How the optimal controllers are tuned."""

    optimizer: str = "hbo"
    pop_size: int = 25
    iterations: int = 30
    seeds: int = 2
    root_seed: int = 2027
    objectives: tuple[str, ...] = ("load",)  # and/or "combined" (``OBJECTIVES``)


def _entry(label: str, key: str, options: dict[str, object], model: PlantModel
           ) -> dict[str, object]:
    fixed = options.get("fixed", {})
    assert isinstance(fixed, dict)
    bounds = {k: list(v) for k, v in search_bounds(model, key).items() if k not in fixed}
    entry: dict[str, object] = {"name": key, "label": label, "bounds": bounds, **options}
    if "Kd" in bounds:
        entry |= {"derivative": "filtered", "filter_n": FILTER_PER_DELAY / model.delay}
    structure = make_structure(key)
    if structure.uses_predictor:
        entry["model"] = model.expression
    if structure.signals.prediction_filter:
        fr = tuned_fsp_filter(model)
        entry["fr"] = {"num": list(fr.num), "den": list(fr.den)}
    return entry


def tuned_fsp_filter(model: PlantModel) -> PredictionFilter:
    """The FSP's Fr for a tuned primary controller, Tf = L/2 as the rule's
    (docs/benchmark.md, "The FSP's filter"): the rule's β assumes the rule's own
    controller (a PI cancelling the model's pole; a P on an integrating model); for
    any controller with integral action that cancels nothing, the load response
    Pn·[1 − Fr·e^{−Ls}·T] (T the delay-free loop's complementary sensitivity, 1 at
    the model's pole and 1 − O(s²) at 0 on K/s) loses the slow pole −1/T with
    β = T[1 − (1 − Tf/T)e^{−L/T}] and its offset on K/s with β = L + 2Tf."""
    tf = model.delay / 2.0
    if model.kind == "integrating":
        return lead_lag(model.delay + 2.0 * tf, tf, 2)
    t = model.tau
    return lead_lag(t * (1.0 - (1.0 - tf / t) * math.exp(-model.delay / t)), tf, 1)


def _safe(label: str) -> str:
    return "".join(c if c.isalnum() or c in "_.-" else "_" for c in label)[:48] or "plant"


def optimal_campaigns(plant: BatchPlant, model: PlantModel, runs: Experiments,
                      ms_levels: Sequence[float], structures: Sequence[str],
                      settings: OptimalSettings) -> list[Campaign]:
    """The plant's campaigns: every structure at every bound for each objective, and
    the paper's MSP without a bound (for the load)."""
    horizon, dt = runs.load.t_final, runs.load.dt
    scenarios = {"load": {"name": "load", "t_final": horizon, "dt": dt, "reference": 0.0,
                          "disturbance": 1.0, "disturbance_time": 0.0},
                 "combined": {"name": "combined", "t_final": 2.0 * horizon, "dt": dt,
                              "reference": 1.0, "reference_time": 0.0, "disturbance": 1.0,
                              "disturbance_time": horizon}}
    base = {"root_seed": settings.root_seed, "seeds": settings.seeds,
            "pop_size": settings.pop_size, "iterations": settings.iterations,
            "plants": [str(plant.plant)],
            "optimizers": [{"name": settings.optimizer}],
            "scenarios": [scenarios[k] for k in settings.objectives]}
    entries = [_entry(label, *STRUCTURES[label], model) for label in structures
               if unusable(label, model) is None]
    out = []
    if ms_levels and entries:
        out.append(campaign_from_mapping({"campaign": base | {
            "name": f"benchmark-{_safe(plant.label)}", "structures": entries,
            "objectives": {ms_label(b): {"w1": 1.0, "w2": 0.0, "ms_max": b}
                           for b in ms_levels}}}, where="benchmark"))
    if PAPER_STRUCTURE in structures and "load" in settings.objectives:
        out.append(campaign_from_mapping({"campaign": base | {
            "scenarios": [scenarios["load"]],
            "name": f"benchmark-{_safe(plant.label)}-free",
            "structures": [_entry(PAPER_STRUCTURE, *STRUCTURES[PAPER_STRUCTURE], model)],
            "objectives": {FREE: {"w1": 1.0, "w2": 0.0}}}}, where="benchmark"))
    return out
