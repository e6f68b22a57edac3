"""The paper study's HTML page: its prose (what the paper leaves open, how to read each
table) and its layout, from the rows and figures ``write_report`` made."""

from __future__ import annotations

import html as _html
from pathlib import Path

from deadtime.report.html import VERDICT_CLASS, embed_png, folded, page, table
from deadtime.report.tables import PAPER_COLUMNS, TableRow
from deadtime.study.result import StudyResult
from deadtime.study.verdicts import Verdict


def _links(names: list[str], folder: str, ext: str) -> str:
    return " · ".join(f'<a href="{folder}/{n}.{ext}">{n}.{ext}</a>' for n in names)


def _verdict_grid(result: StudyResult, verdicts: list[Verdict]) -> str:
    """A claim per row, an objective per column: each cell its verdict, coloured, with
    the evidence folded under how many of the cases tested hold (six rows: one screen)."""
    objectives = list(result.objectives)
    by_objective = {o: [v for v in verdicts if v.objective == o] for o in objectives}
    lead = "tracking" if "tracking" in objectives else objectives[0]
    head = "".join(f"<th>{_html.escape(o)}</th>" for o in objectives)
    body = []
    for i, claim in enumerate(v.claim for v in by_objective[lead]):
        cells = []
        for o in objectives:
            if i >= len(by_objective[o]):
                cells.append("<td></td>")
                continue
            v = by_objective[o][i]
            holds, tested = v.cases
            summary = f"{v.verdict} ({holds} of {tested})" if tested else v.verdict
            text = ("" if v.claim == claim else f"<i>{_html.escape(v.claim)}</i>: ") + \
                _html.escape(v.evidence)
            cells.append(f"<td class='text {VERDICT_CLASS.get(v.verdict, '')}'>"
                         f"{folded(summary, text)}</td>")
        body.append(f"<tr><td class='text'>{_html.escape(claim)}</td>{''.join(cells)}</tr>")
    return (f"<table><tr><th>claim of the paper</th>{head}</tr>{''.join(body)}</table>"
            "<p>Each verdict opens to its evidence; (a of b): the claim holds in a of the b "
            "cases tested (plants, or plant × structure cells).</p>")


def _headline(result: StudyResult, rows: list[TableRow]) -> str:
    """Best F per plant and structure under the objective the claims are judged by
    ("tracking" when the study has it), with the optimizer that reached it."""
    objective = "tracking" if "tracking" in result.objectives else result.objectives[0]
    table_rows = []
    for plant in result.plants:
        row: TableRow = {"plant": plant}
        for structure in result.structures:
            cells = [r for r in rows if r["objective"] == objective and r["plant"] == plant
                     and r["structure"] == structure and r["F_best"] is not None]
            if cells:
                best = min(cells, key=lambda r: float(r["F_best"]))
                row[structure] = f"{float(best['F_best']):.5g} ({best['optimizer']})"
        table_rows.append(row)
    return (f"<p>Best F over the seeds and optimizers under <b>{_html.escape(objective)}</b>"
            " (which optimizer reached it in brackets); every cell's best and median are in "
            "the Tables 3/5/7 section below.</p>"
            + table(table_rows, text_columns=result.structures))


def _infeasible_note(result: StudyResult) -> str:
    """The runs that found no controller meeting their constraints, per objective and
    optimizer: a result of the search, where the reader meets the robust tables."""
    runs = result.infeasible
    if not runs:
        return ""
    parts = []
    for objective in result.objectives:
        mine = [r for r in runs if r.labels.objective == objective]
        if not mine:
            continue
        total = sum(1 for r in result.records if r.labels.objective == objective)
        by = ", ".join(f"{o} {sum(r.labels.optimizer == o for r in mine)}"
                       for o in result.optimizers
                       if any(r.labels.optimizer == o for r in mine))
        range_text = result.objective(objective).delay_range
        parts.append(f"under <b>{_html.escape(objective)}</b>, {len(mine)} of {total} runs "
                     f"({_html.escape(by)}) found no controller stable over the whole range "
                     f"{_html.escape(range_text.describe() if range_text else '')}")
    return ("<p class='note'>Runs without a controller: " + "; ".join(parts)
            + ". That is a result of the search within its budget, not an error: such runs "
            "have no F and are counted per cell in the <i>seeds_infeasible</i> column of the "
            "Tables 3/5/7 section (runs.csv has each one's best candidate).</p>")


def _compensators(result: StudyResult, rows: list[TableRow]) -> str:
    """What the comparison concludes, then its table."""
    from deadtime.study.compensators import compensator_summary

    settings = result.campaign.report
    return ("<p>" + _html.escape(compensator_summary(result.compensators)) + "</p>"
            f"<p class='note'>Tuned with {_html.escape(settings.tradeoff_optimizer)} under "
            f"the weights of <b>{_html.escape(settings.tradeoff_objective)}</b>, "
            f"{settings.tradeoff_seeds} seeds each (F: the best; F_median over the seeds), "
            "freely and with Ms at most "
            + ", ".join(f"{b:g}" for b in settings.compensator_ms)
            + ". The FSP + PI-PD has the plant as its model, a filtered derivative (N = 100) "
            "and the FSP rule's Fr for the plant's half-rule FOPDT (β cancels its slow pole, "
            "Tf = L/2); the rules' rows are not tuned. Ms at the nominal delay; the interval "
            "is the exact delay-stability interval relative to θ0 (docs/robustness.md).</p>"
            + table(rows, text_columns=("controller", "source", "filter", "note")))


def _lead(result: StudyResult) -> str:
    """The line under the title: how many runs, how long, on what."""
    c, info = result.campaign, result.info
    stored = int(info.get("from_store", 0))
    failed = result.failed
    return (
        f"<p>{len(result.records)} tuning runs ({c.seeds} seeds per cell, population "
        f"{c.pop_size} × {c.iterations} iterations)"
        + (f" and {len(result.tradeoff)} for the trade-off" if result.tradeoff else "")
        + f" in {float(info.get('seconds', 0)):.1f} s "
        f"({_html.escape(str(info.get('executor')))}"
        + (f"; {stored} read back from the store" if stored else "")
        + f"); Python {info.get('python')}, numpy {info.get('numpy')}, scipy "
        f"{info.get('scipy')}, numba {info.get('numba')}. The setting, the objectives and "
        "every table follow the verdicts.</p>"
        + (f"<p class='fails'>{len(failed)} run(s) failed with an error and are left out of "
           "every table but <a href='tables/runs.csv'>runs.csv</a>.</p>" if failed else "")
    )


def _setting(result: StudyResult) -> str:
    """The objectives, what the paper leaves open, and the reconstructed wiring."""
    c = result.campaign
    return (
        "<div class='note'><p>Objectives: "
        + "; ".join(f"<b>{_html.escape(e.label)}</b>: F = {e.given['w1']:g}·IAE + "
                    f"{e.given['w2']:g}·∫|u|" + (
                        f", the worst case over true delays {e.value.delay_range.describe()} "
                        "of θ0 (and the listed delay profiles), only for controllers stable "
                        "at every delay of that range" if e.value.delay_range else "")
                    for e in c.objectives)
        + ". The paper states F = w1·IAE + w2·∫|u| without its weights; with w1 = w2 = 1 over "
        "100 s, switching the controller off (u ≡ 0) scores lower than any controller that "
        "tracks the reference, so the 'paper' rows show what its cost rewards, and the "
        "'tracking' rows judge the claims under a cost where control pays.</p>"
        "<p>The modified Smith predictor's wiring is a reconstruction (the paper's Fig. 3 is "
        "missing): yf = ym + (y − ymd), u1 = Kp1·e + Ki∫e − Kp2·yf − Kd·dyf/dt − Kc1·ym, "
        "u = u1 − Kc2·(y − ymd). Delays are exact (no Padé); the derivative is "
        f"{_html.escape(c.derivative)} (docs/structures.md in the repository has the "
        "equations).</p></div>"
    )


def _figure_gallery(figure_paths: dict[str, list[Path]]) -> str:
    figs = []
    for stem, paths in figure_paths.items():
        png = next(p for p in paths if p.suffix == ".png")
        figs.append(f"<figure data-file='figures/{png.name}'>{embed_png(png)}<figcaption>"
                    f"{_html.escape(stem)} — <a href='figures/{png.name}'>{png.name}</a> · "
                    f"<a href='figures/{stem}.svg'>{stem}.svg</a></figcaption></figure>")
    return "".join(figs)


def study_page(result: StudyResult, rows: dict[str, list[TableRow]],
                 figure_paths: dict[str, list[Path]], verdicts: list[Verdict]) -> str:
    infeasible = _infeasible_note(result)
    sections: list[tuple[str, str]] = [
        ("Verdicts on the paper's claims, per objective", _verdict_grid(result, verdicts)),
        ("Headline: the best controller per plant and structure",
         _headline(result, rows["table_cost"]) + infeasible),
        *([("The compensators of record: FSP and PPI beside the MSP, at the same F and "
            "at the same Ms", _compensators(result, rows["compensators"]))]
          if result.compensators else []),
        ("Setting: objectives and structures", _setting(result)),
        ("Final cost F, Tables 3/5/7 shape (paper's F beside ours)",
         infeasible + table(rows["table_cost"], exact_columns=PAPER_COLUMNS)),
        ("Tuned gains, Tables 2/4/6 shape (best run per cell; paper's gains beside)",
         table(rows["table_gains"], exact_columns=PAPER_COLUMNS)),
        ("Statistics over seeds per cell", table(rows["cell_statistics"])),
        ("Rank-sum tests between optimizers (two-sided Mann–Whitney U)",
         table(rows["rank_sum"])),
        ("The paper's own gains re-simulated",
         "<p>Tables 2/4/6 gains in the stand-alone loop (delay in the loop) and inside a "
         "classical Smith predictor.</p>" + table(rows["paper_gains_resimulated"])),
        ("Classical baselines (half-rule fits; SIMC, AMIGO)", table(rows["baselines"])),
        ("Robustness to delay mismatch and to a sine-varying delay",
         infeasible + table(rows["robustness"])),
        ("Exact delay-stability intervals and margins of every cell's best controller",
         "<p>delay_lo, delay_hi: the true plant delays between which the loop is stable (the "
         "model keeping θ0), from every crossing of the characteristic roots, not a margin "
         "read at one crossover; lo_pct/hi_pct relative to θ0. With several gain crossovers "
         "a negative phase margin does not mean instability.</p>" + table(rows["margins"])),
        ("The price of robustness: nominal F against a guaranteed delay range",
         "<p>Each structure tuned for ranges θ0·[1 − w, 1 + w] over which it must be stable "
         "at every delay; best and median F at the nominal delay over the seeds, and the "
         "price of the best against the narrowest range.</p>" + table(rows["tradeoff"])),
        ("Figures", _figure_gallery(figure_paths)),
        ("Files", "<p>Tables: " + _links(list(rows), "tables", "csv")
         + "</p><p>Every number and seed: <a href='results.json'>results.json</a>; the "
         "configuration: <a href='config.toml'>config.toml</a>.</p>"),
        ("The spec (TOML; rerun with deadtime reproduce --config config.toml)",
         f"<pre>{_html.escape(result.campaign.to_toml())}</pre>"),
    ]
    return page("deadtime: the seed paper's study, reproduced", sections,
                lead=_lead(result), open_sections=2)


__all__ = ["study_page"]
