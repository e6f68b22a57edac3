"""The price of robustness: nominal F against the width of the guaranteed delay range.

For one plant, each structure is tuned for guaranteed delay ranges θ0·[1 − w,
1 + w] (w = 0, 5, 10, 20, 30 % by default) with the same optimizer, budget and
seeds; every tuned controller is stable over its range (exactly), and its F at
the nominal delay shows what the guarantee costs. The runs are an ordinary
campaign (one objective per width), so they run on any executor and resume
from a store.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from deadtime.analysis import stability_interval
from deadtime.campaign.executor import run_campaign
from deadtime.campaign.record import RunRecord
from deadtime.campaign.spec import Campaign, campaign_from_mapping
from deadtime.campaign.store import Store
from deadtime.cost.loop import Loop
from deadtime.errors import DeadtimeError

DEFAULT_WIDTHS = (0.0, 0.05, 0.1, 0.2, 0.3)


def width_label(width: float) -> str:
    return f"range_{100 * width:g}pct"


def tradeoff_campaign(plants: str | Sequence[str],
                      structures: Sequence[Any] = ("pipd", "sp-pipd", "msp-pipd"),
                      widths: Sequence[float] = DEFAULT_WIDTHS, *,
                      optimizer: Mapping[str, Any] | None = None, seeds: int = 5,
                      pop_size: int = 25, iterations: int = 30, w1: float = 10.0,
                      w2: float = 1.0, profiles: Sequence[str] = (), root_seed: int = 2026,
                      scenario: Mapping[str, Any] | None = None,
                      derivative: str = "ideal") -> Campaign:
    """The trade-off's runs as a campaign: one objective per range width (structures as
    a spec lists them: names or tables)."""
    if not widths:
        raise DeadtimeError("give at least one range width")
    for w in widths:
        if not (math.isfinite(w) and 0.0 <= w < 1.0):
            raise DeadtimeError(f"range widths are fractions in [0, 1), got {w!r}")
    objectives = {width_label(w): {"w1": w1, "w2": w2,
                                   "delay_range": [f"{-100 * w:g}%", f"{100 * w:g}%"],
                                   "delay_profiles": list(profiles)} for w in widths}
    return campaign_from_mapping({"campaign": {
        "name": "tradeoff", "root_seed": root_seed, "seeds": seeds, "pop_size": pop_size,
        "iterations": iterations, "derivative": derivative,
        "plants": [plants] if isinstance(plants, str) else list(plants),
        "structures": list(structures), "optimizers": [dict(optimizer or {"name": "hbo"})],
        "scenarios": [{"name": "nominal"} | dict(scenario or {})], "objectives": objectives,
    }}, where="trade-off")


def study_tradeoff_campaign(study: Campaign) -> Campaign | None:
    """A study's trade-off (its report settings), or None when it has none: its plants,
    structures, scenario, budget and root seed, one of its optimizers and the weights
    of one of its objectives."""
    settings = study.report
    if not settings.tradeoff_widths:
        return None
    optimizer = next(e.given for e in study.optimizers if e.label == settings.tradeoff_optimizer)
    weights = next(e.given for e in study.objectives if e.label == settings.tradeoff_objective)
    return tradeoff_campaign(
        [e.given for e in study.plants], [e.given for e in study.structures],
        settings.tradeoff_widths, optimizer=optimizer, seeds=settings.tradeoff_seeds,
        pop_size=study.pop_size, iterations=study.iterations, w1=weights["w1"],
        w2=weights["w2"], root_seed=study.root_seed, scenario=study.scenarios[0].given,
        derivative=study.derivative)


@dataclass(frozen=True)
class TradeoffPoint:
    """One tuned controller of the trade-off.

    Attributes:
        plant, structure, width, seed_index: which run (the range is θ0·[1 − w, 1 + w]).
        nominal_F: its F at the nominal delay (NaN if the run found no controller).
        robust_F: the tuned (worst-case) F.
        interval: its exact stability interval [lo, hi] in seconds.
        error: why the run has no controller (nothing covered the range).
    """

    plant: str
    structure: str
    width: float
    seed_index: int
    nominal_F: float
    robust_F: float
    interval: tuple[float, float]
    error: str | None = None


def tradeoff_points(campaign: Campaign, records: Sequence[RunRecord]) -> list[TradeoffPoint]:
    """Nominal F and the stability interval of every tuned controller."""
    widths = {e.label: (e.value.delay_range.high if e.value.delay_range else 0.0)
              for e in campaign.objectives}
    points = []
    for r in records:
        width = widths[r.labels.objective]
        plant = campaign.plant(r.labels.plant)
        if not r.done:
            points.append(TradeoffPoint(r.labels.plant, r.labels.structure, width,
                                        r.labels.seed_index, math.nan, math.nan,
                                        (math.nan, math.nan), r.error))
            continue
        structure = campaign.structure(r.labels.structure)
        objective = replace(campaign.objective(r.labels.objective), delay_range=None)
        nominal = Loop(plant, structure, r.gains, campaign.scenarios[0].value,
                       objective).evaluate().F
        iv = stability_interval(plant, structure, r.gains)
        points.append(TradeoffPoint(r.labels.plant, r.labels.structure, width,
                                    r.labels.seed_index, nominal, r.fun, (iv.lo, iv.hi)))
    return points


def robustness_tradeoff(campaign: Campaign, executor: int | Executor | None = None, *,
                        store: Store | None = None,
                        progress: bool | None = None) -> list[TradeoffPoint]:
    """Run a trade-off campaign (``tradeoff_campaign``) and return its points."""
    return tradeoff_points(campaign, run_campaign(campaign, executor, store=store,
                                                  progress=progress).records)


def summarize_tradeoff(points: Sequence[TradeoffPoint]) -> list[dict[str, float | str | int]]:
    """Per plant, structure and width (in the points' order): best and median nominal F
    over the seeds that found a controller, the price of the best against the
    narrowest width, and how many seeds found none."""
    rows: list[dict[str, float | str | int]] = []
    keys = sorted(dict.fromkeys((p.plant, p.structure, p.width) for p in points),
                  key=lambda k: (list(dict.fromkeys(p.plant for p in points)).index(k[0]),
                                 list(dict.fromkeys(p.structure for p in points)).index(k[1]),
                                 k[2]))
    base: dict[tuple[str, str], float] = {}
    for plant, structure, width in keys:
        mine = [p for p in points if (p.plant, p.structure, p.width) == (plant, structure, width)]
        found = [p.nominal_F for p in mine if math.isfinite(p.nominal_F)]
        best = min(found) if found else math.nan
        if math.isfinite(best):  # the price is against the narrowest range with a controller
            base.setdefault((plant, structure), best)
        rows.append({"plant": plant, "structure": structure, "width": width,
                     "best_nominal_F": best,
                     "median_nominal_F": float(np.median(found)) if found else math.nan,
                     "price": best / base[(plant, structure)] - 1.0
                     if (plant, structure) in base else math.nan,
                     "seeds_found": len(found), "seeds_without_controller": len(mine) - len(found)})
    return rows
