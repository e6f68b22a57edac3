"""The benchmark, end to end: every plant's model, every rule at its published setting
and detuned to each Ms target, every structure tuned at Ms ≤ each target (campaigns:
content-keyed, resumable, any executor), every controller measured on the true plant
(docs/benchmark.md).

The result is deterministic: the rules are computed in this process in a fixed
order, the tuned controllers come from the campaign's records (bit-identical on
every executor and after a resume), so ``results.json`` without its ``info`` is the
same however the benchmark was run.
"""

from __future__ import annotations

import math
import platform
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from dataclasses import asdict, dataclass, field
from typing import Any

from tqdm.auto import tqdm

from deadtime.benchmark.batches import BatchPlant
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
from deadtime.campaign.executor import completed
from deadtime.campaign.record import RunRecord
from deadtime.campaign.spec import Campaign
from deadtime.campaign.store import Store
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant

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
        seed_costs: an optimal one's load IAE per seed (NaN: that seed found no
            controller meeting the bound); the entry keeps the best.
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

    @property
    def load_iae(self) -> float:
        """The entry's load IAE, inf when it has no controller that works (stable at
        θ0, internally stable, settling: ``Criteria.works``)."""
        c = self.criteria
        return c.load_iae if c is not None and c.works and math.isfinite(c.load_iae) \
            else math.inf

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["criteria"] = self.criteria.to_dict() if self.criteria else None
        out["gains"] = dict(self.gains)
        return out


@dataclass(frozen=True)
class PlantCase:
    """A plant of the batch with the model its methods see and its experiments."""

    plant: BatchPlant
    model: PlantModel
    experiments: Experiments

    def to_dict(self) -> dict[str, Any]:
        m = self.model
        return {"label": self.plant.label, "family": self.plant.family,
                "parameter": self.plant.parameter, "plant": str(self.plant.plant),
                "model": m.expression, "model_kind": m.kind, "fit_percent": m.fit_percent,
                "tau": m.normalized_delay, "t_final": self.experiments.load.t_final,
                "dt": self.experiments.load.dt}


@dataclass
class BenchmarkResult:
    batch: str
    settings: BenchmarkSettings
    cases: list[PlantCase]
    entries: list[Entry]
    info: dict[str, Any] = field(default_factory=dict)

    def at(self, ms_target: float) -> list[Entry]:
        """The controllers compared at this Ms: detuned rules and optimal structures."""
        return [e for e in self.entries if e.ms_target == ms_target]

    def to_dict(self) -> dict[str, Any]:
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


def optimal_entries(case: PlantCase, settings: BenchmarkSettings,
                    campaigns: Sequence[Campaign],
                    records: Sequence[Sequence[RunRecord]]) -> list[Entry]:
    """The best seed of each structure at each Ms (and the paper's free MSP)."""
    out = []
    for label in settings.structures:
        why = unusable(label, case.model)
        if why is not None:
            out += [Entry(case.plant.label, label, "optimal", b, None, note=why)
                    for b in settings.ms_levels]
    for campaign, recs in zip(campaigns, records, strict=True):
        cells: dict[tuple[str, str, str], list[RunRecord]] = {}
        for r in recs:
            cells.setdefault((r.labels.scenario, r.labels.objective, r.labels.structure),
                             []).append(r)
        for (scenario, objective, label), group in cells.items():
            best, costs = _best(group)
            free = objective == FREE
            target = None if free else float(objective.removeprefix("ms-"))
            method = PUBLISHED_MSP if free else label if scenario == "load" \
                else f"{label} ({OBJECTIVES[scenario]})"
            if best is None:
                notes = {r.error or r.message for r in group}
                out.append(Entry(case.plant.label, method, "published" if free else "optimal",
                                 target, None, seed_costs=costs, note="; ".join(sorted(notes))))
                continue
            structure = campaign.structure(label)
            criteria = measure(case.plant.plant, structure, best.gains, case.experiments)
            out.append(Entry(case.plant.label, method, "published" if free else "optimal",
                             target, structure.key, dict(best.gains), None, criteria, costs))
    return out


def _case(p: BatchPlant) -> PlantCase:
    """One plant's identified model and experiments."""
    try:
        model = identify_model(p.plant)
    except DeadtimeError as exc:
        raise DeadtimeError(f"{p.label}: {exc}") from None
    return PlantCase(p, model, experiments(model))


def prepare(batch: Sequence[BatchPlant], progress: bool = False,
            executor: Executor | None = None) -> list[PlantCase]:
    """Each plant's identified model and experiments, on the executor's workers when
    there are some: the fits are independent, the same computation wherever it runs
    (so the same bits), and the workers have nothing else to do before the campaigns,
    which need the models."""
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


def run_benchmark(batch_name: str, batch: Sequence[BatchPlant],
                  settings: BenchmarkSettings | None = None,
                  executor: int | Executor | None = None, *, store: Store | None = None,
                  progress: bool = False) -> BenchmarkResult:
    """The benchmark (module docstring). The tuning campaigns run on ``executor``
    while this process computes and measures the rules."""
    settings = settings or BenchmarkSettings()
    start = time.perf_counter()
    cases = prepare(batch, progress, executor if isinstance(executor, Executor) else None)
    campaigns = [optimal_campaigns(c.plant, c.model, c.experiments, settings.ms_levels,
                                   settings.structures, settings.optimal) for c in cases]
    flat = [c for per_plant in campaigns for c in per_plant]
    executions = run_campaigns(flat, executor, store=store, progress=progress)
    entries: list[Entry] = []
    computed = from_store = 0
    try:
        # the first next() submits every campaign and returns with the first plant's
        # first one: the rules are then computed here while the workers tune
        pending = [next(executions)] if flat else []
        rules: list[list[Entry]] = []
        with one_blas_thread():
            for case in tqdm(cases, desc="rules", unit="plant", disable=not progress,
                             dynamic_ncols=True):
                rules.append(rule_entries(case, settings))
        for case, per_plant, own in zip(cases, campaigns, rules, strict=True):
            records = []
            for _ in per_plant:
                execution = pending.pop() if pending else next(executions)
                records.append(execution.records)
                computed += execution.computed
                from_store += execution.skipped
            with one_blas_thread():
                entries += own + optimal_entries(case, settings, per_plant, records)
    finally:
        executions.close()
    result = BenchmarkResult(batch_name, settings, cases, entries)
    runs = sum(len(c.runs()) for c in flat)
    seconds = time.perf_counter() - start
    result.info = {"seconds": seconds, "runs": runs, "computed": computed,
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
