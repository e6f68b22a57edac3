"""The seed paper's study, done properly: every cell over many seeds, baselines, robustness.

References:
    The seed paper, §5 and Tables 2–7 (PAPER.md lists what it gives and leaves open).
"""

from __future__ import annotations

import itertools
import platform
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from deadtime.cost.objective import BatchCost
from deadtime.plant.catalog import get_plant
from deadtime.plant.model import Plant
from deadtime.simulate.kernel import VECTOR_LANES
from deadtime.simulate.simulator import kernel_key, warm_kernels
from deadtime.structures import PID, Structure, make_structure
from deadtime.study.config import MAX_SEEDS, StudyConfig
from deadtime.study.executor import map_runs, resolve_workers
from deadtime.study.run import RunSpec, run_one
from deadtime.study.stats import rank_sum, summarize
from deadtime.tuning import amigo_pi, amigo_pid, half_rule_fopdt, half_rule_sopdt, simc_pi, simc_pid

# The paper's numbers (Tables 2–7, ../paper/paper-tables.csv): PI-PD gains per
# plant and optimizer, and F per plant, optimizer and structure.
PAPER_GAINS: dict[tuple[str, str], dict[str, float]] = {
    ("G1", "fpa"): {"Kp1": 5.3, "Ki": 0.43, "Kd": 12.8, "Kp2": 1.3},
    ("G1", "hbo"): {"Kp1": 6.4, "Ki": 0.8, "Kd": 18.86, "Kp2": 0.9},
    ("G2", "fpa"): {"Kp1": 5.2, "Ki": 0.3, "Kd": 14.7, "Kp2": 0.8},
    ("G2", "hbo"): {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2},
    ("G3", "fpa"): {"Kp1": 2.8, "Ki": 0.25, "Kd": 4.7, "Kp2": 0.3},
    ("G3", "hbo"): {"Kp1": 1.3, "Ki": 0.33, "Kd": 3.5, "Kp2": 0.1},
}
PAPER_COST: dict[tuple[str, str, str], float] = {
    ("G1", "fpa", "pipd"): 124.426, ("G1", "fpa", "msp-pipd"): 120.81,
    ("G1", "hbo", "pipd"): 122.423, ("G1", "hbo", "msp-pipd"): 98.113,
    ("G2", "fpa", "pipd"): 134.0, ("G2", "fpa", "msp-pipd"): 127.54,
    ("G2", "hbo", "pipd"): 132.777, ("G2", "hbo", "msp-pipd"): 112.089,
    ("G3", "fpa", "pipd"): 158.962, ("G3", "fpa", "msp-pipd"): 150.0,
    ("G3", "hbo", "pipd"): 154.669, ("G3", "hbo", "msp-pipd"): 133.805,
}

Cell = tuple[str, str, str, str]  # (objective, plant, structure, optimizer)
CELL_KEYS = ("objective", "plant", "structure", "optimizer")


def cell_of(run: dict[str, Any]) -> Cell:
    return (run["objective"], run["plant"], run["structure"], run["optimizer"])


def plan_runs(config: StudyConfig) -> list[RunSpec]:
    """One spec per (objective, plant, structure, optimizer, seed).

    Run indices are cell·MAX_SEEDS + seed, so seed k of a cell gets the same
    generator whether the study has 5 seeds or 30.
    """
    specs = []
    cells = itertools.product(config.objectives, config.plants, config.structures,
                              config.optimizers)
    for c, (objective, plant, structure, optimizer) in enumerate(cells):
        for s in range(config.seeds):
            specs.append(RunSpec(
                index=c * MAX_SEEDS + s, plant=plant, structure=structure, optimizer=optimizer,
                seed_index=s, root_seed=config.root_seed, pop_size=config.pop_size,
                iterations=config.iterations, scenario=config.scenario(),
                objective=config.objective(objective), objective_name=objective,
                preset=config.presets.get(optimizer), derivative=config.derivative,
            ))
    return specs


@dataclass
class StudyResult:
    """Every run of a study plus the rows derived from them (all JSON-ready)."""

    config: StudyConfig
    runs: list[dict[str, Any]]
    baselines: list[dict[str, Any]] = field(default_factory=list)
    paper_gains: list[dict[str, Any]] = field(default_factory=list)
    robustness: list[dict[str, Any]] = field(default_factory=list)
    margins: list[dict[str, Any]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

    # ------------------------------------------------------------------ lookups
    def cell_runs(self, cell: Cell) -> list[dict[str, Any]]:
        return [r for r in self.runs if cell_of(r) == cell]

    def cells(self) -> list[Cell]:
        return list(dict.fromkeys(cell_of(r) for r in self.runs))

    def best_run(self, cell: Cell) -> dict[str, Any] | None:
        runs = self.cell_runs(cell)
        return min(runs, key=lambda r: r["fun"]) if runs else None

    def costs(self, cell: Cell) -> list[float]:
        return [r["fun"] for r in self.cell_runs(cell)]

    # ------------------------------------------------------------------ tables
    def statistics(self) -> list[dict[str, Any]]:
        rows = []
        for cell in self.cells():
            runs = self.cell_runs(cell)
            diverged = sum(bool(r["metrics"]["diverged"]) for r in runs)
            rows.append(dict(zip(CELL_KEYS, cell, strict=True))
                        | summarize(self.costs(cell)) | {"diverged_runs": diverged})
        return rows

    def rank_sums(self) -> list[dict[str, Any]]:
        rows = []
        c = self.config
        for objective, plant, structure in itertools.product(c.objectives, c.plants,
                                                             c.structures):
            for a, b in itertools.combinations(c.optimizers, 2):
                ca = self.costs((objective, plant, structure, a))
                cb = self.costs((objective, plant, structure, b))
                u, p = rank_sum(ca, cb)
                rows.append({"objective": objective, "plant": plant, "structure": structure,
                             "optimizer_a": a, "optimizer_b": b,
                             "median_a": float(np.median(ca)), "median_b": float(np.median(cb)),
                             "U": u, "p_value": p})
        return rows

    def to_frame(self) -> Any:
        """The per-run table as a pandas DataFrame (gains as columns)."""
        import pandas as pd

        rows = []
        for r in self.runs:
            rows.append({k: r[k] for k in ("objective", "plant", "structure", "optimizer",
                                           "seed_index", "fun", "nfev", "seconds")}
                        | {f"gain_{k}": v for k, v in r["gains"].items()}
                        | {k: r["metrics"][k] for k in ("iae", "iau", "overshoot",
                                                        "diverged")})
        return pd.DataFrame(rows)

    def to_dict(self) -> dict[str, Any]:
        return {"config": self.config.to_dict(), "info": self.info, "runs": self.runs,
                "statistics": self.statistics(), "rank_sums": self.rank_sums(),
                "baselines": self.baselines, "paper_gains": self.paper_gains,
                "robustness": self.robustness, "margins": self.margins}


def _evaluate(plant: Plant, structure: Structure, gains: dict[str, float],
              config: StudyConfig, scenario: Any = None) -> dict[str, Any]:
    """Every metric of one controller, and its F under each of the study's objectives."""
    scenario = scenario or config.scenario()
    cost = BatchCost(plant, structure, scenario)
    full = structure.gains_from_mapping(gains)
    metrics = cost.metrics(full[:, [structure.gain_names.index(n)
                                    for n in structure.free_names]])
    values = {f"F_{name}": float(config.objective(name).combine(metrics, scenario)[0])
              for name in config.objectives}
    return values | metrics.row(0)


def classical_baselines(config: StudyConfig) -> list[dict[str, Any]]:
    """SIMC and AMIGO PI/PID (half-rule fits) in the same scenario, stand-alone loops."""
    rows: list[dict[str, Any]] = []
    for name in config.plants:
        plant = get_plant(name)
        try:
            fo, so = half_rule_fopdt(plant), half_rule_sopdt(plant)
        except ValueError as exc:
            rows.append({"plant": name, "rule": "half rule", "error": str(exc)})
            continue
        for rule, gains in (("SIMC PI", simc_pi(fo)), ("SIMC PID", simc_pid(so)),
                            ("AMIGO PI", amigo_pi(fo)), ("AMIGO PID", amigo_pid(fo))):
            structure = PID(fixed={"Kd": 0.0}) if gains["Kd"] == 0.0 else PID()
            free = {k: v for k, v in gains.items() if k in structure.free_names}
            rows.append({"plant": name, "rule": rule, "structure": "pid (filtered, N = 100)",
                         "gains": gains, **_evaluate(plant, structure, free, config)})
    return rows


def resimulate_paper_gains(config: StudyConfig) -> list[dict[str, Any]]:
    """The paper's Tables 2/4/6 gains in the stand-alone loop and in a Smith predictor."""
    rows = []
    for (name, optimizer), gains in PAPER_GAINS.items():
        if name not in config.plants:
            continue
        plant = get_plant(name)
        for key in ("pipd", "sp-pipd"):
            structure = make_structure(key, derivative=config.derivative)
            rows.append({"plant": name, "optimizer": optimizer, "structure": key,
                         "gains": gains, **_evaluate(plant, structure, gains, config)})
    return rows


def robustness_table(result: StudyResult) -> list[dict[str, Any]]:
    """F and stability of each cell's best controller when the plant delay is θ(1 + δ),
    and under a sine-varying delay θ(1 + a·sin(2πt/P)); the model keeps θ."""
    from deadtime.delay import SineDelay
    from deadtime.study.robustness import structure_with_nominal_model, sweep

    config = result.config
    rows = []
    for cell in result.cells():
        best = result.best_run(cell)
        if best is None:
            continue
        objective, plant_name, key, optimizer = cell
        nominal = get_plant(plant_name)
        structure = structure_with_nominal_model(key, nominal, derivative=config.derivative)
        sine = SineDelay(mean=nominal.delay, amplitude=config.sine_amplitude * nominal.delay,
                         period=config.sine_period)
        for row in sweep(nominal, structure, best["gains"], scenario=config.scenario(),
                         objective=config.objective(objective), deltas=config.delay_deltas,
                         profiles=(sine,)):
            rows.append({"objective": objective, "plant": plant_name, "structure": key,
                         "optimizer": optimizer, **row})
    return rows


def margins_table(result: StudyResult) -> list[dict[str, Any]]:
    """Exact-delay margins of each HBO cell's best controller (loop broken at the plant input)."""
    from deadtime.analysis import margins

    rows = []
    for cell in result.cells():
        objective, plant_name, key, optimizer = cell
        best = result.best_run(cell)
        if best is None or optimizer != "hbo":
            continue
        plant = get_plant(plant_name)
        structure = make_structure(key, derivative=result.config.derivative)
        m = margins(plant, structure, best["gains"], points=20_001)
        rows.append({"objective": objective, "plant": plant_name, "structure": key,
                     "optimizer": optimizer, **m.to_dict()})
    return rows


def _kernel_jobs(specs: list[RunSpec]) -> list[tuple[Plant, Structure, int]]:
    """One warm-up job per kernel specialization the runs will need."""
    jobs: dict[tuple[object, ...], tuple[Plant, Structure, int]] = {}
    for spec in specs:
        plant = get_plant(spec.plant)
        structure = make_structure(spec.structure, derivative=spec.derivative)
        for n in (1, VECTOR_LANES):  # sequential optimizers and batches
            jobs.setdefault((*kernel_key(plant, structure), n), (plant, structure, n))
    return list(jobs.values())


def run_study(
    config: StudyConfig,
    executor: int | Executor | None = None,
    *,
    progress: bool | None = None,
    on_runs_done: Callable[[StudyResult], None] | None = None,
) -> StudyResult:
    """Run every cell of the study, then the baselines, paper gains and robustness rows.

    Args:
        config: what to run.
        executor: worker processes (int; 0 = one per core), an Executor, or None
            for this process. Defaults to ``config.workers``.
        progress: show a progress bar (default: when stderr is a terminal).
    """
    start = time.perf_counter()
    specs = plan_runs(config)
    workers = config.workers if executor is None else executor
    if isinstance(workers, int):
        workers = resolve_workers(workers)
        if workers > 1 and len(specs) < 2:
            workers = 1
    if workers != 1:
        map_runs(warm_kernels, _kernel_jobs(specs), workers, progress=progress,
                 description="compiling")
    runs = map_runs(run_one, specs, workers, progress=progress, description="tuning runs")
    result = StudyResult(config=config, runs=runs)
    if on_runs_done is not None:
        on_runs_done(result)
    result.baselines = classical_baselines(config)
    result.paper_gains = resimulate_paper_gains(config)
    result.robustness = robustness_table(result)
    result.margins = margins_table(result)
    import numba
    import scipy

    result.info = {
        "seconds": time.perf_counter() - start,
        "runs": len(runs),
        "workers": workers if isinstance(workers, int) else type(workers).__name__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
    }
    return result
