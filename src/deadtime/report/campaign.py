"""A campaign's report: statistics per group (CSV) and a static HTML page."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

from deadtime.report.files import write_csv, write_text_atomic
from deadtime.report.html import page, table
from deadtime.study.stats import summarize


def write_campaign_report(rows: list[dict[str, Any]], out: Path) -> Path:
    by_group: dict[str, list[float]] = defaultdict(list)
    counts: dict[str, dict[str, int]] = defaultdict(lambda: {"done": 0, "failed": 0,
                                                             "pending": 0})
    for r in rows:
        counts[r["group"]][r["status"]] += 1
        if r["status"] == "done":
            by_group[r["group"]].append(r["fun"])
    stats = []
    for group, c in counts.items():
        values = by_group.get(group, [])
        stats.append({"group": group, **c, **(summarize(values) if values else {})})
    write_csv(out / "statistics.csv", stats)
    failed = [{"run_id": r["run_id"], "group": r["group"], "error": r["error"]}
              for r in rows if r["status"] == "failed"]
    html = page("deadtime campaign report", [
        ("Statistics per group (final F)", table(stats, text_columns=("group",))
         + "<p><a href='statistics.csv'>statistics.csv</a></p>"),
        ("Failed runs", table(failed, text_columns=("group", "error"))),
    ])
    report = out / "report.html"
    write_text_atomic(report, html)
    return report
