"""Every structure tuned on the user's model at each Ms target, as the benchmark
tunes it: the model is the benchmark's plant (its FOPDT read for the rules' scales,
the predictors' model and the FSP's filter), the global search's seeds refined to a
certified optimum, nesting kept (``deadtime.benchmark.certify``)."""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import Executor, Future
from dataclasses import dataclass

from deadtime.analysis.delay_stability import stability_interval
from deadtime.benchmark.batches import BatchPlant
from deadtime.benchmark.certify import CONTAINS, Cell, Certified, certify_cells
from deadtime.benchmark.criteria import Criteria, measure
from deadtime.benchmark.models import Experiments, PlantModel, experiments, identify_model
from deadtime.benchmark.optimal import OptimalSettings, ms_label, optimal_campaigns, unusable
from deadtime.benchmark.run import certification_cells
from deadtime.blas import one_blas_thread
from deadtime.campaign import run_campaigns
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure


@dataclass(frozen=True)
class Tuned:
    """One structure's certified optimum at one Ms target on the model (``structure``
    None: none, ``note`` says why).

    Attributes:
        label: "PI", "MSP-PI-PD", … (``benchmark.optimal.STRUCTURES``).
        ms_target: the bound it was tuned at.
        structure: the structure as tuned (its model, its derivative filter).
        gains: every gain.
        criteria: measured on the model (``benchmark.criteria``).
        interval: the exact delay-stability interval on the model, seconds.
        certificate: the local stage's certificate (``tuning.local``) as a mapping.
    """

    label: str
    ms_target: float
    structure: Structure | None
    gains: dict[str, float]
    criteria: Criteria | None
    interval: tuple[float, float] | None
    certificate: dict[str, object] | None
    note: str = ""


@dataclass(frozen=True)
class ModelCase:
    """The model as the benchmark's plant: its FOPDT reading and its experiments."""

    plant: Plant
    model: PlantModel
    experiments: Experiments


def model_case(plant: Plant) -> ModelCase:
    """``plant`` (the user's model) read as the benchmark reads a plant."""
    model = identify_model(plant)
    return ModelCase(plant, model, experiments(model, plant.delay))


def tune_structures(case: ModelCase, labels: Sequence[str], ms_levels: Sequence[float],
                    objective: str, settings: OptimalSettings,
                    executor: int | Executor | None = None, progress: bool = False
                    ) -> list[Tuned]:
    """Every structure of ``labels`` at every Ms of ``ms_levels``, tuned for
    ``objective`` ("load" or "combined"), in the order labels × levels."""
    usable = [lb for lb in labels if unusable(lb, case.model) is None]
    settings = OptimalSettings(settings.optimizer, settings.pop_size, settings.iterations,
                               settings.seeds, settings.root_seed, (objective,))
    batch = BatchPlant("design", "model", case.plant)
    campaigns = [c for c in optimal_campaigns(batch, case.model, case.experiments, ms_levels,
                                              usable, settings) if not c.name.endswith("-free")]
    executions = run_campaigns(campaigns, executor, progress=progress)
    try:
        records = [e.records for e in executions]
    finally:
        executions.close()
    runs = case.experiments
    cells = certification_cells(campaigns, records, (runs.load, runs.setpoint))
    with one_blas_thread():
        certified = _certified(case.plant, cells, executor)
        found = {(c.label, c.objective_label): (c.structure, r)
                 for c, r in zip(cells, certified, strict=True)}
        out = []
        for label in labels:
            for b in ms_levels:
                why = unusable(label, case.model)
                structure, result = found.get((label, ms_label(b)), (None, None))
                if why is None and (structure is None or result is None):
                    why = (f"no controller with Ms <= {b:g} that settles within the "
                           "experiment was found")
                if why is not None or structure is None or result is None:
                    out.append(Tuned(label, b, None, {}, None, None, None, why or ""))
                    continue
                gains = dict(result.gains)
                criteria = measure(case.plant, structure, gains, runs)
                out.append(Tuned(label, b, structure, gains, criteria,
                                 _interval(case.plant, structure, gains),
                                 result.certificate.to_dict() | {"fun": result.fun}))
    return out


def _root(label: str) -> str:
    while label in CONTAINS:
        label = CONTAINS[label]
    return label


def _certified(plant: Plant, cells: Sequence[Cell], executor: int | Executor | None
               ) -> list[Certified | None]:
    """``certify_cells`` on the cells, one task per Ms target and nesting chain (PI's,
    SP-PI's, FSP-PI's) on the executor's workers when it has some. A chain keeps its
    nesting starts; the starts the benchmark takes across chains and bounds (the
    stand-alone law's optimum, the tighter bound's) are left out here, for the
    chains' parallel run — the screened random starts are not."""
    groups: dict[tuple[str, str], list[int]] = {}
    for i, c in enumerate(cells):
        groups.setdefault((c.objective_label, _root(c.label)), []).append(i)
    out: list[Certified | None] = [None] * len(cells)
    jobs = []
    for rows in groups.values():
        part = [cells[i] for i in rows]
        jobs.append((rows, executor.submit(certify_cells, plant, part)
                     if isinstance(executor, Executor) else certify_cells(plant, part)))
    for rows, job in jobs:
        for i, r in zip(rows, job.result() if isinstance(job, Future) else job, strict=True):
            out[i] = r
    return out


def _interval(plant: Plant, structure: Structure, gains: dict[str, float]
              ) -> tuple[float, float] | None:
    try:
        interval = stability_interval(plant, structure, gains)
    except DeadtimeError:  # a neutral loop: no interval
        return None
    if not interval.nominal_stable:
        return None
    return float(interval.lo), float(interval.hi)


__all__ = ["ModelCase", "Tuned", "model_case", "tune_structures"]
