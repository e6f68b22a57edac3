"""Reports: CSV/JSON tables, figures and a self-contained HTML page from stored results."""

from __future__ import annotations

from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

from deadtime.files import write_csv, write_json, write_text_atomic
from deadtime.report import figures as _figures
from deadtime.report import tables as _tables
from deadtime.report.markdown import study_summary
from deadtime.report.study_page import study_page
from deadtime.study.result import StudyResult
from deadtime.study.verdicts import Verdict

TABLES = ("table_gains", "table_cost", "cell_statistics", "rank_sum", "paper_gains_resimulated",
          "baselines", "robustness", "margins", "tradeoff", "compensators", "verdicts", "runs")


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
    verdicts = result.verdicts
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
        "compensators": _tables.compensators_table(result),
        "verdicts": _tables.verdicts_table(verdicts),
        "runs": _tables.runs_table(result),
    }
    table_paths = {}
    for name in TABLES:
        path = out / "tables" / f"{name}.csv"
        write_csv(path, rows[name])
        table_paths[name] = path
    figure_paths = _figures.all_figures(result, out / "figures", executor)
    write_json(out / "results.json", result.to_dict())
    seeds = result.campaign.seeds
    write_text_atomic(out / "summary.md", study_summary(
        result, "deadtime reproduce" + ("" if seeds == 5 else f" --seeds {seeds}")))
    write_text_atomic(out / "config.toml", result.campaign.to_toml())
    report = out / "report.html"
    write_text_atomic(report, study_page(result, rows, figure_paths, verdicts))
    return ReportFiles(report, out / "results.json", out / "config.toml", table_paths,
                       figure_paths, verdicts)


__all__ = ["TABLES", "ReportFiles", "write_report"]
