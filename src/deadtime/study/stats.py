"""Statistics over seeds: per-cell summaries, rank-sum tests, convergence bands."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def summarize(values: Sequence[float]) -> dict[str, float]:
    """best, median, mean, std (ddof = 1), worst, q1, q3, iqr and n of final costs."""
    v = np.asarray(values, dtype=float)
    q1, median, q3 = np.percentile(v, [25, 50, 75])
    return {
        "n": int(v.size),
        "best": float(v.min()),
        "median": float(median),
        "mean": float(v.mean()),
        "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
        "worst": float(v.max()),
        "q1": float(q1),
        "q3": float(q3),
        "iqr": float(q3 - q1),
    }


def rank_sum(a: Sequence[float], b: Sequence[float]) -> tuple[float, float]:
    """Two-sided Mann–Whitney U (Wilcoxon rank-sum) statistic and p-value; NaN if undefined."""
    x, y = np.asarray(a, float), np.asarray(b, float)
    if x.size < 2 or y.size < 2 or (np.all(x == x[0]) and np.all(y == x[0])):
        return float("nan"), float("nan")
    from scipy.stats import mannwhitneyu  # 0.5 s to import: only for a study's table

    res = mannwhitneyu(x, y, alternative="two-sided")
    return float(res.statistic), float(res.pvalue)


def band(curves: Sequence[Sequence[float]]) -> dict[str, np.ndarray]:
    """Median and interquartile band of convergence curves of equal length."""
    arr = np.asarray(curves, dtype=float)
    q1, median, q3 = np.percentile(arr, [25, 50, 75], axis=0)
    return {"median": median, "q1": q1, "q3": q3}
