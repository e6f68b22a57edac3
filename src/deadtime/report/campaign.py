"""A campaign's report: statistics of final F per group (CSV) and a static HTML page."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from deadtime.campaign.record import RunRecord
from deadtime.campaign.runs import RunLabels
from deadtime.files import write_csv, write_text_atomic
from deadtime.report.html import page, table
from deadtime.report.tables import TableRow
from deadtime.study.stats import summarize


def write_campaign_report(name: str, runs: Sequence[tuple[RunLabels, RunRecord | None]],
                          out: Path) -> Path:
    """``statistics.csv`` and ``report.html`` for one spec's runs (None: pending)."""
    groups: dict[str, dict[str, int]] = {}
    costs: dict[str, list[float]] = {}
    for labels, record in runs:
        counts = groups.setdefault(labels.group, {"done": 0, "failed": 0, "pending": 0})
        counts["pending" if record is None else record.status] += 1
        if record is not None and record.done:
            costs.setdefault(labels.group, []).append(record.fun)
    stats: list[TableRow] = [{"group": g, **c, **(summarize(costs[g]) if g in costs else {})}
                             for g, c in groups.items()]
    write_csv(out / "statistics.csv", stats)
    failed: list[TableRow] = [{"run_id": r.run_id, "group": labels.group, "error": r.error}
                              for labels, r in runs if r is not None and not r.done]
    html = page(f"deadtime campaign report: {name}", [
        ("Statistics per group (final F)", table(stats, text_columns=("group",))
         + "<p><a href='statistics.csv'>statistics.csv</a></p>"),
        ("Failed runs", table(failed, text_columns=("group", "error"))),
    ])
    report = out / "report.html"
    write_text_atomic(report, html)
    return report
