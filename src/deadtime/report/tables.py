"""The study's tables in the paper's shape (Tables 2–7) and beyond, as rows of dicts."""

from __future__ import annotations

from typing import Any

from deadtime.structures import make_structure
from deadtime.study.paper import PAPER_COST, PAPER_GAINS, StudyResult

GAIN_ORDER = ("Kp1", "Ki", "Kd", "Kp2", "Kc1", "Kc2")


def _at_bound(structure: str, gains: dict[str, float]) -> str:
    s = make_structure(structure)
    box = dict(zip(s.free_names, s.bounds, strict=True))
    hits = [n for n, (lo, hi) in box.items()
            if min(abs(gains[n] - lo), abs(gains[n] - hi)) <= 1e-6 * max(1.0, hi - lo)]
    return " ".join(hits)


def gains_table(result: StudyResult) -> list[dict[str, Any]]:
    """Tables 2/4/6: the best run's gains per cell, the paper's gains beside them."""
    rows = []
    for cell in result.cells():
        objective, plant, structure, optimizer = cell
        best = result.best_run(cell)
        if best is None:
            continue
        row: dict[str, Any] = {"objective": objective, "plant": plant, "structure": structure,
                               "optimizer": optimizer}
        row |= {g: best["gains"].get(g) for g in GAIN_ORDER}
        row["F_best"] = best["fun"]
        row["at_bound"] = _at_bound(structure, best["gains"])
        paper = PAPER_GAINS.get((plant, optimizer), {})
        row |= {f"paper_{g}": paper.get(g) for g in GAIN_ORDER[:4]}
        rows.append(row)
    return rows


def cost_table(result: StudyResult) -> list[dict[str, Any]]:
    """Tables 3/5/7: best and median F per cell, the paper's F beside them."""
    rows = []
    stats = {(r["objective"], r["plant"], r["structure"], r["optimizer"]): r
             for r in result.statistics()}
    for cell, s in stats.items():
        objective, plant, structure, optimizer = cell
        rows.append({"objective": objective, "plant": plant, "optimizer": optimizer,
                     "structure": structure, "F_best": s["best"], "F_median": s["median"],
                     "seeds": s["n"], "paper_F": PAPER_COST.get((plant, optimizer, structure))})
    return rows


def runs_table(result: StudyResult) -> list[dict[str, Any]]:
    rows = []
    for r in result.runs:
        row = {k: r[k] for k in ("objective", "plant", "structure", "optimizer", "seed_index",
                                 "index", "fun", "nfev", "nit", "seconds")}
        row |= {g: r["gains"].get(g) for g in GAIN_ORDER}
        row |= {m: r["metrics"][m] for m in ("iae", "iau", "overshoot", "settling_time",
                                             "diverged")}
        rows.append(row)
    return rows


def paper_gains_table(result: StudyResult) -> list[dict[str, Any]]:
    rows = []
    for r in result.paper_gains:
        row = {k: r[k] for k in ("plant", "optimizer", "structure")}
        row |= {g: r["gains"][g] for g in GAIN_ORDER[:4]}
        row |= {k: v for k, v in r.items() if k.startswith("F_")}
        row |= {m: r[m] for m in ("diverged", "diverged_at", "iae", "iau", "overshoot",
                                  "settling_time")}
        rows.append(row)
    return rows


def baselines_table(result: StudyResult) -> list[dict[str, Any]]:
    rows = []
    for r in result.baselines:
        if "error" in r:
            rows.append({"plant": r["plant"], "rule": r["rule"], "error": r["error"]})
            continue
        row = {"plant": r["plant"], "rule": r["rule"], "structure": r["structure"]}
        row |= dict(r["gains"])
        row |= {k: v for k, v in r.items() if k.startswith("F_")}
        row |= {m: r[m] for m in ("diverged", "iae", "iau", "overshoot", "settling_time")}
        rows.append(row)
    return rows


def verdicts_table(verdicts: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v[k] for k in ("objective", "claim", "verdict", "evidence")} for v in verdicts]
