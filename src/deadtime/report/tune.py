"""Outputs of ``deadtime tune``: the tuned gains and costs, the history, two figures."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib.figure import Figure

from deadtime.analysis.robustness import LoopRobustness
from deadtime.campaign.keys import scenario_content
from deadtime.cost import Metrics, Objective
from deadtime.cost.delay_range import DelayRobustness
from deadtime.files import write_csv, write_json
from deadtime.report.figures import SIZE, save
from deadtime.simulate import Response, Simulator
from deadtime.simulate.scenario import Scenario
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


@dataclass(frozen=True)
class CaseRun:
    """The tuned controller in one scenario: the one it was tuned in, or another true
    delay it was tuned for (``delay_cases``)."""

    label: str
    response: Response
    cost: float | None  # F under the tuning's weights (None without them)

    @property
    def diverged(self) -> bool:
        return bool(self.response.diverged[0])

    def note(self) -> str:
        """What a legend or a printout says of it: its F, or that it diverged."""
        if self.diverged:
            return "diverged"
        return "" if self.cost is None else f"F = {self.cost:.5g}"

    def to_dict(self) -> dict[str, object]:
        return {"label": self.label, "F": self.cost, "diverged": self.diverged}


def run_cases(result: TuneResult, scenario: Scenario, weights: Mapping[str, float] | None,
              cases: Sequence[tuple[str, Scenario]] = ()) -> list[CaseRun]:
    """The tuned controller in ``scenario`` (labelled by its delay when there are
    ``cases``, else by the structure), then in each of ``cases``."""
    if not cases:
        tuned = result.structure.title
    elif scenario.plant_delay is None:
        tuned = f"nominal θ = {result.plant.delay:g} s"
    else:
        tuned = scenario.plant_delay.describe()
    runs = []
    for label, case in [(tuned, scenario), *cases]:
        sim = Simulator(result.plant, result.structure, case)
        gains = sim.gains_array(result.gains)
        out = sim.run(gains, trace=True)
        cost = None if weights is None else float(Objective(weights=dict(weights)).combine(
            Metrics.from_kernel(out, sim), case)[0])
        runs.append(CaseRun(label, Response.from_kernel(sim, gains, out), cost))
    return runs


def tune_response_figure(result: TuneResult, runs: Sequence[CaseRun],
                         aggregate: str = "max") -> Figure:
    """``deadtime tune``'s response figure: the tuned scenario, and with more ``runs``
    (``run_cases``) the same controller at the other true delays it was tuned for,
    each with its own F; the title gives the F tuned for (their worst case or mean)."""
    title = f"{result.structure.describe()} on {result.plant}"
    if len(runs) == 1:
        return responses_figure([(f"{result.structure.title}, F = {result.fun:.5g}",
                                  runs[0].response)], title)
    drawn = [(f"{r.label}, {r.note()}" if r.note() else r.label, r.response) for r in runs]
    what = "worst case" if aggregate == "max" else "mean"
    return responses_figure(drawn, f"{title}\nF = {result.fun:.5g}: the {what} over the "
                                   "delays it was tuned for")


def tune_result_content(result: TuneResult, scenario: Scenario, seed: int | None = None, *,
                        robustness: LoopRobustness | None = None,
                        delay_range: DelayRobustness | None = None,
                        weights: dict[str, float] | None = None,
                        runs: Sequence[CaseRun] = ()) -> dict[str, object]:
    """What result.json holds (``deadtime tune``, the app, ``deadtime export`` reads it);
    ``runs`` (``run_cases``): F at each delay it was tuned for, when more than one."""
    opt = result.optimization
    history = opt.history
    structure = result.structure
    return {
        "plant": str(result.plant),
        "structure": structure.key,
        "fixed": dict(structure.fixed),
        "bounds": dict(zip(structure.free_names, structure.bounds, strict=True)),
        "derivative": structure.derivative,
        "filter_n": structure.filter_n,
        "model": str(structure.model) if structure.model is not None else None,
        "optimizer": opt.optimizer,
        "seed": seed,
        "scenario": scenario_content(scenario),
        "weights": weights,
        "delay_range": None if delay_range is None else {
            "range": delay_range.describe(),
            "seconds": list(delay_range.bounds(result.plant.delay)),
            "grid": list(delay_range.delays(result.plant.delay)),
            "profiles": list(delay_range.profiles), "aggregate": delay_range.aggregate},
        "over_delays": [r.to_dict() for r in runs] if len(runs) > 1 else None,
        "robustness": robustness.to_dict() if robustness is not None else None,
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


def write_tune_outputs(result: TuneResult, scenario: Scenario, out: Path,
                       seed: int | None = None, *, robustness: LoopRobustness | None = None,
                       delay_range: DelayRobustness | None = None,
                       weights: dict[str, float] | None = None,
                       runs: Sequence[CaseRun] = (),
                       aggregate: str = "max") -> list[Path]:
    """result.json, history.csv, response.{png,svg}, convergence.{png,svg} under ``out``;
    for a tuning over delays, ``runs`` (``run_cases``) puts F at each of them into
    result.json and their responses into the figure (default: the tuned scenario)."""
    runs = list(runs) or run_cases(result, scenario, weights)
    out.mkdir(parents=True, exist_ok=True)
    history = result.optimization.history
    write_json(out / "result.json", tune_result_content(
        result, scenario, seed, robustness=robustness, delay_range=delay_range,
        weights=weights, runs=runs))
    write_csv(out / "history.csv", [
        {"nit": int(i), "nfev": int(n), "best_F": float(b)}
        for i, n, b in zip(history.nit, history.nfev, history.best, strict=True)
    ])
    fig = tune_response_figure(
        result, runs, delay_range.aggregate if delay_range is not None else aggregate)
    paths = save(fig, out, "response")
    fig = Figure(figsize=SIZE)
    ax = fig.subplots()
    ax.plot(history.nfev, history.best, "o-", ms=3)
    ax.set_yscale("log")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best F so far")
    ax.set_title(f"{result.optimization.optimizer['name']} convergence")
    ax.grid(True, alpha=0.3)
    paths += save(fig, out, "convergence")
    return [out / "result.json", out / "history.csv", *paths]
