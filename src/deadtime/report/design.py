"""Outputs of ``deadtime design``: design.json, candidates.csv, the recommended
controller as code, figures and a self-contained report.html (docs/design.md).
Everything here formats what ``deadtime.design`` computed; nothing is re-run."""

from __future__ import annotations

import html
import math
import shlex
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from deadtime import __version__
from deadtime.codegen.export import LawCheck, render
from deadtime.design.choice import MS_SLACK, SIMPLER_WITHIN, Candidate
from deadtime.design.run import DesignResult, price_points
from deadtime.design.spread import Band
from deadtime.files import write_csv, write_json
from deadtime.report.figures import save
from deadtime.report.html import embed_png, page, table
from deadtime.report.identify import identification_figure
from deadtime.tuning.record import TunedController

CONTROLLER = "controller"  # the exported files' name


def _row(c: Candidate, rank: int, theta: float) -> dict[str, object]:
    s, t = c.spread, c.tuned
    cov = c.coverage(theta)
    crit = t.criteria
    return {"rank": rank, "structure": c.label,
            "qualifies": c.qualifies,
            "nominal": s.nominal if s else math.nan, "worst case": s.worst if s else math.nan,
            "Ms nominal": s.ms_nominal if s else math.nan,
            "Ms worst": s.ms_worst if s else math.nan,
            "delay lo [s]": t.interval[0] if t.interval else math.nan,
            "delay hi [s]": t.interval[1] if t.interval else math.nan,
            "delay lo %": cov[0] if cov else math.nan, "delay hi %": cov[1] if cov else math.nan,
            "|C(j∞)|": crit.hf_gain if crit else math.nan,
            "gains": ", ".join(f"{k} = {v:.5g}" for k, v in t.gains.items()),
            "why not": "; ".join(c.reasons)}


def responses_figure(result: DesignResult) -> Figure:
    """Load and set-point responses of the candidates drawn: the nominal model (line)
    and the envelope over the draws (band)."""
    fig = Figure(figsize=(10.0, 6.5))
    axes = fig.subplots(2, 2, sharex="col")
    for col, (key, title) in enumerate((("load", "unit load step at the plant input"),
                                        ("setpoint", "unit set-point step"))):
        ax_y, ax_u = axes[0][col], axes[1][col]
        for i, (label, both) in enumerate(result.responses.items()):
            b: Band = both[key]
            color = f"C{i}"
            ax_y.fill_between(b.t, b.y_low, b.y_high, color=color, alpha=0.18, lw=0)
            ax_y.plot(b.t, b.y, color=color, lw=1.3, label=label)
            ax_u.fill_between(b.t, b.u_low, b.u_high, color=color, alpha=0.18, lw=0)
            ax_u.plot(b.t, b.u, color=color, lw=1.1)
        if key == "setpoint":
            first = next(iter(result.responses.values()))[key]
            ax_y.plot(first.t, first.reference, "k--", lw=0.8, label="r")
        ax_y.set_title(title, fontsize=10)
        ax_u.set_xlabel("t [s]")
        for ax in (ax_y, ax_u):
            ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("y")
    axes[1][0].set_ylabel("u")
    axes[0][0].legend(fontsize=8, loc="best")
    fig.suptitle(f"On the model (lines) and across the uncertainty ({result.region.describe()}"
                 ": bands)", fontsize=10)
    return fig


def price_figure(result: DesignResult) -> Figure:
    """Every structure's nominal score against the width of its delay-stability
    interval, one point per Ms target (annotated): the price of robustness for this
    plant. The declared delay range's width is the dashed line."""
    fig = Figure(figsize=(8.0, 5.0))
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.12, top=0.9)
    ax = fig.subplots()
    for i, (label, points) in enumerate(sorted(price_points(result).items())):
        points = sorted(points)
        ax.plot([p[1] for p in points], [p[2] for p in points], "o-", color=f"C{i % 10}",
                lw=1.2, ms=4, label=label)
        for ms, x, y in points:
            ax.annotate(f"{ms:g}", (x, y), fontsize=6, color="0.35",
                        textcoords="offset points", xytext=(3, 3))
    theta = result.theta
    if theta > 0.0:
        lo, hi = result.delay_range
        ax.axvline(100.0 * (hi - lo) / theta, color="k", ls="--", lw=0.8,
                   label="the delay range's width")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("width of the delay-stability interval, % of θ")
    ax.set_ylabel(f"{result.what} on the model")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8, loc="best")
    ax.set_title("The price of robustness: each structure tuned at every Ms target "
                 "(annotated)", fontsize=10)
    return fig


def controller_content(tuned: TunedController) -> dict[str, object]:
    """The pick as ``deadtime export`` reads a result.json (``tuning.record``)."""
    from deadtime.campaign.keys import scenario_content

    s = tuned.structure
    span = tuned.loop.objective.delay_range
    assert span is not None
    theta = tuned.plant.delay
    return {
        "plant": str(tuned.plant), "structure": s.key, "fixed": dict(s.fixed),
        "derivative": s.derivative, "filter_n": s.filter_n,
        "model": str(s.model) if s.uses_predictor and s.model is not None else None,
        **({} if s.error_filter.is_identity else {"fr": {
            "num": list(s.error_filter.num), "den": list(s.error_filter.den)}}),
        "optimizer": {"name": tuned.optimizer}, "scenario": scenario_content(tuned.scenario),
        "weights": {"iae": 1.0, "iau": 0.0},
        "delay_range": {"range": span.describe(), "seconds": list(span.bounds(theta)),
                        "grid": list(span.delays(theta)), "profiles": [],
                        "aggregate": span.aggregate},
        "gains": tuned.gains, "F": tuned.fun,
    }


def _commands(result: DesignResult, c: Candidate | None) -> list[str]:
    s = result.settings
    design = ["deadtime design", shlex.quote(result.source) if result.fit is not None
              else f"--plant {shlex.quote(result.source)}", f"--ms {s.ms:g}",
              f"--delay-range {result.delay_range[0]:.6g}:{result.delay_range[1]:.6g}",
              f"--objective {s.objective}", f"--draws {s.draws}", f"--seed {s.seed}",
              "--out DIR"]
    out = []
    if result.fit is not None:
        out.append(f"deadtime identify {shlex.quote(result.source)} --model "
                   f"{result.fit.model.name} --out identified")
    out.append(" ".join(design))
    if c is not None and c.tuned.structure is not None:
        out.append("deadtime export DIR/controller.json --format c --out controller   "
                   "(or --format python)")
    return out


@dataclass(frozen=True)
class Exported:
    """What became of the pick's code: the files written, at which dt, export's check
    (None: no pick), and why not when nothing was exported."""

    files: tuple[str, ...] = ()
    dt: float = math.nan
    check: LawCheck | None = None
    why: str = ""
    law: dict[str, object] | None = None

    def to_dict(self) -> dict[str, object]:
        return {"exported": bool(self.files), "files": list(self.files), "dt": self.dt,
                "why": self.why, "check": self.check.to_dict() if self.check else None,
                "law": self.law}

    def html(self) -> str:
        if not self.files:
            return f"<p>Not exported: {html.escape(self.why)}</p>"
        assert self.check is not None
        return (f"<p>Exported: {html.escape(', '.join(self.files))} (dt = {self.dt:g} s; "
                f"{html.escape(self.check.summary())})</p>")


def _export(result: DesignResult, out: Path) -> Exported:
    """The pick's controller.json and its code, if export's check let it through."""
    d = result.controller
    if d is None:
        return Exported(why="no candidate meets the rule")
    write_json(out / "controller.json", controller_content(d.tuned))
    if d.law is None:
        return Exported(dt=d.dt, check=d.check, why="; ".join(d.check.reasons))
    files: dict[str, str] = {}
    for fmt in ("python", "c"):
        files |= render(d.law, fmt, CONTROLLER)
    from deadtime.files import write_text_atomic

    for name, text in files.items():
        write_text_atomic(out / name, text)
    return Exported(("controller.json", *files), d.dt, d.check, law=d.law.to_dict())


def design_data(result: DesignResult, exported: Exported) -> dict[str, object]:
    s = result.settings
    theta = result.theta
    return {
        "version": __version__, "source": result.source,
        "identification": result.fit.to_dict() if result.fit is not None else None,
        "model": result.model_text, "predictor_model": result.case.model.expression,
        "settings": {"ms": s.ms, "objective": s.objective, "structures": list(s.structures),
                     "draws": s.draws, "seed": s.seed, "price_ms": list(s.price_ms)},
        "delay_range": list(result.delay_range), "delay_range_source": result.range_source,
        "rule": {"ms_slack": MS_SLACK, "simpler_within": SIMPLER_WITHIN,
                 "text": RULE_TEXT},
        "region": {"draws": len(result.region.draws), "requested": result.region.requested,
                   "seed": result.region.seed, "parameters": list(result.region.parameters)},
        "candidates": [{**_row(c, i + 1, theta), "gains": c.tuned.gains,
                        "ms_target": c.tuned.ms_target,
                        "structure_key": c.tuned.structure.key if c.tuned.structure else None,
                        "certificate": c.tuned.certificate,
                        "criteria": c.tuned.criteria.to_dict() if c.tuned.criteria else None}
                       for i, c in enumerate(result.order)],
        "recommended": result.pick.label if result.pick is not None else None,
        "explanation": result.words, "export": exported.to_dict(),
        "price": {k: [{"ms": a, "coverage_pct": b, "score": c} for a, b, c in v]
                  for k, v in price_points(result).items()},
        "commands": _commands(result, result.pick), "info": result.info,
    }


RULE_TEXT = (f"A candidate qualifies when its loop works (stable, internally stable, "
             f"settling) on the nominal model and on every draw of the confidence region, "
             f"its worst-case Ms is at most the target + {MS_SLACK:g}, and its exact "
             f"delay-stability interval covers the delay range. Qualifying candidates are "
             f"ranked by their worst-case score; the recommendation is the simplest (no "
             f"predictor before a predictor, then fewer tuned gains) within "
             f"{100 * SIMPLER_WITHIN:g} % of the best.")


def write_design_report(result: DesignResult, out: Path) -> Path:
    """Every output of ``design`` under ``out``; returns report.html."""
    out.mkdir(parents=True, exist_ok=True)
    exported = _export(result, out)
    data = design_data(result, exported)
    write_json(out / "design.json", data)
    theta = result.theta
    rows = [_row(c, i + 1, theta) for i, c in enumerate(result.order)]
    write_csv(out / "candidates.csv", rows)
    figures = []
    if result.fit is not None:
        figures.append(("the data and the fit", save(identification_figure(result.fit), out,
                                                     "identification")[0]))
    if result.responses:
        figures.append(("responses", save(responses_figure(result), out, "responses")[0]))
    if price_points(result):
        figures.append(("price of robustness", save(price_figure(result), out, "price",
                                                    margins=False)[0]))
    pick = result.pick
    lead = "<div class='note'>" + "".join(f"<p>{html.escape(w)}</p>" for w in result.words)
    lead += "</div>"
    lo, hi = result.delay_range
    sections = [
        ("Recommendation", f"<p><b>{html.escape(pick.label) if pick else 'none'}</b> for "
         f"{html.escape(result.model_text)} at Ms ≤ {result.settings.ms:g}, stable for "
         f"delays in [{lo:.4g}, {hi:.4g}] s ({html.escape(result.range_source)}); "
         f"uncertainty: {html.escape(result.region.describe())}.</p>"
         f"<p>{html.escape(RULE_TEXT)}</p>"),
        ("Candidates", f"<p>Scores: {html.escape(result.what)} in the benchmark's experiments "
         "scaled to the model; worst case over the nominal model and every draw.</p>"
         + table(rows, text_columns=("structure", "gains", "why not"))),
    ]
    for caption, path in figures:
        sections.append((caption.capitalize(), f"<figure>{embed_png(path)}</figure>"))
    sections.append(("The controller and how to reproduce it", exported.html() + "<pre>"
                     + html.escape("\n".join(_commands(result, pick))) + "</pre>"))
    text = page(f"deadtime design: {result.source}", sections, lead=lead)
    path = out / "report.html"
    from deadtime.files import write_text_atomic

    write_text_atomic(path, text)
    return path


__all__ = ["design_data", "price_figure", "responses_figure", "write_design_report"]
