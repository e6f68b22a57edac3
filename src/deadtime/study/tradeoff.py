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
from deadtime.cost.objective import BatchCost
from deadtime.errors import DeadtimeError

DEFAULT_WIDTHS = (0.0, 0.05, 0.1, 0.2, 0.3)


def width_label(width: float) -> str:
    return f"range_{100 * width:g}pct"


def tradeoff_campaign(plant: str, structures: Sequence[str] = ("pipd", "sp-pipd", "msp-pipd"),
                      widths: Sequence[float] = DEFAULT_WIDTHS, *,
                      optimizer: Mapping[str, Any] | None = None, seeds: int = 5,
                      pop_size: int = 25, iterations: int = 30, w1: float = 10.0,
                      w2: float = 1.0, profiles: Sequence[str] = (), root_seed: int = 2026,
                      scenario: Mapping[str, Any] | None = None,
                      derivative: str = "ideal") -> Campaign:
    """The trade-off's runs as a campaign: one objective per range width."""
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
        "iterations": iterations, "derivative": derivative, "plants": [plant],
        "structures": list(structures), "optimizers": [dict(optimizer or {"name": "hbo"})],
        "scenarios": [{"name": "nominal", **(scenario or {})}], "objectives": objectives,
    }}, where="trade-off")


@dataclass(frozen=True)
class TradeoffPoint:
    """One tuned controller of the trade-off.

    Attributes:
        structure, width, seed_index: which run (the range is θ0·[1 − w, 1 + w]).
        nominal_F: its F at the nominal delay (NaN if the run found no controller).
        robust_F: the tuned (worst-case) F.
        interval: its exact stability interval [lo, hi] in seconds.
        error: why the run has no controller (nothing covered the range).
    """

    structure: str
    width: float
    seed_index: int
    nominal_F: float
    robust_F: float
    interval: tuple[float, float]
    error: str | None = None


def tradeoff_points(campaign: Campaign, records: Sequence[RunRecord]) -> list[TradeoffPoint]:
    """Nominal F and the stability interval of every tuned controller."""
    plant = campaign.plants[0].value
    widths = {e.label: (e.value.robustness.high if e.value.robustness else 0.0)
              for e in campaign.objectives}
    points = []
    for r in records:
        width = widths[r.labels.objective]
        if not r.done:
            points.append(TradeoffPoint(r.labels.structure, width, r.labels.seed_index,
                                        math.nan, math.nan, (math.nan, math.nan), r.error))
            continue
        structure = campaign.structure(r.labels.structure)
        objective = replace(campaign.objective(r.labels.objective), robustness=None)
        cost = BatchCost(plant, structure, campaign.scenarios[0].value, objective)
        nominal = float(cost(structure.free_from_mapping(r.gains))[0])
        iv = stability_interval(plant, structure, r.gains)
        points.append(TradeoffPoint(r.labels.structure, width, r.labels.seed_index, nominal,
                                    r.fun, (iv.lo, iv.hi)))
    return points


def robustness_tradeoff(campaign: Campaign, executor: int | Executor | None = None, *,
                        store: Store | None = None,
                        progress: bool | None = None) -> list[TradeoffPoint]:
    """Run a trade-off campaign (``tradeoff_campaign``) and return its points."""
    return tradeoff_points(campaign, run_campaign(campaign, executor, store=store,
                                                  progress=progress).records)


def summarize_tradeoff(points: Sequence[TradeoffPoint]) -> list[dict[str, float | str | int]]:
    """Per structure and width: best and median nominal F over the seeds that found a
    controller, the price against width 0, and how many seeds found none."""
    rows: list[dict[str, float | str | int]] = []
    keys = dict.fromkeys((p.structure, p.width) for p in points)
    base: dict[str, float] = {}
    for structure, width in sorted(keys, key=lambda k: (k[0], k[1])):
        found = [p.nominal_F for p in points if (p.structure, p.width) == (structure, width)
                 and math.isfinite(p.nominal_F)]
        failed = sum(1 for p in points if (p.structure, p.width) == (structure, width)
                     and not math.isfinite(p.nominal_F))
        best = min(found) if found else math.nan
        if width == 0.0:
            base[structure] = best
        rows.append({"structure": structure, "width": width, "best_nominal_F": best,
                     "median_nominal_F": float(np.median(found)) if found else math.nan,
                     "price_vs_0": best / base[structure] - 1.0
                     if structure in base and math.isfinite(best) else math.nan,
                     "seeds_found": len(found), "seeds_without_controller": failed})
    return rows
