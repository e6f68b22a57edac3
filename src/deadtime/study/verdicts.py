"""A verdict per claim of the paper, from the study's numbers, whatever the answer.

Each verdict is ``holds``, ``partly holds``, ``does not hold`` or ``not tested``,
with the evidence spelled out in numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from deadtime.campaign.record import RunRecord
from deadtime.cost.loop import Loop
from deadtime.cost.objective import BatchCost
from deadtime.simulate.simulator import Simulator
from deadtime.structures import OpenLoop
from deadtime.study.paper import PAPER_COST, paper_plant_name
from deadtime.study.result import StudyResult
from deadtime.study.robustness import SweepPoint
from deadtime.study.stats import rank_sum

OVERSHOOT_TOL = 2.0  # % : below this a response counts as free of overshoot
DEGRADED = 2.0  # a delay error that more than doubles F counts as a failure of robustness
ALPHA = 0.05


@dataclass(frozen=True)
class Verdict:
    """One claim judged under one objective.

    Attributes:
        verdict: "holds", "partly holds", "does not hold" or "not tested".
        evidence: the numbers behind it, in words.
        data: the same numbers, for results.json.
        cases: in how many of the cases tested the claim holds, of how many.
    """

    objective: str
    claim: str
    verdict: str
    evidence: str
    data: Mapping[str, object] = field(default_factory=dict)
    cases: tuple[int, int] = (0, 0)  # (cases where the claim holds, cases tested)


@dataclass
class _Evidence:
    """What a verdict is built from: a flag per case that tests the claim (True where
    it holds), the cases in words, and their numbers."""

    flags: list[bool] = field(default_factory=list)
    parts: list[str] = field(default_factory=list)
    data: dict[str, object] = field(default_factory=dict)

    def verdict(self, objective: str, claim: str, note: str = "") -> Verdict:
        return Verdict(objective, claim, _combine(self.flags), "; ".join(self.parts) + "."
                       + note, dict(self.data), (sum(self.flags), len(self.flags)))


def _untested(objective: str, claim: str, why: str) -> Verdict:
    return Verdict(objective, claim, "not tested", why)


def _combine(flags: list[bool]) -> str:
    if not flags:
        return "not tested"
    if all(flags):
        return "holds"
    return "partly holds" if any(flags) else "does not hold"


@dataclass(frozen=True)
class SetpointShape:
    """Overshoot (%), crossings of the reference outside the ±2 % band, final error."""

    overshoot: float
    crossings: int
    final_error: float


def setpoint_shape(result: StudyResult, run: RunRecord) -> SetpointShape:
    """Overshoot, reference crossings and final error of a run's set-point response."""
    plant = result.campaign.plant(run.labels.plant)
    structure = result.campaign.structure(run.labels.structure)
    scenario = result.scenario
    response = Loop(plant, structure, run.gains, scenario).evaluate().response
    start, end = Simulator(plant, structure, scenario).step_window()
    e = response.e[0, start:end]
    finite = e[np.isfinite(e)]
    # Crossings of the reference by excursions outside the ±2 % band (ripple inside
    # the band is not oscillation).
    band = 0.02 * abs(scenario.reference)
    signs = np.sign(finite[np.abs(finite) > band])
    crossings = int(np.count_nonzero(np.diff(signs) != 0))
    assert run.metrics is not None
    overshoot = run.metrics.overshoot
    return SetpointShape(0.0 if np.isnan(overshoot) else overshoot, crossings,
                         float(abs(finite[-1])) if finite.size else float("nan"))


def idle_cost(result: StudyResult, plant: str, objective: str) -> float:
    """F of u ≡ 0: what "no control at all" scores under an objective."""
    cost = BatchCost(result.campaign.plant(plant), OpenLoop(), result.scenario,
                     result.objective(objective))
    return float(cost(np.array([[0.0]]))[0])


def judge(result: StudyResult) -> list[Verdict]:
    """Every verdict, for every objective of the study."""
    out: list[Verdict] = []
    for objective in result.objectives:
        out += [_cost_check(result, objective), _main_claim(result, objective),
                _msp_shape(result, objective), _hbo_vs_fpa(result, objective),
                _msp_hbo_lowest(result, objective), _robustness(result, objective)]
    return out


def _best(result: StudyResult, objective: str, plant: str,
          structure: str) -> RunRecord | None:
    found = [result.best_run((objective, plant, structure, o)) for o in result.optimizers]
    runs = [r for r in found if r is not None]
    return min(runs, key=lambda r: r.fun) if runs else None


def _cost_check(result: StudyResult, objective: str) -> Verdict:
    claim = "The cost F rewards control: tuned controllers beat switching the controller off"
    ev = _Evidence()
    for plant in result.plants:
        idle = idle_cost(result, plant, objective)
        best = min((r for r in result.runs if r.labels.objective == objective
                    and r.labels.plant == plant), key=lambda r: r.fun, default=None)
        if best is None:
            continue
        shape = setpoint_shape(result, best)
        tracks = shape.final_error < 0.05
        ev.flags.append(best.fun < 0.95 * idle and tracks)
        name = paper_plant_name(result.campaign.plant(plant))
        paper = [v for (p, _, _), v in PAPER_COST.items() if p == name]
        ev.data[plant] = {"idle_F": idle, "best_F": best.fun, "best_cell":
                       f"{best.labels.structure}/{best.labels.optimizer}",
                       "final_error": shape.final_error,
                       "paper_F_min": min(paper) if paper else None}
        ev.parts.append(f"{plant}: u ≡ 0 scores F = {idle:.2f}; the best tuned controller "
                     f"({best.labels.structure}, {best.labels.optimizer}) F = {best.fun:.2f} "
                     f"with a set-point error of {shape.final_error:.3f} before the disturbance"
                     + (f"; the paper's lowest F is {min(paper):.2f}" if paper else ""))
    return ev.verdict(objective, claim)


def _main_claim(result: StudyResult, objective: str) -> Verdict:
    claim = "MSP+PI-PD reaches a lower F than the stand-alone PI-PD, for every plant"
    ev = _Evidence()
    if not {"msp-pipd", "pipd"} <= set(result.structures):
        return _untested(objective, claim, "needs pipd and msp-pipd cells")
    for plant in result.plants:
        msp, alone = _best(result, objective, plant, "msp-pipd"), _best(result, objective,
                                                                        plant, "pipd")
        if msp is None or alone is None:
            continue
        ev.flags.append(msp.fun < alone.fun)
        ev.data[plant] = {"msp_best": msp.fun, "pipd_best": alone.fun}
        ev.parts.append(f"{plant}: best MSP+PI-PD F = {msp.fun:.3f} vs best PI-PD "
                     f"F = {alone.fun:.3f}")
    return ev.verdict(objective, claim)


def _msp_shape(result: StudyResult, objective: str) -> Verdict:
    claim = ("Adding the MSP removes the oscillation and overshoot of the stand-alone PI-PD "
             f"(overshoot ≤ {OVERSHOOT_TOL:g} % and at most one crossing of the reference)")
    ev = _Evidence()
    absent: list[str] = []  # pairs whose PI-PD had nothing to remove: no evidence either way
    for plant in result.plants:
        for optimizer in ("hbo", "fpa"):
            msp = result.best_run((objective, plant, "msp-pipd", optimizer))
            alone = result.best_run((objective, plant, "pipd", optimizer))
            if msp is None or alone is None:
                continue
            a, m = setpoint_shape(result, alone), setpoint_shape(result, msp)
            premise = a.overshoot > OVERSHOOT_TOL or a.crossings >= 2
            removed = m.overshoot <= OVERSHOOT_TOL and m.crossings <= 1
            pair = f"{plant}/{optimizer.upper()}"
            ev.data[f"{plant}/{optimizer}"] = {"pipd": asdict(a), "msp": asdict(m),
                                            "premise": premise}
            text = (f"{pair}: PI-PD overshoot {a.overshoot:.1f} %, {a.crossings} crossings; "
                    f"MSP {m.overshoot:.1f} %, {m.crossings} crossings")
            if premise:
                ev.flags.append(removed)
            else:
                absent.append(pair)
                text += " (the PI-PD had neither: premise absent)"
            ev.parts.append(text)
    note = " No pair had overshoot or oscillation to remove." if absent and not ev.flags else ""
    return ev.verdict(objective, claim, note)


def _hbo_vs_fpa(result: StudyResult, objective: str) -> Verdict:
    claim = "HBO converges to a lower cost than FPA (median final F, two-sided rank-sum test)"
    if not {"hbo", "fpa"} <= set(result.optimizers):
        return _untested(objective, claim, "needs hbo and fpa cells")
    ev = _Evidence()
    for plant in result.plants:
        for structure in result.structures:
            h = result.costs((objective, plant, structure, "hbo"))
            f = result.costs((objective, plant, structure, "fpa"))
            if not h or not f:  # e.g. no seed found a controller for a delay range
                ev.parts.append(f"{plant} {structure}: no finished runs to compare "
                                f"(HBO {len(h)}, FPA {len(f)})")
                continue
            _, p = rank_sum(h, f)
            mh, mf = float(np.median(h)), float(np.median(f))
            ev.flags.append(mh < mf and p < ALPHA)
            ev.data[f"{plant}/{structure}"] = {"hbo_median": mh, "fpa_median": mf, "p": p}
            ev.parts.append(f"{plant} {structure}: HBO {mh:.3f} vs FPA {mf:.3f} (p = {p:.3g})")
    n = result.campaign.seeds
    note = f" With {n} seeds per cell." if n < 30 else ""
    return ev.verdict(objective, claim, note)


def _msp_hbo_lowest(result: StudyResult, objective: str) -> Verdict:
    claim = "MSP+PI-PD tuned by HBO has the lowest F for every plant (median over seeds)"
    ev = _Evidence()
    for plant in result.plants:
        target = result.costs((objective, plant, "msp-pipd", "hbo"))
        if not target:
            continue
        medians = {f"{s}/{o}": float(np.median(result.costs((objective, plant, s, o))))
                   for s in result.structures for o in result.optimizers
                   if result.costs((objective, plant, s, o))}
        paper_cells = {k: v for k, v in medians.items()
                       if k in ("pipd/hbo", "pipd/fpa", "msp-pipd/hbo", "msp-pipd/fpa")}
        lowest_paper = min(paper_cells, key=lambda k: paper_cells[k])
        lowest_all = min(medians, key=lambda k: medians[k])
        ev.flags.append(lowest_paper == "msp-pipd/hbo")
        ev.data[plant] = {"medians": medians, "lowest_of_paper_cells": lowest_paper,
                       "lowest_overall": lowest_all}
        ev.parts.append(f"{plant}: MSP/HBO median {medians['msp-pipd/hbo']:.3f}; lowest of the "
                     f"paper's four cells: {lowest_paper} ({paper_cells[lowest_paper]:.3f}); "
                     f"lowest of all: {lowest_all} ({medians[lowest_all]:.3f})")
    return ev.verdict(objective, claim)


def _robustness(result: StudyResult, objective: str) -> Verdict:
    """The paper's title: judged, per objective, on the best HBO controller of each plant.

    Under a nominal objective this asks whether nominal tuning gives robust
    controllers; under an objective with a delay range, whether tuning for
    robustness does. Stable means stable at every delay of the range (the exact
    interval), not only at the simulated points.
    """
    report = result.campaign.report
    deltas = report.delay_deltas
    goal = result.objective(objective).delay_range
    tuned = (f"MSP+PI-PD tuned for true delays {goal.describe()} of nominal" if goal
             else "nominally tuned MSP+PI-PD")
    claim = (f"The {tuned} stays stable at every plant delay from "
             f"{min(deltas):+.0%} to {max(deltas):+.0%} of nominal, within {DEGRADED:g}× its "
             f"nominal F there and under a sine-varying delay (±{report.sine_amplitude:.0%}, "
             f"period {report.sine_period:g} s); the model delay stays nominal")
    ev = _Evidence()
    for plant in result.plants:
        theta = result.campaign.plant(plant).delay
        span = (theta * (1.0 + min(deltas)), theta * (1.0 + max(deltas)))
        for structure in ("pipd", "msp-pipd"):
            cell = (objective, plant, structure, "hbo")
            points = [r.point for r in result.robustness if r.cell == cell]
            if not points:
                continue
            nominal = next((p.F for p in points if p.delta == 0.0), min(p.F for p in points))

            def label(p: SweepPoint) -> str:
                return "sine" if p.varying else f"δ = {p.delta:+.0%}"

            diverged = [label(p) for p in points if p.diverged]
            degraded = [label(p) for p in points if not p.diverged and p.F > DEGRADED * nominal]
            worst = max(p.F for p in points)
            interval = next((m.robustness.interval for m in result.margins if m.cell == cell),
                            None)
            covers = interval is not None and interval.nominal_stable \
                and interval.lo <= span[0] and span[1] <= interval.hi
            if structure == "msp-pipd":
                ev.flags.append(covers and not diverged and not degraded)
            ev.data[f"{plant}/{structure}"] = {
                "diverged_deltas": diverged, "degraded_deltas": degraded, "nominal_F": nominal,
                "worst_F": worst, "covers_range": covers,
                "interval": [interval.lo, interval.hi] if interval is not None else None}
            text = f"{plant} {structure} (HBO): nominal F = {nominal:.4g}, worst {worst:.4g}"
            if interval is not None and interval.nominal_stable:
                text += (f"; exactly stable for θ in [{interval.lo:.3g}, {interval.hi:.3g}] s "
                         f"({100 * (interval.lo / theta - 1):+.0f} % / "
                         f"{100 * (interval.hi / theta - 1):+.0f} %)")
            if diverged:
                text += f"; diverges at {', '.join(diverged)}"
            if degraded:
                text += f"; F above {DEGRADED:g}× nominal at {', '.join(degraded)}"
            ev.parts.append(text)
    return ev.verdict(objective, claim)
