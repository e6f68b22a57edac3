"""Outputs of ``deadtime tune``: the tuned gains and costs, the history, two figures."""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from deadtime.analysis.robustness import LoopRobustness
from deadtime.campaign.keys import scenario_content
from deadtime.cost.delay_range import DelayRobustness
from deadtime.files import write_csv, write_json
from deadtime.report.figures import SIZE, save
from deadtime.simulate import Response, simulate
from deadtime.simulate.scenario import Scenario
from deadtime.tuning.tune import TuneResult


def response_figure(response: Response, title: str, label: str) -> Figure:
    """One controller's output and control signal (``deadtime tune``, the app)."""
    fig = Figure(figsize=SIZE)
    response.plot(fig.subplots(2, 1, sharex=True), labels=[label])
    fig.suptitle(title)
    return fig


def tune_result_content(result: TuneResult, scenario: Scenario, seed: int | None = None, *,
                        robustness: LoopRobustness | None = None,
                        delay_range: DelayRobustness | None = None,
                        weights: dict[str, float] | None = None) -> dict[str, object]:
    """What result.json holds (``deadtime tune``, the app, ``deadtime export`` reads it)."""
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
                       weights: dict[str, float] | None = None) -> list[Path]:
    """result.json, history.csv, response.{png,svg}, convergence.{png,svg} under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    history = result.optimization.history
    write_json(out / "result.json", tune_result_content(
        result, scenario, seed, robustness=robustness, delay_range=delay_range,
        weights=weights))
    write_csv(out / "history.csv", [
        {"nit": int(i), "nfev": int(n), "best_F": float(b)}
        for i, n, b in zip(history.nit, history.nfev, history.best, strict=True)
    ])
    response = simulate(result.plant, result.structure, result.gains, scenario)
    fig = response_figure(response, f"{result.structure.describe()} on {result.plant}",
                          f"{result.structure.title}, F = {result.fun:.5g}")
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
