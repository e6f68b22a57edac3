"""Reports: CSV/JSON tables, figures and a self-contained HTML page from stored results."""

from __future__ import annotations

import html as _html
from concurrent.futures import Executor
from dataclasses import asdict, dataclass
from pathlib import Path

from deadtime.files import write_csv, write_json, write_text_atomic
from deadtime.report import figures as _figures
from deadtime.report import tables as _tables
from deadtime.report.html import embed_png, page, table
from deadtime.report.tables import PAPER_COLUMNS, TableRow
from deadtime.study.result import StudyResult
from deadtime.study.verdicts import Verdict, judge

TABLES = ("table_gains", "table_cost", "cell_statistics", "rank_sum", "paper_gains_resimulated",
          "baselines", "robustness", "margins", "tradeoff", "verdicts", "runs")


@dataclass(frozen=True)
class ReportFiles:
    """What ``write_report`` wrote."""

    report: Path
    results: Path
    config: Path
    tables: dict[str, Path]
    figures: dict[str, list[Path]]
    verdicts: list[Verdict]


def write_report(result: StudyResult, out: Path,
                 executor: Executor | None = None) -> ReportFiles:
    """Write tables/, figures/, results.json, config.toml and report.html under ``out``;
    the figures are drawn on ``executor``'s workers when one is given."""
    out.mkdir(parents=True, exist_ok=True)
    verdicts = judge(result)
    rows = {
        "table_gains": _tables.gains_table(result),
        "table_cost": _tables.cost_table(result),
        "cell_statistics": _tables.statistics_table(result),
        "rank_sum": _tables.rank_sum_table(result),
        "paper_gains_resimulated": _tables.paper_gains_table(result),
        "baselines": _tables.baselines_table(result),
        "robustness": _tables.robustness_table(result),
        "margins": _tables.margins_table(result),
        "tradeoff": _tables.tradeoff_table(result),
        "verdicts": _tables.verdicts_table(verdicts),
        "runs": _tables.runs_table(result),
    }
    table_paths = {}
    for name in TABLES:
        path = out / "tables" / f"{name}.csv"
        write_csv(path, rows[name])
        table_paths[name] = path
    figure_paths = _figures.all_figures(result, out / "figures", executor)
    write_json(out / "results.json",
               result.to_dict() | {"verdicts": [asdict(v) for v in verdicts]})
    write_text_atomic(out / "config.toml", result.campaign.to_toml())
    report = out / "report.html"
    write_text_atomic(report, _html_report(result, rows, figure_paths, verdicts))
    return ReportFiles(report, out / "results.json", out / "config.toml", table_paths,
                       figure_paths, verdicts)


def _links(names: list[str], folder: str, ext: str) -> str:
    return " · ".join(f'<a href="{folder}/{n}.{ext}">{n}.{ext}</a>' for n in names)


def _html_report(result: StudyResult, rows: dict[str, list[TableRow]],
                 figure_paths: dict[str, list[Path]], verdicts: list[Verdict]) -> str:
    c = result.campaign
    info = result.info
    stored = int(info.get("from_store", 0))
    failed = result.failed
    intro = (
        f"<p>{len(result.records)} tuning runs ({c.seeds} seeds per cell, population "
        f"{c.pop_size} × {c.iterations} iterations)"
        + (f" and {len(result.tradeoff)} for the trade-off" if result.tradeoff else "")
        + f" in {float(info.get('seconds', 0)):.1f} s "
        f"({_html.escape(str(info.get('executor')))}"
        + (f"; {stored} read back from the store" if stored else "")
        + f"); Python {info.get('python')}, numpy {info.get('numpy')}, scipy "
        f"{info.get('scipy')}, numba {info.get('numba')}.</p>"
        + (f"<p class='fails'>{len(failed)} run(s) failed and are left out of every table "
           "but <a href='tables/runs.csv'>runs.csv</a>.</p>" if failed else "")
        + "<div class='note'><p>Objectives: "
        + "; ".join(f"<b>{_html.escape(e.label)}</b>: F = {e.given['w1']:g}·IAE + "
                    f"{e.given['w2']:g}·∫|u|" + (
                        f", the worst case over true delays {e.value.robustness.describe()} "
                        "of θ0 (and the listed delay profiles), only for controllers stable "
                        "at every delay of that range" if e.value.robustness else "")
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
    sections: list[tuple[str, str]] = [("Summary", intro)]
    sections.append(("Verdicts on the paper's claims",
                     table(rows["verdicts"], text_columns=("claim", "evidence"))))
    sections.append(("Final cost F, Tables 3/5/7 shape (paper's F beside ours)",
                     table(rows["table_cost"], exact_columns=PAPER_COLUMNS)))
    sections.append(("Tuned gains, Tables 2/4/6 shape (best run per cell; paper's gains beside)",
                     table(rows["table_gains"], exact_columns=PAPER_COLUMNS)))
    sections.append(("Statistics over seeds per cell", table(rows["cell_statistics"])))
    sections.append(("Rank-sum tests between optimizers (two-sided Mann–Whitney U)",
                     table(rows["rank_sum"])))
    sections.append(("The paper's own gains re-simulated",
                     "<p>Tables 2/4/6 gains in the stand-alone loop (delay in the loop) and "
                     "inside a classical Smith predictor.</p>"
                     + table(rows["paper_gains_resimulated"])))
    sections.append(("Classical baselines (half-rule fits; SIMC, AMIGO)",
                     table(rows["baselines"])))
    sections.append(("Robustness to delay mismatch and to a sine-varying delay",
                     table(rows["robustness"])))
    sections.append(("Exact delay-stability intervals and margins of every cell's best "
                     "controller",
                     "<p>delay_lo, delay_hi: the true plant delays between which the loop is "
                     "stable (the model keeping θ0), from every crossing of the characteristic "
                     "roots, not a margin read at one crossover; lo_pct/hi_pct relative to θ0. "
                     "With several gain crossovers a negative phase margin does not mean "
                     "instability.</p>" + table(rows["margins"])))
    sections.append(("The price of robustness: nominal F against a guaranteed delay range",
                     "<p>Each structure tuned for ranges θ0·[1 − w, 1 + w] over which it must "
                     "be stable at every delay; best and median F at the nominal delay over "
                     "the seeds, and the price of the best against the narrowest range.</p>"
                     + table(rows["tradeoff"])))
    figs = []
    for stem, paths in figure_paths.items():
        png = next(p for p in paths if p.suffix == ".png")
        figs.append(f"<figure data-file='figures/{png.name}'>{embed_png(png)}<figcaption>"
                    f"{_html.escape(stem)} — <a href='figures/{png.name}'>{png.name}</a> · "
                    f"<a href='figures/{stem}.svg'>{stem}.svg</a></figcaption></figure>")
    sections.append(("Figures", "".join(figs)))
    sections.append(("Files", "<p>Tables: " + _links(list(rows), "tables", "csv")
                     + "</p><p>Every number and seed: <a href='results.json'>results.json"
                     "</a>; the configuration: <a href='config.toml'>config.toml</a>.</p>"))
    sections.append(("The spec (TOML; rerun with deadtime reproduce --config config.toml)",
                     f"<pre>{_html.escape(c.to_toml())}</pre>"))
    return page("deadtime: the seed paper's study, reproduced", sections)


__all__ = ["TABLES", "ReportFiles", "write_report"]
