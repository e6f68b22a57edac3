"""Outputs of ``deadtime identify``: the fit as JSON and CSV, one figure."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from deadtime import __version__
from deadtime.files import write_csv, write_json
from deadtime.identify import Identification
from deadtime.report.figures import save


def identification_figure(fit: Identification) -> Figure:
    """Data and model output, the input, the residuals; the held-out tail shaded."""
    record = fit.record
    t = record.t
    fig = Figure(figsize=(9.0, 7.0))
    ax_y, ax_u, ax_e = fig.subplots(3, 1, sharex=True, height_ratios=(3, 1.4, 1.4))
    ax_y.plot(t, record.y, color="0.55", lw=1.0, label="measured y")
    ax_y.plot(t, fit.y_model, color="C0", lw=1.4, label=f"{fit.model.name} model")
    ax_u.step(t, record.u, where="post", color="C2", lw=1.1, label="input u (held)")
    ax_e.plot(t, fit.residuals, color="C3", lw=0.8, label="residual y − ŷ")
    if fit.n_fit < record.size:
        for ax in (ax_y, ax_u, ax_e):
            ax.axvspan(t[fit.n_fit], t[-1], color="0.92", zorder=0)
        ax_y.text(t[fit.n_fit], ax_y.get_ylim()[1], " held out", va="top", fontsize=8,
                  color="0.4")
    held = ("" if fit.holdout_fit_percent is None
            else f", held out {fit.holdout_fit_percent:.1f} %")
    shown = {n: v for n, v in fit.parameters.items() if n in fit.model.parameters}
    values = ", ".join(f"{'θ' if n == 'theta' else n} = {v:.4g}"
                       + (" s" if n in ("T", "theta", "Tz") else "") for n, v in shown.items())
    lo, hi = fit.theta_interval
    ax_y.set_title(f"{fit.model.form}: {values} (θ 95 % [{lo:.4g}, {hi:.4g}] s)\n"
                   f"fit {fit.fit_percent:.1f} %{held}", fontsize=10)
    ax_y.set_ylabel("y")
    ax_u.set_ylabel("u")
    ax_e.set_ylabel("residual")
    ax_e.set_xlabel("t [s]")
    for ax in (ax_y, ax_u, ax_e):
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    return fig


def write_identification(fit: Identification, out: Path, source: str) -> list[Path]:
    """identification.json, identification.csv (t, u, y, model, residual) and
    identification.{png,svg} under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "identification.json", {"source": source, "version": __version__,
                                              **fit.to_dict()})
    record = fit.record
    write_csv(out / "identification.csv", [
        {"t": float(t), "u": float(u), "y": float(y), "y_model": float(m),
         "residual": float(y - m), "fitted": bool(k < fit.n_fit)}
        for k, (t, u, y, m) in enumerate(zip(record.t, record.u, record.y, fit.y_model,
                                             strict=True))])
    figure = identification_figure(fit)
    paths = [out / "identification.json", out / "identification.csv"]
    paths += save(figure, out, "identification")
    return paths


__all__ = ["identification_figure", "write_identification"]
