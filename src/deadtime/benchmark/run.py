"""The benchmark, end to end: every plant's model, every rule at its published setting
and detuned to each Ms target, every structure tuned at Ms ≤ each target (campaigns:
content-keyed, resumable, any executor) and refined to a certified local optimum
(``certify``), every controller measured on the true plant (docs/benchmark.md).

The result is deterministic: each plant's rules and its local stage are a task of
their own whose result depends on the plant alone (computed the same wherever they
run), the tuned controllers come from the campaign's records (bit-identical on every
executor and after a resume), and the entries are collected in a fixed order, so
``results.json`` without its ``info`` is the same however the benchmark was run.
"""

from __future__ import annotations

import math
import platform
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor, Future
from dataclasses import asdict, dataclass, field
from typing import Any

from tqdm.auto import tqdm

from deadtime.benchmark.batches import BatchPlant
from deadtime.benchmark.certify import Cell, Certified, certify_cells
from deadtime.benchmark.criteria import Criteria, measure
from deadtime.benchmark.methods import RULES, Design, detuned, published
from deadtime.benchmark.models import Experiments, PlantModel, experiments, identify_model
from deadtime.benchmark.optimal import (
    FREE,
    OBJECTIVES,
    PAPER_STRUCTURE,
    STRUCTURES,
    OptimalSettings,
    optimal_campaigns,
    unusable,
)
from deadtime.blas import one_blas_thread
from deadtime.campaign import run_campaigns
from deadtime.campaign.executor import completed, on_executor
from deadtime.campaign.record import RunRecord
from deadtime.campaign.spec import Campaign
from deadtime.campaign.store import Store
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.precompile import compile_phase
from deadtime.simulate.scenario import Scenario

DEFAULT_MS = (1.4, 1.6, 2.0)
DETUNABLE = tuple(k for k, rule in RULES.items() if rule.detune is not None)
PUBLISHED_MSP = "MSP-PI-PD (HBO, no Ms bound)"  # the paper's method as published


@dataclass(frozen=True)
class BenchmarkSettings:
    """What a benchmark compares.

    Attributes:
        ms_levels: the Ms targets.
        methods: the rules (keys of ``methods.RULES``).
        structures: the structures tuned at equal Ms (keys of ``optimal.STRUCTURES``).
        optimal: how they are tuned (optimizer, budget, seeds).
    """

    ms_levels: tuple[float, ...] = DEFAULT_MS
    methods: tuple[str, ...] = tuple(RULES)
    structures: tuple[str, ...] = tuple(STRUCTURES)
    optimal: OptimalSettings = field(default_factory=OptimalSettings)

    def __post_init__(self) -> None:
        for b in self.ms_levels:
            if not (isinstance(b, int | float) and math.isfinite(b) and b > 1.0):
                raise DeadtimeError(f"--ms: every Ms target must be a number > 1, got {b!r}")
        unknown = [m for m in self.methods if m not in RULES]
        if unknown:
            raise DeadtimeError(f"--methods: unknown {', '.join(unknown)}; known: "
                                f"{', '.join(RULES)}")
        unknown = [o for o in self.optimal.objectives if o not in OBJECTIVES]
        if unknown or not self.optimal.objectives:
            raise DeadtimeError(f"--objectives: give one or more of {', '.join(OBJECTIVES)}"
                                + (f"; unknown {', '.join(unknown)}" if unknown else ""))
        unknown = [s for s in self.structures if s not in STRUCTURES]
        if unknown:
            raise DeadtimeError(f"--structures: unknown {', '.join(unknown)}; known: "
                                f"{', '.join(STRUCTURES)}")


@dataclass(frozen=True)
class Entry:
    """One controller of the benchmark on one plant.

    Attributes:
        plant: the plant's label.
        method: "SIMC PI", "PI", "MSP-PI-PD", … (``PUBLISHED_MSP`` for the paper's).
        kind: "published" (a rule at its setting, the paper's MSP), "detuned" (a rule
            at an Ms target) or "optimal" (a structure tuned for load IAE at Ms ≤ target).
        ms_target: the Ms target (None for a published one).
        structure: the structure's key (None: no controller, see ``note``).
        gains: its gains.
        parameter: a rule's tuning parameter (τc, λ, T0).
        criteria: what was measured (None: no controller).
        seed_costs: an optimal one's load IAE per seed after the global search (NaN:
            that seed found no controller meeting the bound).
        certificate: an optimal one's local stage (``deadtime.tuning.local``): its
            ``Certificate``, the cost it ended at, its starts, the gains it took
            beyond the global search's box.
        note: why there is no controller, or what to know about it.
    """

    plant: str
    method: str
    kind: str
    ms_target: float | None
    structure: str | None
    gains: Mapping[str, float] = field(default_factory=dict)
    parameter: float | None = None
    criteria: Criteria | None = None
    seed_costs: tuple[float, ...] = ()
    note: str = ""
    certificate: Mapping[str, Any] | None = None

    @property
    def load_iae(self) -> float:
        """The entry's load IAE, inf when it has no controller that works (stable at
        θ0, internally stable, settling: ``Criteria.works``)."""
        c = self.criteria
        return c.load_iae if c is not None and c.works and math.isfinite(c.load_iae) \
            else math.inf

    def to_dict(self) -> dict[str, object]:
        out = asdict(self)
        out["criteria"] = self.criteria.to_dict() if self.criteria else None
        out["gains"] = dict(self.gains)
        out["certificate"] = dict(self.certificate) if self.certificate else None
        return out


@dataclass(frozen=True)
class PlantCase:
    """A plant of the batch with the model its methods see and its experiments, or
    why it cannot be benchmarked (``failure``; then no model and no experiments, and
    every method counts as a failure on it)."""

    plant: BatchPlant
    model: PlantModel | None
    experiments: Experiments | None
    failure: str = ""
    seconds: float = field(default=0.0, compare=False)  # the fit's wall time (info only)

    @property
    def tau(self) -> float:
        """τ = L/(L + T) of the model (NaN: no model)."""
        return self.model.normalized_delay if self.model is not None else math.nan

    def to_dict(self) -> dict[str, object]:
        out = {"label": self.plant.label, "family": self.plant.family,
               "parameter": self.plant.parameter, "plant": str(self.plant.plant)}
        m, runs = self.model, self.experiments
        if m is None or runs is None:
            return out | {"failure": self.failure}
        return out | {"model": m.expression, "model_kind": m.kind,
                      "fit_percent": m.fit_percent, "tau": m.normalized_delay,
                      "t_final": runs.load.t_final, "dt": runs.load.dt}


@dataclass
class BenchmarkResult:
    batch: str
    settings: BenchmarkSettings
    cases: list[PlantCase]
    entries: list[Entry]
    info: dict[str, object] = field(default_factory=dict)

    def at(self, ms_target: float) -> list[Entry]:
        """The controllers compared at this Ms: detuned rules and optimal structures."""
        return [e for e in self.entries if e.ms_target == ms_target]

    def to_dict(self) -> dict[str, object]:
        s = self.settings
        return {"batch": self.batch,
                "settings": {"ms_levels": list(s.ms_levels), "methods": list(s.methods),
                             "structures": list(s.structures),
                             "optimal": asdict(s.optimal)},
                "plants": [c.to_dict() for c in self.cases],
                "entries": [e.to_dict() for e in self.entries], "info": self.info}


def _measured(plant: Plant, design: Design, kind: str, runs: Experiments,
              label: str) -> Entry:
    if design.structure is None:
        return Entry(label, design.method, kind, design.ms_target, None, note=design.note)
    criteria = measure(plant, design.structure, design.gains, runs)
    return Entry(label, design.method, kind, design.ms_target, design.structure.key,
                 dict(design.gains), design.parameter, criteria, note=design.note)


def rule_entries(case: PlantCase, settings: BenchmarkSettings) -> list[Entry]:
    """Every rule at its published setting, then each detunable one at each Ms."""
    assert case.model is not None and case.experiments is not None
    plant, label = case.plant.plant, case.plant.label
    out = [_measured(plant, published(plant, case.model, key), "published", case.experiments,
                     label) for key in settings.methods]
    for b in settings.ms_levels:
        for key in settings.methods:
            if key in DETUNABLE:
                out.append(_measured(plant, detuned(plant, case.model, key, b), "detuned",
                                     case.experiments, label))
    return out


def _best(records: Sequence[RunRecord]) -> tuple[RunRecord | None, tuple[float, ...]]:
    costs = tuple(r.fun if r.done else math.nan for r in records)
    done = [r for r in records if r.done and math.isfinite(r.fun)]
    return (min(done, key=lambda r: r.fun) if done else None), costs


CellKey = tuple[str, str, str]  # (scenario, objective, structure label)


def _grouped(records: Sequence[RunRecord]) -> dict[CellKey, list[RunRecord]]:
    cells: dict[CellKey, list[RunRecord]] = {}
    for r in records:
        cells.setdefault((r.labels.scenario, r.labels.objective, r.labels.structure),
                         []).append(r)
    return cells


def certification_cells(campaigns: Sequence[Campaign],
                        records: Sequence[Sequence[RunRecord]],
                        settle: Sequence[Scenario] = ()) -> list[Cell]:
    """The Ms-constrained cells of a plant's campaigns, with their seeds' results, for
    the local stage (``certify``; ``settle``: the other experiments the controllers
    must settle in); the free MSP is the paper's method as published."""
    out = []
    for campaign, recs in zip(campaigns, records, strict=True):
        for (scenario, objective, label), group in _grouped(recs).items():
            if objective == FREE:
                continue
            seeds = tuple(dict(r.gains) for r in group if r.done and math.isfinite(r.fun))
            out.append(Cell(label, campaign.structure(label), scenario,
                            next(e.value for e in campaign.scenarios if e.label == scenario),
                            objective, campaign.objective(objective), seeds, tuple(settle)))
    return out


def optimal_entries(case: PlantCase, settings: BenchmarkSettings,
                    campaigns: Sequence[Campaign],
                    records: Sequence[Sequence[RunRecord]],
                    certified: Sequence[Certified | None]) -> list[Entry]:
    """Each structure's certified optimum at each Ms (``certified``, in the order of
    ``certification_cells``), and the paper's free MSP (the best seed)."""
    assert case.model is not None and case.experiments is not None
    out = []
    for label in settings.structures:
        why = unusable(label, case.model)
        if why is not None:
            out += [Entry(case.plant.label, label, "optimal", b, None, note=why)
                    for b in settings.ms_levels]
    refined = iter(certified)
    for campaign, recs in zip(campaigns, records, strict=True):
        for (scenario, objective, label), group in _grouped(recs).items():
            best, costs = _best(group)
            free = objective == FREE
            target = None if free else float(objective.removeprefix("ms-"))
            method = PUBLISHED_MSP if free else label if scenario == "load" \
                else f"{label} ({OBJECTIVES[scenario]})"
            kind = "published" if free else "optimal"
            local = None if free else next(refined)
            found = local.gains if local is not None else best.gains if free and best else None
            if found is None:
                notes = {r.error or r.message for r in group}
                if best is not None:  # seeds ended within the bound, but none settles
                    notes = {f"no controller with Ms <= {target:g} that settles within the "
                             f"experiment: the local stage from the {len(costs)} seeds' "
                             "results (and the contained structure's optimum) found none"}
                out.append(Entry(case.plant.label, method, kind, target, None,
                                 seed_costs=costs, note="; ".join(sorted(notes))))
                continue
            structure = campaign.structure(label)
            gains = dict(found)
            criteria = measure(case.plant.plant, structure, gains, case.experiments)
            certificate = None if local is None else local.certificate.to_dict() | {
                "fun": local.fun, "starts": list(local.starts),
                "beyond_box": list(local.beyond_box)}
            out.append(Entry(case.plant.label, method, kind, target, structure.key, gains,
                             None, criteria, costs, certificate=certificate))
    return out


def _case(p: BatchPlant) -> PlantCase:
    """One plant's identified model and experiments, or why there are none."""
    start = time.perf_counter()
    try:
        model = identify_model(p.plant)
        return PlantCase(p, model, experiments(model, p.plant.delay),
                         seconds=time.perf_counter() - start)
    except DeadtimeError as exc:
        return PlantCase(p, None, None, failure=f"{p.label}: {exc}",
                         seconds=time.perf_counter() - start)


def failure_entries(case: PlantCase, settings: BenchmarkSettings) -> list[Entry]:
    """A plant that cannot be benchmarked: every method a failure, with the reason."""
    label, why = case.plant.label, case.failure
    out = [Entry(label, RULES[k].name, "published", None, None, note=why)
           for k in settings.methods]
    for b in settings.ms_levels:
        out += [Entry(label, RULES[k].name, "detuned", b, None, note=why)
                for k in settings.methods if k in DETUNABLE]
        out += [Entry(label, s, "optimal", b, None, note=why) for s in settings.structures]
    return out


def prepare(batch: Sequence[BatchPlant], progress: bool = False,
            executor: Executor | None = None) -> list[PlantCase]:
    """Each plant's identified model and experiments (or why it has none: a plant
    that cannot be identified is one failed case, the batch goes on), on the
    executor's workers when there are some: the fits are independent, the same
    computation wherever it runs (so the same bits), and the workers have nothing
    else to do before the campaigns, which need the models."""
    with tqdm(total=len(batch), desc="models", unit="plant", disable=not progress,
              dynamic_ncols=True) as bar:
        if executor is None:
            cases = []
            for p in batch:
                cases.append(_case(p))
                bar.update(1)
            return cases
        futures = [executor.submit(_case, p) for p in batch]
        for _ in completed(futures):  # the first error at once, a dead worker as WorkerDied
            bar.update(1)
        return [f.result() for f in futures]


Timed = tuple[list[Entry], float]  # a task's entries and its wall time


def rule_loops(cases: Sequence[PlantCase], settings: BenchmarkSettings
               ) -> list[tuple[Plant, Any]]:
    """The loops the rules' tasks simulate (each rule's structure on its plant), for the
    compile phase; a detuned design has its published one's structure and orders."""
    return [(c.plant.plant, design.structure) for c in cases if c.model is not None
            for design in (published(c.plant.plant, c.model, key) for key in settings.methods)
            if design.structure is not None]


def rules_of(case: PlantCase, settings: BenchmarkSettings) -> Timed:
    """The plant's rules, published and detuned, measured (its failures if it has none)."""
    start = time.perf_counter()
    with one_blas_thread():
        out = failure_entries(case, settings) if case.failure else rule_entries(case, settings)
    return out, time.perf_counter() - start


def optima_of(case: PlantCase, settings: BenchmarkSettings, campaigns: Sequence[Campaign],
              records: Sequence[Sequence[RunRecord]], cells: Sequence[Cell]) -> Timed:
    """The plant's local stage (``certify``) and its optima measured."""
    start = time.perf_counter()
    with one_blas_thread():
        certified = certify_cells(case.plant.plant, cells)
        out = optimal_entries(case, settings, campaigns, records, certified)
    return out, time.perf_counter() - start


def benchmark_loops(batch: Sequence[BatchPlant], settings: BenchmarkSettings | None = None
                    ) -> tuple[list[tuple[Plant, Any]], list[tuple[Plant, Any]]]:
    """The loops ``run_benchmark`` tunes on this batch (its campaigns' runs) and those it
    simulates a controller at a time (the rules'), for ``deadtime compile``; each
    plant's model is identified here."""
    settings = settings or BenchmarkSettings()
    cases = prepare(batch)
    runs = [(run.plant, run.structure) for c in cases
            if c.model is not None and c.experiments is not None
            for campaign in optimal_campaigns(c.plant, c.model, c.experiments,
                                              settings.ms_levels, settings.structures,
                                              settings.optimal)
            for run in campaign.runs()]
    return runs, rule_loops(cases, settings)


def run_benchmark(batch_name: str, batch: Sequence[BatchPlant],
                  settings: BenchmarkSettings | None = None,
                  executor: int | Executor | None = None, *, store: Store | None = None,
                  progress: bool = False) -> BenchmarkResult:
    """The benchmark (module docstring). The tuning campaigns, each plant's rules and
    each plant's local stage with its measurements run on ``executor``; this process
    plans, collects and writes."""
    settings = settings or BenchmarkSettings()
    start, cpu = time.perf_counter(), time.process_time()
    # the compile phase, here, before the workers get work: identification's and the
    # analysis kernels now; the loops' with the campaigns (``run_campaigns``)
    compile_phase(analysis=True, identification=True, progress=progress)
    cases = prepare(batch, progress, executor if isinstance(executor, Executor) else None)
    campaigns = [[] if c.model is None or c.experiments is None else optimal_campaigns(
        c.plant, c.model, c.experiments, settings.ms_levels, settings.structures,
        settings.optimal) for c in cases]
    flat = [c for per_plant in campaigns for c in per_plant]
    executions = run_campaigns(flat, executor, store=store, progress=progress,
                               own_loops=rule_loops(cases, settings))
    entries: list[Entry] = []
    tasks: dict[str, list[float]] = {"models": [c.seconds for c in cases], "rules": [],
                                     "optima": []}
    computed = from_store = 0
    try:
        # the first next() submits every campaign; the rules then queue behind them
        pending = [next(executions)] if flat else []
        rules = [on_executor(executor, rules_of, case, settings) for case in cases]
        optima: list[Future[Timed] | None] = []  # None: no model, no optima
        for case, per_plant in zip(cases, campaigns, strict=True):
            records = []
            for _ in per_plant:
                execution = pending.pop() if pending else next(executions)
                records.append(execution.records)
                computed += execution.computed
                from_store += execution.skipped
            if case.failure:
                optima.append(None)
                continue
            both = case.experiments
            assert both is not None
            cells = certification_cells(per_plant, records, (both.load, both.setpoint))
            optima.append(on_executor(executor, optima_of, case, settings, per_plant,
                                      records, cells))
        with tqdm(total=len(cases), desc="local stage", unit="plant", disable=not progress,
                  dynamic_ncols=True) as bar:
            for own, best in zip(rules, optima, strict=True):
                for job, kind in ((own, "rules"), (best, "optima")):
                    done, seconds = ([], 0.0) if job is None else job.result()
                    entries += done
                    tasks[kind].append(seconds)
                bar.update(1)
    finally:
        executions.close()
    result = BenchmarkResult(batch_name, settings, cases, entries)
    runs = sum(len(c.runs()) for c in flat)
    seconds = time.perf_counter() - start
    result.info = {"seconds": seconds, "main_cpu_seconds": time.process_time() - cpu,
                   "task_seconds": tasks, "runs": runs, "computed": computed,
                   "from_store": from_store, "runs_per_second": computed / seconds,
                   "executor": type(executor).__name__ if isinstance(executor, Executor)
                   else ("serial" if executor in (None, 1) else f"process:{executor}"),
                   "python": platform.python_version(), "machine": platform.machine()}
    return result


__all__ = [
    "DEFAULT_MS",
    "PAPER_STRUCTURE",
    "PUBLISHED_MSP",
    "BenchmarkResult",
    "BenchmarkSettings",
    "Entry",
    "PlantCase",
    "run_benchmark",
]
