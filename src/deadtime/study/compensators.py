"""The dead-time compensators of record beside the paper's structure, at the same F and
at the same Ms.

The seed paper compares its modified Smith predictor (MSP) with structures known
to be fragile. The compensator the literature settled on since is the filtered
Smith predictor (FSP) of Normey-Rico & Camacho, and in industry Hägglund's
predictive PI (PPI). For each plant of the study this runs, as one campaign:

* FSP + PI-PD (the paper's primary controller in the FSP, filtered derivative,
  the plant as its model) with Fr = the FSP rule's filter for the plant's
  half-rule FOPDT (β cancelling its slow pole, Tf = L/2: ``fsp_rule``), and
  MSP + PI-PD, both tuned by the trade-off's optimizer with its objective's
  weights and seeds, once freely and once with Ms ≤ each ``compensator_ms``
  bound (Ms-constrained tuning);

and, by rule alone (no tuning), the FSP-PI and the PPI. Every controller's F,
Ms and exact delay-stability interval go into one table.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass, field, replace

import numpy as np

from deadtime.analysis import loop_robustness
from deadtime.campaign.executor import on_executor
from deadtime.campaign.record import RunRecord
from deadtime.campaign.spec import Campaign, campaign_from_mapping
from deadtime.cost.loop import Loop
from deadtime.cost.objective import Objective
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures.base import Structure
from deadtime.tuning.rules import CompensatorDesign, first_order, fsp_rule, ppi_rule

FSP_LABEL, MSP_LABEL = "fsp-pipd", "msp-pipd"


def ms_label(bound: float | None) -> str:
    """The objective label of a bound (None: unconstrained)."""
    return "free" if bound is None else f"ms-{bound:g}"


def compensator_campaigns(study: Campaign) -> list[Campaign]:
    """One campaign per plant of the study whose FOPDT fit the FSP rule takes; none
    when the study's report asks for no comparison (``compensator_ms`` empty)."""
    settings = study.report
    if not settings.compensator_ms:
        return []
    optimizer = next(e.given for e in study.optimizers if e.label == settings.tradeoff_optimizer)
    weights = next(e.given for e in study.objectives if e.label == settings.tradeoff_objective)
    base = {"w1": weights["w1"], "w2": weights["w2"]}
    objectives = {ms_label(None): base} | {ms_label(b): base | {"ms_max": b}
                                          for b in settings.compensator_ms}
    out = []
    for entry in study.plants:
        try:
            fr = fsp_rule(entry.value).structure.error_filter
        except (DeadtimeError, ValueError):
            continue  # (the half rule needs real, stable poles and no zeros)
        out.append(campaign_from_mapping({"campaign": {
            "name": f"compensators-{_safe(entry.label)}", "root_seed": study.root_seed,
            "seeds": settings.tradeoff_seeds, "pop_size": study.pop_size,
            "iterations": study.iterations, "derivative": study.derivative,
            "plants": [entry.given],
            "structures": [{"name": "fsp-pipd", "label": FSP_LABEL, "derivative": "filtered",
                            "fr": {"num": list(fr.num), "den": list(fr.den)}},
                           {"name": "msp-pipd", "label": MSP_LABEL}],
            "optimizers": [dict(optimizer)], "scenarios": [dict(study.scenarios[0].given)],
            "objectives": objectives,
        }}, where="compensators"))
    return out


def _safe(label: str) -> str:
    return "".join(c if c.isalnum() or c in "_.-" else "_" for c in label)[:40] or "plant"


@dataclass(frozen=True)
class CompensatorRow:
    """One compensator on one plant.

    Attributes:
        plant, controller: which (controller: "FSP + PI-PD, Ms <= 1.6 (HBO)" …).
        source: "tuned" (best of the seeds) or "rule".
        F: its F under the comparison's weights (NaN: no controller met the bound).
        F_median: the median over the seeds (tuned), NaN for a rule.
        seeds: tuned runs, and how many found a controller.
        ms: its Ms; delay_lo_pct, delay_hi_pct: its exact stability interval
            relative to θ0 (%).
        filter: the FSP's Fr, if any.
        note: why it has no controller, if it has none.
        gains: the controller's gains (empty without one).
    """

    plant: str
    controller: str
    source: str
    F: float
    F_median: float
    seeds: tuple[int, int]
    ms: float
    delay_lo_pct: float
    delay_hi_pct: float
    filter: str = ""
    note: str = ""
    gains: Mapping[str, float] = field(default_factory=dict)


def measured_row(row: CompensatorRow, plant: Plant, structure: Structure,
                 gains: Mapping[str, float], scenario: Scenario, weights: Objective,
                 with_cost: bool) -> CompensatorRow:
    """``row`` with its loop's Ms and exact delay interval (and, ``with_cost``, its F in
    the study's scenario): the measuring part, a task on the study's executor."""
    loop = Loop(plant, structure, gains, scenario, weights)
    robust = loop_robustness(plant, loop.structure, loop.gains, points=20_001)
    lo, hi = robust.relative_interval()
    return replace(row, ms=robust.margins.ms, delay_lo_pct=100.0 * lo, delay_hi_pct=100.0 * hi,
                   F=loop.evaluate().F if with_cost else row.F)


def compensator_rows(study: Campaign, campaigns: Sequence[Campaign],
                     records: Sequence[Sequence[RunRecord]],
                     executor: int | Executor | None = None) -> list[CompensatorRow]:
    """The table: per plant, the tuned FSP and MSP at each bound, then the two rules;
    each controller measured on ``executor`` (``measured_row``; here without one)."""
    settings = study.report
    weights = next(e.value for e in study.objectives if e.label == settings.tradeoff_objective)
    scenario = study.scenarios[0].value
    rows: list[Future[CompensatorRow]] = []
    for campaign, runs in zip(campaigns, records, strict=True):
        plant_entry = campaign.plants[0]
        plant = plant_entry.value
        for structure_label, title in ((FSP_LABEL, "FSP + PI-PD"), (MSP_LABEL, "MSP + PI-PD")):
            structure = campaign.structure(structure_label)
            fr = structure.error_filter
            for objective in campaign.objectives:
                mine = [r for r in runs if r.labels.structure == structure_label
                        and r.labels.objective == objective.label]
                done = [r for r in mine if r.done]
                bound = objective.value.ms_max
                name = f"{title}, " + ("free tuning" if bound is None else f"Ms <= {bound:g}")
                if not done:
                    note = next((r.error or "" for r in mine), "")
                    rows.append(_ready(CompensatorRow(
                        plant_entry.label, name, "tuned", math.nan, math.nan, (len(mine), 0),
                        math.nan, math.nan, math.nan, "" if fr.is_identity else fr.describe(),
                        note)))
                    continue
                best = min(done, key=lambda r: r.fun)
                row = CompensatorRow(
                    plant_entry.label, name, "tuned", best.fun,
                    float(np.median([r.fun for r in done])), (len(mine), len(done)), math.nan,
                    math.nan, math.nan, "" if fr.is_identity else fr.describe(),
                    gains=dict(best.gains))
                rows.append(on_executor(executor, measured_row, row, plant, structure,
                                        best.gains, scenario, weights, False))
        for name, design in compensator_rules(plant):
            if isinstance(design, str):
                rows.append(_ready(CompensatorRow(plant_entry.label, name, "rule", math.nan,
                                                  math.nan, (0, 0), math.nan, math.nan,
                                                  math.nan, note=design)))
                continue
            fr = design.structure.error_filter
            row = CompensatorRow(plant_entry.label, name, "rule", math.nan, math.nan, (0, 0),
                                 math.nan, math.nan, math.nan,
                                 "" if fr.is_identity else fr.describe(),
                                 gains=dict(design.gains))
            rows.append(on_executor(executor, measured_row, row, plant, design.structure,
                                    design.gains, scenario, weights, True))
    return [job.result() for job in rows]


def _ready(row: CompensatorRow) -> Future[CompensatorRow]:
    return on_executor(None, lambda: row)


def compensator_rules(plant: Plant) -> list[tuple[str, CompensatorDesign | str]]:
    """The FSP rule (its defaults, and its filter for ±20 % of the model's delay) and
    the PPI on the plant's FOPDT model, or why a rule does not apply."""
    def designs() -> list[tuple[str, CompensatorDesign]]:
        delay = first_order(plant, None)[2]
        return [("FSP-PI, rule (T0 = L, Tf = L/2)", fsp_rule(plant)),
                ("FSP-PI, rule for ±20 % of L", fsp_rule(plant, delay_uncertainty=0.2 * delay)),
                ("PPI (Hägglund), rule", ppi_rule(plant))]

    try:
        return list(designs())
    except (DeadtimeError, ValueError) as exc:
        return [("FSP-PI and PPI rules", str(exc))]


def compensator_summary(rows: Sequence[CompensatorRow]) -> str:
    """One paragraph: per plant and setting, how the MSP's best F compares with the FSP's,
    with their Ms and delay intervals."""
    parts = []
    for plant in dict.fromkeys(r.plant for r in rows):
        mine = [r for r in rows if r.plant == plant and r.source == "tuned"]
        settings = dict.fromkeys(r.controller.split(", ", 1)[1] for r in mine)
        phrases = []
        for setting in settings:
            fsp = next((r for r in mine if r.controller == f"FSP + PI-PD, {setting}"), None)
            msp = next((r for r in mine if r.controller == f"MSP + PI-PD, {setting}"), None)
            if fsp is None or msp is None or math.isnan(fsp.F) or math.isnan(msp.F):
                phrases.append(f"{setting}: one of the two found no controller")
                continue
            winner, loser = (("MSP", "FSP") if msp.F < fsp.F else ("FSP", "MSP"))
            gap = 100.0 * abs(msp.F - fsp.F) / min(msp.F, fsp.F)
            phrases.append(
                f"{setting}: {winner} F {min(msp.F, fsp.F):.4g} against {loser} "
                f"{max(msp.F, fsp.F):.4g} ({gap:.1f} % lower; Ms {msp.ms:.2f} MSP, "
                f"{fsp.ms:.2f} FSP; stable for {_span(msp)} MSP, {_span(fsp)} FSP of θ0)")
        parts.append(f"{plant} — " + "; ".join(phrases))
    return ". ".join(parts) + "." if parts else ""


def _span(row: CompensatorRow) -> str:
    if math.isnan(row.delay_lo_pct):
        return "n/a"
    return f"{row.delay_lo_pct:+.0f} %/{row.delay_hi_pct:+.0f} %"
