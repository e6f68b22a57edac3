"""The result tables of README.md and docs/ are the runs' own summaries: the markdown
they are written in, and the script that copies them between markers."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

from deadtime.report.markdown import benchmark_summary, markdown_table

ROOT = Path(__file__).resolve().parents[1]


def _tool(root: Path) -> object:
    spec = importlib.util.spec_from_file_location("docs_results", ROOT / "tools" /
                                                  "docs_results.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.ROOT = root  # type: ignore[attr-defined]
    return module


def test_a_markdown_table_escapes_its_cells() -> None:
    text = markdown_table([{"a": "x|y", "b": 1}], ["a", "b"])
    assert text.splitlines() == ["| a | b |", "| --- | --- |", "| x\\|y | 1 |"]


def test_the_benchmark_summary_bolds_each_columns_best() -> None:
    heads = [{"ms": "Ms ≤ 1.4", "method": "A", "best within 1×": 0.75, "geomean ratio": 1.2},
             {"ms": "Ms ≤ 1.4", "method": "B", "best within 1×": 0.25, "geomean ratio": 1.1}]
    text = benchmark_summary(heads, ["Ms ≤ 1.4"], [("A", "method A"), ("B", "method B"),
                                                  ("C", "method C")],
                             "**holds** (x)", "2 of 2 certified", "deadtime benchmark")
    rows = [line for line in text.splitlines() if line.startswith("| method ") and "Ms" not in line]
    assert rows == ["| method A | **0.75** (1.20×) |", "| method B | 0.25 (**1.10×**) |",
                    "| method C | — |"]


def _setup(tmp_path: Path, page: str) -> tuple[Path, Path]:
    root = tmp_path / "repo"
    (root / "docs").mkdir(parents=True)
    (root / "README.md").write_text("intro\n")
    (root / "docs" / "benchmark.md").write_text(page)
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.md").write_text("| t |\n| --- |\n| 1 |\n")
    (out / "results.json").write_text(json.dumps({"batch": "default"}))
    return root, out


def test_the_script_replaces_what_is_between_the_markers_and_only_that(tmp_path: Path) -> None:
    page = ("before\n<!-- results:benchmark-default -->\nold table\n"
            "<!-- /results:benchmark-default -->\nafter\n")
    root, out = _setup(tmp_path, page)
    tool = _tool(root)
    assert tool.main(["benchmark", str(out)]) == 0  # type: ignore[attr-defined]
    assert (root / "docs" / "benchmark.md").read_text() == (
        "before\n<!-- results:benchmark-default -->\n| t |\n| --- |\n| 1 |\n"
        "<!-- /results:benchmark-default -->\nafter\n")
    assert (root / "README.md").read_text() == "intro\n"


@pytest.mark.parametrize("page", [
    "<!-- results:benchmark-default -->\nx\n",  # no end marker
    "<!-- results:benchmark-default -->\n<!-- /results:benchmark-default -->\n"
    "<!-- results:benchmark-default -->\n<!-- /results:benchmark-default -->\n",
])
def test_a_broken_marker_pair_changes_nothing(tmp_path: Path, page: str) -> None:
    root, out = _setup(tmp_path, page)
    tool = _tool(root)
    assert tool.main(["benchmark", str(out)]) == 2  # type: ignore[attr-defined]
    assert (root / "docs" / "benchmark.md").read_text() == page


def test_every_marker_in_the_documentation_is_filled() -> None:
    """No results table left empty: each marker pair holds a table."""
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        text = page.read_text()
        for kind in ("reproduce", "benchmark-default"):
            begin, end = f"<!-- results:{kind} -->", f"<!-- /results:{kind} -->"
            if begin in text:
                inside = text.split(begin, 1)[1].split(end, 1)[0]
                assert "| --- |" in inside or "| ---" in inside, f"{page.name}: {kind} empty"
