"""The runs' own summaries as markdown (``summary.md`` beside each report), which
``tools/docs_results.py`` copies into README.md and docs/ so that no result table in
the documentation is typed by hand."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from deadtime.study.result import StudyResult


def markdown_table(rows: Sequence[Mapping[str, object]], columns: Sequence[str]) -> str:
    """A GitHub markdown table (cells as given, ``|`` escaped)."""
    def cell(v: object) -> str:
        return str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(columns) + " |", "| " + " | ".join("---" for _ in columns) + " |"]
    lines += ["| " + " | ".join(cell(r.get(c, "")) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


_MARKS = "¹²³⁴⁵⁶⁷⁸⁹"


def study_summary(result: StudyResult, command: str) -> str:
    """The verdict on every claim of the paper under every objective, with in how many
    of the cases tested it holds; and the command that made it."""
    objectives = list(result.objectives)
    claims = list(dict.fromkeys(v.claim for v in result.verdicts
                                if v.objective == objectives[0]))
    rows: list[dict[str, object]] = []
    notes: list[str] = []
    for i, claim in enumerate(claims):
        row: dict[str, object] = {"claim of the paper": claim}
        for o in objectives:
            mine = [v for v in result.verdicts if v.objective == o]
            if i < len(mine):
                holds, tested = mine[i].cases
                cell = f"{mine[i].verdict} ({holds} of {tested})" if tested \
                    else mine[i].verdict
                if mine[i].claim != claim:  # the objective judges its own form of it
                    mark = _MARKS[len(notes) % len(_MARKS)]
                    notes.append(f"{mark} under {o}: {mine[i].claim}")
                    cell += mark
                row[o] = cell
        rows.append(row)
    c = result.campaign
    return (f"Verdicts of `{command}` ({len(result.records)} runs, {c.seeds} seeds per cell; "
            "(a of b): the claim holds in a of the b cases tested):\n\n"
            + markdown_table(rows, ["claim of the paper", *objectives]) + "\n"
            + "".join(f"\n{n}\n" for n in notes))


def benchmark_summary(heads: Sequence[Mapping[str, object]], levels: Sequence[str],
                      methods: Sequence[tuple[str, str]], claim: str,
                      certification: str, command: str) -> str:
    """Per method and Ms level: the share of plants where it is the best and, in
    brackets, its geometric-mean load-IAE ratio to the best where it works (the best
    of each column in bold); the paper's claim and the certification, in words."""
    get = {(str(h["ms"]), str(h["method"])): h for h in heads}
    rows = []
    for method, label in methods:
        row: dict[str, object] = {"method": label}
        for level in levels:
            h = get.get((level, method))
            if h is None:
                row[level] = "—"
                continue
            share, ratio = float(str(h["best within 1×"])), float(str(h["geomean ratio"]))
            best_share = max(float(str(g["best within 1×"])) for (lv, _), g in get.items()
                             if lv == level)
            best_ratio = min(float(str(g["geomean ratio"])) for (lv, _), g in get.items()
                             if lv == level)
            s = f"{share:.2f}" if share not in (0.0, 1.0) else f"{share:g}"
            r = f"{ratio:.2f}×"
            row[level] = (f"**{s}**" if share == best_share and share > 0 else s) + \
                (f" (**{r}**)" if ratio == best_ratio else f" ({r})")
        rows.append(row)
    return (f"`{command}`: share of plants where each method is the best (its "
            "geometric-mean load IAE relative to the best where it works); "
            f"{certification}.\n\n" + markdown_table(rows, ["method", *levels])
            + f"\n\nThe paper's claim at equal Ms, MSP + PI-PD beats the PI-PD: {claim}.\n")


__all__ = ["benchmark_summary", "markdown_table", "study_summary"]
