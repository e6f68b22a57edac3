"""The benchmark's report: ``report.html`` (self-contained), CSV tables,
``results.json`` and figures — performance profiles per Ms, load IAE against τ per
family, the winner map and the robustness-to-delay profile (docs/benchmark.md).
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from deadtime.benchmark.run import BenchmarkResult
from deadtime.benchmark.summary import (
    Certification,
    Comparison,
    certification,
    claim_checks,
    claim_verdict,
    comparison,
    headline,
    winners,
)
from deadtime.files import write_csv, write_json, write_text_atomic
from deadtime.report.figures import log_x, log_y, save
from deadtime.report.html import embed_png, folded, page, table
from deadtime.report.markdown import benchmark_summary

MARKERS = "osD^v<>ph*XP"
# matplotlib's ten, then two more, so that a full benchmark's 11 methods differ in colour
COLORS = [f"C{i}" for i in range(10)] + ["k", "#a6761d"]


def _styles(methods: Sequence[str]) -> dict[str, tuple[str, str]]:
    """A fixed colour and marker per method, in the order first met."""
    return {m: (COLORS[i % len(COLORS)], MARKERS[i % len(MARKERS)])
            for i, m in enumerate(methods)}


def _panels(result: BenchmarkResult, height: float
            ) -> tuple[Figure, list[tuple[Axes, float, Comparison]], dict[str, tuple[str, str]],
                       set[str]]:
    """A figure with one panel per Ms level, each with the comparison at that Ms; the
    methods' styles (the same in every figure) and which methods are detuned rules."""
    levels = list(result.settings.ms_levels)
    fig = Figure(figsize=(4.2 * max(len(levels), 1), height))
    panels = [(fig.add_subplot(1, len(levels), k + 1), target, comparison(result, target))
              for k, target in enumerate(levels)]
    return fig, panels, _method_styles(result), {e.method for e in result.entries
                                                 if e.kind == "detuned"}


def _method_styles(result: BenchmarkResult) -> dict[str, tuple[str, str]]:
    return _styles(list(dict.fromkeys(e.method for e in result.entries
                                      if e.ms_target is not None)))


def profiles_figure(result: BenchmarkResult) -> Figure:
    """ρ_m(τ) per Ms level: the share of plants a method is within τ× of the best on."""
    fig, panels, style, rules = _panels(result, 4.4)
    taus = np.geomspace(1.0, 10.0, 200)
    for k, (ax, target, comp) in enumerate(panels):
        prof = comp.profile(list(taus))
        for j, m in enumerate(comp.methods):
            ax.step(taus, prof[:, j], where="post", color=style[m][0], label=m,
                    linestyle="--" if m in rules else "-")
        log_x(ax)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("τ (load IAE / best at this Ms)")
        ax.set_title(f"Ms ≤ {target:g}  ({len(comp.plants)} plants)", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        if k == 0:
            ax.set_ylabel("share of plants within τ of the best")
    fig.axes[-1].legend(fontsize=7, loc="lower right")
    fig.suptitle("Performance profiles of load IAE at equal Ms (dashed: detuned rules)")
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.13, top=0.86, wspace=0.25)
    return fig


def family_figure(result: BenchmarkResult, family: str) -> Figure:
    """Load IAE relative to the best at each Ms, against the plant's τ = L/(L + T)."""
    fig, panels, style, rules = _panels(result, 4.0)
    labels = [c.plant.label for c in result.cases if c.plant.family == family]
    tau = {c.plant.label: c.tau for c in result.cases}
    for k, (ax, target, comp) in enumerate(panels):
        order = sorted((comp.plants.index(p) for p in labels),
                       key=lambda i: tau[comp.plants[i]])
        x = [tau[comp.plants[i]] for i in order]
        for j, m in enumerate(comp.methods):
            color, marker = style[m]
            y = comp.ratios[order, j]
            ax.plot(x, np.where(np.isfinite(y), y, np.nan), color=color, marker=marker,
                    markersize=4, linewidth=1, label=m,
                    linestyle="--" if m in rules else "-")
        log_y(ax)
        ax.set_xlabel("τ = L/(L + T) of the identified model")
        ax.set_title(f"{family}, Ms ≤ {target:g}", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        if k == 0:
            ax.set_ylabel("load IAE / best at this Ms")
    handles, names = fig.axes[0].get_legend_handles_labels()  # beside the panels, off the data
    fig.legend(handles, names, fontsize=7, loc="center right")
    fig.subplots_adjust(left=0.08, right=0.87, bottom=0.14, top=0.9, wspace=0.25)
    return fig


def winner_figure(result: BenchmarkResult) -> Figure:
    """Which method has the lowest load IAE, per plant (by τ) and Ms."""
    rows = winners(result)
    names = sorted({str(r["winner"]) for r in rows if r["winner"]})
    style = _method_styles(result)
    families = list(dict.fromkeys(c.plant.family for c in result.cases))
    levels = list(result.settings.ms_levels)
    # a row per family within each Ms band, named on the axis (9 families: 27 rows)
    fig = Figure(figsize=(10.0, min(2.2 + 0.24 * len(families) * len(levels), 11.0)))
    ax = fig.add_subplot(1, 1, 1)
    spread = 0.8 / max(len(families), 1)

    def row(level: float, family: str) -> float:
        return levels.index(level) + spread * (families.index(family) - (len(families) - 1) / 2)

    for name in names:
        mine = [r for r in rows if r["winner"] == name]
        color, marker = style.get(name, ("k", "o"))
        ax.scatter([_number(r["tau"]) for r in mine],
                   [row(_number(r["ms"]), str(r["family"])) for r in mine],
                   color=color, marker=marker, s=36, label=name)
    ax.set_yticks(range(len(levels)), [f"Ms ≤ {b:g}" for b in levels])
    if len(families) > 1:
        ax.set_yticks([row(b, f) for b in levels for f in families],
                      [f for _ in levels for f in families], minor=True)
        ax.yaxis.remove_overlapping_locs = False  # the middle family sits on the Ms tick
        ax.tick_params(axis="y", which="minor", labelsize=7, length=2)
        ax.tick_params(axis="y", which="major", pad=12 + 5 * max(map(len, families)),
                       length=0)
        for k in range(1, len(levels)):
            ax.axhline(k - 0.5, color="0.6", lw=0.8)
    ax.set_ylim(-0.5, len(levels) - 0.5)
    ax.set_xlabel("τ = L/(L + T) of the identified model")
    ax.set_title("Lowest load IAE at equal Ms: the winner per plant (a row per family)")
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.subplots_adjust(left=0.17, right=0.8, bottom=0.08 if len(families) > 3 else 0.13,
                        top=0.93)
    return fig


def _number(value: object) -> float:
    """A table cell that holds a number, as one (a row's cells are typed ``object``)."""
    assert isinstance(value, int | float | np.floating), value
    return float(value)


def robustness_figure(result: BenchmarkResult) -> Figure:
    """The share of the batch whose controller stays stable over θ0 ± 10 % and ± 20 %."""
    rows = [r for r in headline(result) if r["ms"] != "published"]
    levels = list(dict.fromkeys(str(r["ms"]) for r in rows))
    fig = Figure(figsize=(4.2 * max(len(levels), 1), 4.6))
    for k, level in enumerate(levels):
        ax = fig.add_subplot(1, len(levels), k + 1)
        mine = [r for r in rows if r["ms"] == level]
        y = np.arange(len(mine))
        ax.barh(y - 0.2, [_number(r["covers ±10 %"]) for r in mine], height=0.4,
                label="±10 %", color="tab:blue")
        ax.barh(y + 0.2, [_number(r["covers ±20 %"]) for r in mine], height=0.4,
                label="±20 %", color="tab:orange")
        ax.set_yticks(y, [str(r["method"]) for r in mine], fontsize=8)
        ax.invert_yaxis()
        ax.set_xlim(0, 1)
        ax.set_title(level, fontsize=10)
        ax.set_xlabel("share of the plants with a delay")
    handles, names = fig.axes[0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=8, loc="upper right", ncols=2)
    fig.suptitle("Robustness to delay: stable over θ0 ± 10 % / ± 20 %")
    fig.subplots_adjust(left=0.12, wspace=0.6)
    return fig


def _save(fig: Figure, folder: Path, stem: str) -> Path:
    return save(fig, folder, stem, margins=False)[0]


def entry_rows(result: BenchmarkResult) -> list[dict[str, object]]:
    rows = []
    for e in result.entries:
        row: dict[str, object] = {"plant": e.plant, "method": e.method, "kind": e.kind,
                                  "ms_target": e.ms_target, "structure": e.structure or "",
                                  "parameter": e.parameter}
        if e.criteria is not None:
            row |= e.criteria.to_dict() | {"works": e.criteria.works}
        row |= {"gains": " ".join(f"{k}={v:.6g}" for k, v in e.gains.items()),
                "seed_costs": " ".join(f"{c:.6g}" for c in e.seed_costs), "note": e.note}
        rows.append(row)
    return rows


def certificate_rows(result: BenchmarkResult) -> list[dict[str, object]]:
    """Every optimal controller's certificate (``deadtime.tuning.local``), one row each."""
    rows = []
    for e in result.entries:
        if e.kind != "optimal" or not e.certificate:
            continue
        c = dict(e.certificate)
        rows.append({"plant": e.plant, "method": e.method, "ms_target": e.ms_target,
                     "certified": c["certified"], "active": c["active"], "ms": c["ms"],
                     "decrease": c["decrease"], "load_iae": c["fun"],
                     "starts": "; ".join(c["starts"]), "spread": c["spread"],
                     "beyond_box": " ".join(c["beyond_box"]), "nfev": c["nfev"]})
    return rows


#: the methods summary.md lists (key in headline.csv, label), the tuned structures and
#: the two rules a reader compares them with
SUMMARY_METHODS = (("MSP-PI-PD", "MSP + PI-PD (tuned)"), ("PID", "PID (tuned)"),
                   ("PI-PD", "PI-PD (tuned)"), ("SP-PI-PD", "SP + PI-PD (tuned)"),
                   ("FSP-PI-PD", "FSP + PI-PD (tuned)"), ("FSP rule", "FSP rule, detuned"),
                   ("SIMC PI", "SIMC PI, detuned"))


def write_benchmark_report(result: BenchmarkResult, out: Path) -> Path:
    """Every file of the report into ``out``; returns the HTML page's path."""
    figures = out / "figures"
    tables = out / "tables"
    figures.mkdir(parents=True, exist_ok=True)
    tables.mkdir(parents=True, exist_ok=True)
    heads = headline(result)
    wins = winners(result)
    checks = claim_checks(result)
    verdict, why = claim_verdict(checks)
    write_csv(tables / "plants.csv", [c.to_dict() for c in result.cases])
    write_csv(tables / "controllers.csv", entry_rows(result))
    write_csv(tables / "headline.csv", heads)
    write_csv(tables / "winners.csv", wins)
    write_csv(tables / "claim.csv", [c.__dict__ for c in checks])
    certified = certification(result)
    write_csv(tables / "certificates.csv", certificate_rows(result))
    pngs = {"profiles": _save(profiles_figure(result), figures, "profiles"),
            "winners": _save(winner_figure(result), figures, "winners"),
            "robustness": _save(robustness_figure(result), figures, "robustness")}
    families = [f for f in dict.fromkeys(c.plant.family for c in result.cases)
                if sum(c.plant.family == f for c in result.cases) > 1]
    for f in families:
        pngs[f"family-{f}"] = _save(family_figure(result, f), figures, f"family-{f}")
    write_json(out / "results.json", result.to_dict() | {"certification": {
        **certified.__dict__, "violations": [list(v) for v in certified.violations]}})
    levels = [str(h["ms"]) for h in heads if h["ms"] != "published"]
    write_text_atomic(out / "summary.md", benchmark_summary(
        heads, list(dict.fromkeys(levels)), SUMMARY_METHODS, f"**{verdict}** ({why})",
        certified.describe(), f"deadtime benchmark --batch {result.batch}"))
    page_path = out / "report.html"
    write_text_atomic(page_path, _page(result, heads, verdict, why, pngs, families,
                                       certified))
    return page_path


def _page(result: BenchmarkResult, heads: list[dict[str, object]], verdict: str, why: str,
          pngs: dict[str, Path], families: list[str], certified: Certification) -> str:
    s = result.settings
    n = len(result.cases)
    lead = (f"<p class='note'>{n} plants (batch <code>{html.escape(result.batch)}</code>), "
            f"every controller on the true plant at Ms ≤ {', '.join(f'{b:g}' for b in s.ms_levels)}"
            f"; the optimal ones tuned by {s.optimal.optimizer.upper()} "
            f"{s.optimal.pop_size} × {s.optimal.iterations} ({s.optimal.seeds} seeds) and "
            f"refined to certified local optima: {html.escape(certified.describe())}. "
            "The paper's claim, MSP + PI-PD beats the PI-PD, at equal Ms: "
            f"<b class='{_cls(verdict)}'>{verdict}</b> — {html.escape(why)}.</p>")
    pivot, cols = _pivot(heads)
    sections = [
        ("Headline: load IAE at equal Ms",
         "<p>ρ(τ): the share of plants where the method's load IAE is within τ× of "
         "the best method's at that Ms; <i>works</i>: stable, internally stable and "
         "settling (a failure counts against the method); geomean ratio over the plants "
         "where it works; the rows per Ms in full in "
         "<a href='tables/headline.csv'>headline.csv</a>.</p>"
         + table(pivot, cols, text_columns=("method",))
         + embed_png(pngs["profiles"])),
        ("Which structure wins where", embed_png(pngs["winners"])),
        ("Robustness to delay", embed_png(pngs["robustness"])),
        ("At the published settings",
         "<p>Each rule as published and the paper's MSP tuned without an Ms bound: "
         "not a fair comparison (each at the Ms it gives), shown for reference.</p>"
         + table([h for h in heads if h["ms"] == "published"],
                 ["method", "best within 1×", "best within 1.25×", "works", "geomean ratio",
                  "covers ±20 %", "median Ms"], text_columns=("method",))),
        ("Per family", "".join(folded(html.escape(f), embed_png(pngs[f"family-{f}"]))
                               for f in families) or "<p>(no family with two plants)</p>"),
        ("Plants and their models",
         table([c.to_dict() for c in result.cases],
               ["label", "family", "plant", "model", "fit_percent", "tau", "t_final", "dt"],
               text_columns=("label", "family", "plant", "model"))),
        ("Files", "<p><a href='results.json'>results.json</a> · tables: "
         + " · ".join(f"<a href='tables/{t}.csv'>{t}.csv</a>"
                      for t in ("headline", "controllers", "certificates", "winners", "claim",
                                "plants"))
         + "</p>"),
    ]
    return page("deadtime benchmark", sections, lead=lead, open_sections=3)


def _pivot(heads: list[dict[str, object]]) -> tuple[list[dict[str, object]], list[str]]:
    """One row per method, per Ms level: how often best, within 1.25×, the geometric
    mean ratio and the share covering ±20 % (the published settings left to the CSV)."""
    rows: dict[str, dict[str, object]] = {}
    cols = ["method"]
    for h in heads:
        if h["ms"] == "published":
            continue
        row = rows.setdefault(str(h["method"]), {"method": h["method"]})
        for name, key in (("best", "best within 1×"), ("≤ 1.25×", "best within 1.25×"),
                          ("geomean", "geomean ratio"), ("±20 %", "covers ±20 %")):
            col = f"{h['ms']}: {name}"
            row[col] = h[key]
            if col not in cols:
                cols.append(col)
    return list(rows.values()), cols


def _cls(verdict: str) -> str:
    return {"holds": "holds", "partly holds": "partly", "does not hold": "fails"}.get(
        verdict, "untested")


__all__ = ["write_benchmark_report"]
