"""Figures in the paper's shape (Figs. 7–18) and beyond, from a study's results (the
responses of the best runs come with them: ``StudyResult.responses``).

Drawn on explicit ``Figure`` objects, never through pyplot: importing or calling
this module leaves the user's matplotlib backend alone.
"""

from __future__ import annotations

import io
from concurrent.futures import Executor
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter

from deadtime.blas import one_blas_thread
from deadtime.campaign.runs import Cell
from deadtime.files import write_bytes_atomic
from deadtime.study.result import StudyResult
from deadtime.study.stats import band

LABELS = {"pipd": "PI-PD", "sp-pipd": "SP + PI-PD", "msp-pipd": "MSP + PI-PD",
          "hbo": "HBO", "fpa": "FPA", "pso": "PSO", "de": "DE", "random": "random"}
COLORS = {"hbo": "tab:blue", "fpa": "tab:orange", "pso": "tab:green", "de": "tab:red",
          "random": "tab:gray", "pipd": "tab:red", "sp-pipd": "tab:purple",
          "msp-pipd": "tab:blue"}
SIZE = (9.0, 5.0)
DPI = 100
THIN = 5  # plot every 5th sample: 2001 points over 100 s at dt = 0.01 is plenty


def save(fig: Figure, folder: Path, stem: str, *, margins: bool = True) -> list[Path]:
    """Write PNG and SVG atomically; return both paths. ``margins=False`` keeps the
    figure's own (set with ``subplots_adjust``)."""
    # Fixed margins: a layout engine re-measures every tick label on each save.
    if margins:
        fig.subplots_adjust(left=0.09, right=0.98, bottom=0.14, top=0.88, wspace=0.3,
                            hspace=0.12)

    paths = []
    for ext in ("png", "svg"):
        buffer = io.BytesIO()
        with rc_context({"svg.fonttype": "none"}):  # text as text: smaller, faster SVG
            fig.savefig(buffer, format=ext, dpi=DPI)
        path = folder / f"{stem}.{ext}"
        write_bytes_atomic(path, buffer.getvalue())
        paths.append(path)
    return paths


def plain_number(x: float) -> str:
    """A tick value as text: as written below 10⁴ ("100", "0.5"), else "2e4", "1e-4"."""
    if x == 0.0 or 1e-3 <= abs(x) < 1e4:
        return f"{x:g}"
    mantissa, exponent = f"{x:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


class PlainLogFormatter(LogFormatter):
    """matplotlib's choice of which log ticks to label, with one format for every label
    (its own writes "1e4" beside "1e+05"); plain text, not mathtext, whose labels make
    saving much slower."""

    def __call__(self, x: float, pos: int | None = None) -> str:
        return plain_number(x) if super().__call__(x, pos) else ""


def log_y(ax: Axes) -> None:
    """Log y axis with plain tick labels."""
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(PlainLogFormatter())
    ax.yaxis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False,
                                                   minor_thresholds=(1.0, 0.5)))


def log_x(ax: Axes) -> None:
    """Log x axis with plain tick labels, 2 and 5 between decades over up to two."""
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(PlainLogFormatter())
    ax.xaxis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False,
                                                   minor_thresholds=(2.0, 0.5)))


def _label(key: str) -> str:
    return LABELS.get(key, key)


def convergence(result: StudyResult, objective: str, plant: str) -> Figure:
    structures = result.structures
    fig = Figure(figsize=SIZE)
    axes = fig.subplots(1, len(structures), sharey=False, squeeze=False)
    for ax, structure in zip(axes[0], structures, strict=True):
        for optimizer in result.optimizers:
            curves = [r.convergence for r in result.cell_runs((objective, plant, structure,
                                                               optimizer))
                      if r.convergence is not None]
            if not curves:
                continue
            b = band([c.best for c in curves])
            x = np.asarray(curves[0].nfev)
            color = COLORS.get(optimizer)
            ax.plot(x, b["median"], color=color, lw=1.5, label=_label(optimizer))
            ax.fill_between(x, b["q1"], b["q3"], color=color, alpha=0.2, lw=0)
        log_y(ax)
        ax.set_title(_label(structure), fontsize=10)
        ax.set_xlabel("evaluations")
        ax.grid(True, alpha=0.3)
    axes[0][0].set_ylabel(f"best F so far ({objective})")
    axes[0][-1].legend(fontsize=8)
    fig.suptitle(f"{plant}: convergence, median and interquartile band over "
                 f"{result.campaign.seeds} seeds")
    return fig


def _responses(result: StudyResult, cells: list[tuple[str, Cell]]) -> Figure:
    fig = Figure(figsize=SIZE)
    ax_y, ax_u = fig.subplots(2, 1, sharex=True)
    drawn_r = False
    for label, cell in cells:
        resp = result.responses[cell]
        t = resp.t[::THIN]
        if not drawn_r:
            ax_y.plot(t, resp.r[::THIN], "k--", lw=1, label="reference")
            drawn_r = True
        state = " (diverged)" if resp.diverged[0] else ""
        ax_y.plot(t, resp.y[0, ::THIN], lw=1.4, label=f"{label}{state}")
        ax_u.plot(t, resp.u[0, ::THIN], lw=1.1, label=label)
    ax_y.set_ylabel("output y")
    ax_u.set_ylabel("control u")
    ax_u.set_xlabel("time [s]")
    for ax in (ax_y, ax_u):
        ax.grid(True, alpha=0.3)
    ax_y.legend(fontsize=8)
    return fig


def structure_comparison(result: StudyResult, objective: str, plant: str,
                         optimizer: str) -> Figure | None:
    cells = [(_label(s), (objective, plant, s, optimizer)) for s in ("pipd", "msp-pipd")]
    present = [(label, c) for label, c in cells if c in result.responses]
    if len(present) < 2:
        return None
    fig = _responses(result, present)
    fig.suptitle(f"{plant}: PI-PD vs MSP + PI-PD, best of {result.campaign.seeds} "
                 f"{_label(optimizer)} runs ({objective})")
    return fig


def optimizer_comparison(result: StudyResult, objective: str, plant: str) -> Figure | None:
    cells = [(f"MSP + PI-PD, {_label(o)}", (objective, plant, "msp-pipd", o))
             for o in ("hbo", "fpa")]
    present = [(label, c) for label, c in cells if c in result.responses]
    if len(present) < 2:
        return None
    fig = _responses(result, present)
    fig.suptitle(f"{plant}: MSP + PI-PD tuned by HBO vs FPA ({objective})")
    return fig


def boxplot(result: StudyResult, objective: str, plant: str) -> Figure:
    structures = result.structures
    fig = Figure(figsize=SIZE)
    axes = fig.subplots(1, len(structures), squeeze=False)
    for ax, structure in zip(axes[0], structures, strict=True):
        names = [o for o in result.optimizers
                 if result.costs((objective, plant, structure, o))]
        data = [result.costs((objective, plant, structure, o)) for o in names]
        ax.boxplot(data, tick_labels=[_label(o) for o in names])
        log_y(ax)
        ax.set_title(_label(structure), fontsize=10)
        ax.tick_params(axis="x", rotation=45, labelsize=8)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0][0].set_ylabel(f"final F ({objective})")
    fig.suptitle(f"{plant}: final cost over {result.campaign.seeds} seeds per optimizer")
    return fig


def robustness(result: StudyResult, objective: str, plant: str) -> Figure:
    fig = Figure(figsize=SIZE)
    ax = fig.subplots()
    theta = result.campaign.plant(plant).delay
    for structure in result.structures:
        cell = (objective, plant, structure, "hbo")
        points = [r.point for r in result.robustness if r.cell == cell]
        if not points:
            continue
        const = [p for p in points if not p.varying]
        d = np.array([p.delta for p in const]) * 100.0
        f = np.array([p.F for p in const])
        bad = np.array([p.diverged for p in const])
        color = COLORS.get(structure)
        ax.plot(d, f, "o-", color=color, label=f"{_label(structure)} (HBO)")
        if bad.any():
            ax.plot(d[bad], f[bad], "x", color="k", ms=10, mew=2)
        for p in points:
            if p.varying:  # the sine-varying delay, as a level line
                ax.axhline(p.F, color=color, ls="--", lw=1)
        # the exact stability interval's ends, where they fall inside the plotted range
        for m in result.margins:
            iv = m.robustness.interval
            if m.cell != cell or iv is None or not iv.nominal_stable or theta <= 0:
                continue
            for end in (iv.lo, iv.hi):
                if abs(end / theta - 1.0) <= 0.3:
                    ax.axvline(100.0 * (end / theta - 1.0), color=color, ls=":", lw=1.5)
    log_y(ax)
    ax.set_xlabel("plant delay error δ [%] (model delay nominal)")
    ax.set_ylabel(f"F ({objective})")
    ax.set_title(f"{plant}: best HBO controllers under delay mismatch (× diverged; dashed: "
                 "sine-varying delay; dotted: ends of the exact stability interval)",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def tradeoff(result: StudyResult, plant: str) -> Figure | None:
    from deadtime.report.tradeoff import tradeoff_figure

    points = [p for p in result.tradeoff if p.plant == plant]
    if not points:
        return None
    settings = result.campaign.report
    return tradeoff_figure(points, f"{plant}: F at the nominal delay against the guaranteed "
                                   f"delay range ({settings.tradeoff_optimizer}, "
                                   f"{settings.tradeoff_seeds} seeds, "
                                   f"{settings.tradeoff_objective} weights)")


FigureJob = tuple[str, str, tuple[str, ...]]  # (stem, builder, its arguments after result)
BUILDERS = {"convergence": convergence, "boxplot": boxplot, "robustness": robustness,
            "optimizer_comparison": optimizer_comparison,
            "structure_comparison": structure_comparison, "tradeoff": tradeoff}


def figure_jobs(result: StudyResult) -> list[FigureJob]:
    """Every figure of the report, as (stem, builder, arguments), in report order."""
    jobs: list[FigureJob] = []
    for objective in result.objectives:
        for plant in result.plants:
            tag = f"{objective}_{plant}"
            jobs += [(f"convergence_{tag}", "convergence", (objective, plant)),
                     (f"boxplot_{tag}", "boxplot", (objective, plant)),
                     (f"robustness_{tag}", "robustness", (objective, plant)),
                     (f"msp_hbo_vs_fpa_{tag}", "optimizer_comparison", (objective, plant))]
            jobs += [(f"response_{tag}_{o}", "structure_comparison", (objective, plant, o))
                     for o in ("hbo", "fpa")]
    jobs += [(f"tradeoff_{plant}", "tradeoff", (plant,)) for plant in result.plants]
    return jobs


def render(job: tuple[StudyResult, list[FigureJob], Path]) -> dict[str, list[Path]]:
    """Draw and save some of the figures (a worker's share); skips figures without data."""
    result, jobs, folder = job
    out = {}
    # Titles at a fixed height: matplotlib's automatic placement measures every tick
    # label once more on each save, only to move a title clear of ticks on top or an
    # offset text, which these figures do not have (a quarter of the save time;
    # the images are the same pixel for pixel).
    with one_blas_thread(), rc_context({"axes.titley": 1.0}):  # the other workers draw too
        for stem, builder, args in jobs:
            fig = BUILDERS[builder](result, *args)  # type: ignore[operator]
            if fig is not None:
                out[stem] = save(fig, folder, stem)
    return out


def all_figures(result: StudyResult, folder: Path,
                executor: Executor | None = None) -> dict[str, list[Path]]:
    """Every figure of the report, keyed by stem, in report order; drawn in this
    process, or shared out over ``executor``'s workers (rendering is most of a
    report's time)."""
    jobs = figure_jobs(result)
    if executor is None:
        return render((result, jobs, folder))
    shares = [jobs[i::8] for i in range(8) if jobs[i::8]]
    done: dict[str, list[Path]] = {}
    for share in [f.result() for f in [executor.submit(render, (result, share, folder))
                                       for share in shares]]:
        done |= share
    return {stem: done[stem] for stem, _, _ in jobs if stem in done}
