"""The robustness trade-off as a figure and CSV: nominal F against the guaranteed delay range."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from deadtime.files import write_csv
from deadtime.report.figures import COLORS, LABELS, SIZE, save
from deadtime.study.tradeoff import TradeoffPoint, summarize_tradeoff


def tradeoff_figure(points: Sequence[TradeoffPoint], title: str) -> Figure:
    """Best nominal F over the seeds (line) and their spread (band), one line per structure."""
    fig = Figure(figsize=SIZE)
    ax = fig.subplots()
    for structure in dict.fromkeys(p.structure for p in points):
        mine = [p for p in points if p.structure == structure]
        widths = sorted({p.width for p in mine})
        best, low, high, missing = [], [], [], []
        for w in widths:
            found = [p.nominal_F for p in mine if p.width == w and math.isfinite(p.nominal_F)]
            best.append(min(found) if found else math.nan)
            low.append(np.percentile(found, 25) if found else math.nan)
            high.append(np.percentile(found, 75) if found else math.nan)
            missing.append(not found)
        x = 100.0 * np.array(widths)
        color = COLORS.get(structure)
        ax.plot(x, best, "o-", color=color, label=f"{LABELS.get(structure, structure)} (best)")
        ax.fill_between(x, low, high, color=color, alpha=0.15, lw=0)
        for xi, gone in zip(x, missing, strict=True):
            if gone:  # no seed found a controller stable over this range
                ax.axvline(xi, color=color, ls=":", lw=1)
    ax.set_xlabel("guaranteed delay range ±w [% of θ0] (stable at every delay in it)")
    ax.set_ylabel("F at the nominal delay")
    ax.set_title(title, fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def write_tradeoff(points: Sequence[TradeoffPoint], out: Path, stem: str,
                   title: str) -> list[Path]:
    """``{stem}.csv`` (every run), ``{stem}_summary.csv`` and the figure (PNG, SVG)."""
    rows = [{"plant": p.plant, "structure": p.structure, "width": p.width,
             "seed_index": p.seed_index,
             "nominal_F": p.nominal_F, "robust_F": p.robust_F, "interval_lo": p.interval[0],
             "interval_hi": p.interval[1], "error": p.error} for p in points]
    write_csv(out / f"{stem}.csv", rows)
    write_csv(out / f"{stem}_summary.csv", summarize_tradeoff(points))
    return [out / f"{stem}.csv", out / f"{stem}_summary.csv",
            *save(tradeoff_figure(points, title), out, stem)]
