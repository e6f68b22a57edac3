"""A verdict per claim of the paper, from the study's numbers, whatever the answer.

Each verdict is ``holds``, ``partly holds``, ``does not hold`` or ``not tested``,
with the evidence spelled out in numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from deadtime.plant.catalog import get_plant
from deadtime.simulate import simulate
from deadtime.simulate.simulator import Simulator
from deadtime.structures import OpenLoop, make_structure
from deadtime.study.paper import PAPER_COST, StudyResult
from deadtime.study.stats import rank_sum

OVERSHOOT_TOL = 2.0  # % : below this a response counts as free of overshoot
DEGRADED = 2.0  # a delay error that more than doubles F counts as a failure of robustness
ALPHA = 0.05


def _verdict(objective: str, claim: str, verdict: str, evidence: str,
             data: dict[str, Any] | None = None) -> dict[str, Any]:
    return {"objective": objective, "claim": claim, "verdict": verdict, "evidence": evidence,
            "data": data or {}}


def _combine(flags: list[bool]) -> str:
    if not flags:
        return "not tested"
    if all(flags):
        return "holds"
    return "partly holds" if any(flags) else "does not hold"


def setpoint_shape(result: StudyResult, run: dict[str, Any]) -> dict[str, float]:
    """Overshoot, reference crossings and final error of a run's set-point response."""
    plant = get_plant(run["plant"])
    structure = make_structure(run["structure"], derivative=result.config.derivative)
    scenario = result.config.scenario()
    response = simulate(plant, structure, run["gains"], scenario)
    start, end = Simulator(plant, structure, scenario).step_window()
    e = response.e[0, start:end]
    finite = e[np.isfinite(e)]
    # Crossings of the reference by excursions outside the ±2 % band (ripple inside
    # the band is not oscillation).
    band = 0.02 * abs(scenario.reference)
    signs = np.sign(finite[np.abs(finite) > band])
    crossings = int(np.count_nonzero(np.diff(signs) != 0))
    return {"overshoot": float(run["metrics"]["overshoot"] or 0.0), "crossings": crossings,
            "final_error": float(abs(finite[-1])) if finite.size else float("nan")}


def idle_cost(result: StudyResult, plant_name: str, objective: str) -> float:
    """F of u ≡ 0: what "no control at all" scores under an objective."""
    from deadtime.cost.objective import BatchCost

    cost = BatchCost(get_plant(plant_name), OpenLoop(), result.config.scenario(),
                     result.config.objective(objective))
    return float(cost(np.array([[0.0]]))[0])


def judge(result: StudyResult) -> list[dict[str, Any]]:
    """Every verdict, for every objective of the study."""
    out: list[dict[str, Any]] = []
    for objective in result.config.objectives:
        out += [_cost_check(result, objective), _main_claim(result, objective),
                _msp_shape(result, objective), _hbo_vs_fpa(result, objective),
                _msp_hbo_lowest(result, objective), _robustness(result, objective)]
    return out


def _best(result: StudyResult, objective: str, plant: str, structure: str,
          optimizers: tuple[str, ...] | None = None) -> dict[str, Any] | None:
    found = [result.best_run((objective, plant, structure, o))
             for o in (optimizers or result.config.optimizers)]
    runs = [r for r in found if r is not None]
    return min(runs, key=lambda r: r["fun"]) if runs else None


def _cost_check(result: StudyResult, objective: str) -> dict[str, Any]:
    claim = "The cost F rewards control: tuned controllers beat switching the controller off"
    flags, parts, data = [], [], {}
    for plant in result.config.plants:
        idle = idle_cost(result, plant, objective)
        best = min((r for r in result.runs if r["objective"] == objective
                    and r["plant"] == plant), key=lambda r: r["fun"], default=None)
        if best is None:
            continue
        shape = setpoint_shape(result, best)
        tracks = shape["final_error"] < 0.05
        flags.append(best["fun"] < 0.95 * idle and tracks)
        paper = [v for (p, _, _), v in PAPER_COST.items() if p == plant]
        data[plant] = {"idle_F": idle, "best_F": best["fun"], "best_cell":
                       f"{best['structure']}/{best['optimizer']}",
                       "final_error": shape["final_error"],
                       "paper_F_min": min(paper) if paper else None}
        parts.append(f"{plant}: u ≡ 0 scores F = {idle:.2f}; the best tuned controller "
                     f"({best['structure']}, {best['optimizer']}) F = {best['fun']:.2f} with a "
                     f"set-point error of {shape['final_error']:.3f} before the disturbance"
                     + (f"; the paper's lowest F is {min(paper):.2f}" if paper else ""))
    return _verdict(objective, claim, _combine(flags), "; ".join(parts) + ".", data)


def _main_claim(result: StudyResult, objective: str) -> dict[str, Any]:
    claim = "MSP+PI-PD reaches a lower F than the stand-alone PI-PD, for every plant"
    flags, parts, data = [], [], {}
    if not {"msp-pipd", "pipd"} <= set(result.config.structures):
        return _verdict(objective, claim, "not tested", "needs pipd and msp-pipd cells")
    for plant in result.config.plants:
        msp, alone = _best(result, objective, plant, "msp-pipd"), _best(result, objective,
                                                                        plant, "pipd")
        if msp is None or alone is None:
            continue
        flags.append(msp["fun"] < alone["fun"])
        data[plant] = {"msp_best": msp["fun"], "pipd_best": alone["fun"]}
        parts.append(f"{plant}: best MSP+PI-PD F = {msp['fun']:.3f} vs best PI-PD "
                     f"F = {alone['fun']:.3f}")
    return _verdict(objective, claim, _combine(flags), "; ".join(parts) + ".", data)


def _msp_shape(result: StudyResult, objective: str) -> dict[str, Any]:
    claim = ("Adding the MSP removes the oscillation and overshoot of the stand-alone PI-PD "
             f"(overshoot ≤ {OVERSHOOT_TOL:g} % and at most one crossing of the reference)")
    flags, parts, data = [], [], {}
    for plant in result.config.plants:
        for optimizer in ("hbo", "fpa"):
            msp = result.best_run((objective, plant, "msp-pipd", optimizer))
            alone = result.best_run((objective, plant, "pipd", optimizer))
            if msp is None or alone is None:
                continue
            a, m = setpoint_shape(result, alone), setpoint_shape(result, msp)
            premise = a["overshoot"] > OVERSHOOT_TOL or a["crossings"] >= 2
            removed = m["overshoot"] <= OVERSHOOT_TOL and m["crossings"] <= 1
            flags.append(premise and removed)
            data[f"{plant}/{optimizer}"] = {"pipd": a, "msp": m}
            parts.append(f"{plant}/{optimizer.upper()}: PI-PD overshoot {a['overshoot']:.1f} %, "
                         f"{a['crossings']} crossings; MSP {m['overshoot']:.1f} %, "
                         f"{m['crossings']} crossings")
    return _verdict(objective, claim, _combine(flags), "; ".join(parts) + ".", data)


def _hbo_vs_fpa(result: StudyResult, objective: str) -> dict[str, Any]:
    claim = "HBO converges to a lower cost than FPA (median final F, two-sided rank-sum test)"
    if not {"hbo", "fpa"} <= set(result.config.optimizers):
        return _verdict(objective, claim, "not tested", "needs hbo and fpa cells")
    flags, parts, data = [], [], {}
    for plant in result.config.plants:
        for structure in result.config.structures:
            h = result.costs((objective, plant, structure, "hbo"))
            f = result.costs((objective, plant, structure, "fpa"))
            _, p = rank_sum(h, f)
            mh, mf = float(np.median(h)), float(np.median(f))
            flags.append(mh < mf and p < ALPHA)
            data[f"{plant}/{structure}"] = {"hbo_median": mh, "fpa_median": mf, "p": p}
            parts.append(f"{plant} {structure}: HBO {mh:.3f} vs FPA {mf:.3f} (p = {p:.3g})")
    n = result.config.seeds
    note = f" With {n} seeds per cell." if n < 30 else ""
    return _verdict(objective, claim, _combine(flags), "; ".join(parts) + "." + note, data)


def _msp_hbo_lowest(result: StudyResult, objective: str) -> dict[str, Any]:
    claim = "MSP+PI-PD tuned by HBO has the lowest F for every plant (median over seeds)"
    flags, parts, data = [], [], {}
    for plant in result.config.plants:
        target = result.costs((objective, plant, "msp-pipd", "hbo"))
        if not target:
            continue
        medians = {f"{s}/{o}": float(np.median(result.costs((objective, plant, s, o))))
                   for s in result.config.structures for o in result.config.optimizers
                   if result.costs((objective, plant, s, o))}
        paper_cells = {k: v for k, v in medians.items()
                       if k in ("pipd/hbo", "pipd/fpa", "msp-pipd/hbo", "msp-pipd/fpa")}
        lowest_paper = min(paper_cells, key=lambda k: paper_cells[k])
        lowest_all = min(medians, key=lambda k: medians[k])
        flags.append(lowest_paper == "msp-pipd/hbo")
        data[plant] = {"medians": medians, "lowest_of_paper_cells": lowest_paper,
                       "lowest_overall": lowest_all}
        parts.append(f"{plant}: MSP/HBO median {medians['msp-pipd/hbo']:.3f}; lowest of the "
                     f"paper's four cells: {lowest_paper} ({paper_cells[lowest_paper]:.3f}); "
                     f"lowest of all: {lowest_all} ({medians[lowest_all]:.3f})")
    return _verdict(objective, claim, _combine(flags), "; ".join(parts) + ".", data)


def _robustness(result: StudyResult, objective: str) -> dict[str, Any]:
    deltas = result.config.delay_deltas
    claim = (f"The tuned MSP+PI-PD stays stable, within {DEGRADED:g}× its nominal F, when the "
             f"plant delay varies by {min(deltas):+.0%} to {max(deltas):+.0%} and under a "
             f"sine-varying delay (±{result.config.sine_amplitude:.0%}, period "
             f"{result.config.sine_period:g} s); the model delay stays nominal")
    flags, parts, data = [], [], {}
    for plant in result.config.plants:
        for structure in ("pipd", "msp-pipd"):
            rows = [r for r in result.robustness if r["objective"] == objective
                    and r["plant"] == plant and r["structure"] == structure
                    and r["optimizer"] == "hbo"]
            if not rows:
                continue
            nominal = next((r["F"] for r in rows if r["delta"] == 0.0), min(r["F"] for r in rows))

            def label(r: dict[str, Any]) -> str:
                return "sine" if r["delta"] is None else f"δ = {r['delta']:+.0%}"

            diverged = [label(r) for r in rows if r["diverged"]]
            degraded = [label(r) for r in rows
                        if not r["diverged"] and r["F"] > DEGRADED * nominal]
            worst = max(r["F"] for r in rows)
            if structure == "msp-pipd":
                flags.append(not diverged and not degraded)
            data[f"{plant}/{structure}"] = {"diverged_deltas": diverged,
                                            "degraded_deltas": degraded, "nominal_F": nominal,
                                            "worst_F": worst}
            text = f"{plant} {structure} (HBO): nominal F = {nominal:.4g}, worst {worst:.4g}"
            if diverged:
                text += f"; diverges at {', '.join(diverged)}"
            if degraded:
                text += f"; F above {DEGRADED:g}× nominal at {', '.join(degraded)}"
            parts.append(text)
    return _verdict(objective, claim, _combine(flags), "; ".join(parts) + ".", data)
