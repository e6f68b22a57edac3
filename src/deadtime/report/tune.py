"""Outputs of ``deadtime tune``: the tuned gains and costs, the history, two figures."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

from deadtime.analysis.robustness import LoopRobustness
from deadtime.campaign.keys import scenario_content
from deadtime.cost import Objective
from deadtime.cost.loop import Evaluation
from deadtime.files import write_csv, write_json
from deadtime.report.figures import SIZE, log_y, save
from deadtime.simulate import Response
from deadtime.structures.base import Predictor
from deadtime.tuning.tune import TuneResult


def response_figure(response: Response, title: str, label: str) -> Figure:
    """One controller's output and control signal (``deadtime tune``, the app)."""
    return responses_figure([(label, response)], title)


def responses_figure(cases: Sequence[tuple[str, Response]], title: str) -> Figure:
    """One controller's output and control signal in one or more scenarios (the first
    drawn bolder: the one it was tuned at; the others: other true delays)."""
    fig = Figure(figsize=SIZE)
    ax_y, ax_u = fig.subplots(2, 1, sharex=True)
    first = cases[0][1]
    ax_y.plot(first.t, first.r, "k--", lw=1, label="r")
    for i, (label, response) in enumerate(cases):
        width = 1.4 if i == 0 else 1.0
        ax_y.plot(response.t, response.y[0], lw=width, label=label)
        ax_u.plot(response.t, response.u[0], lw=width, label=label)
    ax_y.set_ylabel("output y")
    ax_u.set_ylabel("control u")
    ax_u.set_xlabel("time [s]")
    for ax in (ax_y, ax_u):
        ax.grid(True, alpha=0.3)
    ax_y.legend(loc="best", fontsize=8)
    fig.suptitle(title, fontsize=11 if "\n" in title else None)
    return fig


def tune_response_figure(result: TuneResult, runs: Sequence[Evaluation]) -> Figure:
    """``deadtime tune``'s response figure: the tuned scenario, and with more ``runs``
    (``Loop.cases``) the same controller at the other true delays it was tuned for,
    each with its own F; the title gives the F tuned for (their worst case or mean)."""
    title = f"{result.structure.describe()} on {result.plant}"
    if len(runs) == 1:
        return responses_figure([(f"{result.structure.title}, F = {result.fun:.5g}",
                                  runs[0].response)], title)
    drawn = [(f"{r.label}, {r.note()}", r.response) for r in runs]
    span = result.objective.delay_range
    aggregate = span.aggregate if span is not None else result.delay_set.aggregate
    what = "worst case" if aggregate == "max" else "mean"
    return responses_figure(drawn, f"{title}\nF = {result.fun:.5g}: the {what} over the "
                                   "delays it was tuned for")


def _model(result: TuneResult) -> str | None:
    """The predictor's model when it is not the plant itself (None: it is, or none)."""
    s = result.structure
    if isinstance(s, Predictor) and (s.model_plant is not None or s.model_delay is not None):
        return str(s.model_for(result.plant))
    return None


def _weights(objective: Objective) -> dict[str, float]:
    """F's weights as result.json has always written them: w1 (IAE) and w2 (∫|u|) even
    when zero, then any other metric's."""
    w = dict(objective.weights)
    return {"iae": w.pop("iae", 0.0), "iau": w.pop("iau", 0.0), **w}


def tune_result_content(result: TuneResult, *, margins: LoopRobustness | None = None,
                        runs: Sequence[Evaluation] = ()) -> dict[str, object]:
    """What result.json holds (``deadtime tune``, the app; ``tuning.record.load_tuned``
    reads it back): the tuned controller's record, its metrics and history, and
    ``runs`` (``Loop.cases``): F at each delay it was tuned for, when more than one."""
    opt = result.optimization
    history = opt.history
    structure = result.structure
    delay_range = result.objective.delay_range
    theta = result.plant.delay
    return {
        "plant": str(result.plant),
        "structure": structure.key,
        "fixed": dict(structure.fixed),
        "bounds": dict(zip(structure.free_names, structure.bounds, strict=True)),
        "derivative": structure.derivative,
        "filter_n": structure.filter_n,
        "model": _model(result),
        **({} if structure.error_filter.is_identity else {"fr": {
            "num": list(structure.error_filter.num), "den": list(structure.error_filter.den),
            "describe": structure.error_filter.describe()}}),
        "optimizer": opt.optimizer,
        "seed": result.seed,
        "scenario": scenario_content(result.scenario),
        "weights": _weights(result.objective),
        **({} if result.objective.ms_max is None else {"ms_max": result.objective.ms_max}),
        "delay_range": None if delay_range is None else {
            "range": delay_range.describe(), "seconds": list(delay_range.bounds(theta)),
            "grid": list(delay_range.delays(theta)),
            "profiles": list(delay_range.profiles), "aggregate": delay_range.aggregate},
        "over_delays": [r.to_dict() for r in runs] if len(runs) > 1 else None,
        "robustness": margins.to_dict() if margins is not None else None,
        "gains": result.gains,
        "F": result.fun,
        "metrics": result.metrics.to_dict(),
        "nfev": opt.nfev,
        "nit": opt.nit,
        "success": opt.success,
        "message": opt.message,
        "history": {"nit": history.nit.tolist(), "nfev": history.nfev.tolist(),
                    "best": history.best.tolist()},
    }


def write_tune_outputs(result: TuneResult, out: Path, *,
                       margins: LoopRobustness | None = None,
                       runs: Sequence[Evaluation] | None = None) -> list[Path]:
    """result.json, history.csv, response.{png,svg}, convergence.{png,svg} under ``out``
    (a rule's design: result.json and the response);
    ``runs``: the loop at each delay it was tuned for (default ``result.loop.cases()``),
    their F into result.json and their responses into the figure."""
    runs = list(runs) if runs is not None else result.loop.cases()
    out.mkdir(parents=True, exist_ok=True)
    history = result.optimization.history
    write_json(out / "result.json", tune_result_content(result, margins=margins,
                                                        runs=runs))
    if result.optimization.optimizer.get("name") == "rule":  # designed: nothing converged
        return [out / "result.json", *save(tune_response_figure(result, runs), out,
                                           "response")]
    write_csv(out / "history.csv", [
        {"nit": int(i), "nfev": int(n), "best_F": float(b)}
        for i, n, b in zip(history.nit, history.nfev, history.best, strict=True)
    ])
    paths = save(tune_response_figure(result, runs), out, "response")
    fig = Figure(figsize=SIZE)
    ax = fig.subplots()
    ax.plot(history.nfev, history.best, "o-", ms=3)
    log_y(ax)  # plain tick labels: mathtext's first use costs ~1 s of a tune
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best F so far")
    ax.set_title(f"{result.optimization.optimizer['name']} convergence")
    ax.grid(True, alpha=0.3)
    paths += save(fig, out, "convergence")
    return [out / "result.json", out / "history.csv", *paths]
