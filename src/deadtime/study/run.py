"""Run a study: its campaign through the one pipeline, then the rows its report needs.

A study is a campaign plus its report: the runs go through
``deadtime.campaign.execute`` (any executor, optionally a store, so a study can
resume and run on a cluster); then the rows derived from them — the classical
baselines, the paper's gains re-simulated, the robustness and margins of every
cell's best controller, the responses the report draws — as tasks on the same
executor (``derive_rows``): this process plans, collects and writes.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Mapping
from concurrent.futures import Executor, Future
from dataclasses import dataclass

import numpy as np

from deadtime.analysis import loop_robustness
from deadtime.blas import one_blas_thread
from deadtime.campaign.executor import on_executor, run_campaigns
from deadtime.campaign.record import RunRecord
from deadtime.campaign.runs import Cell
from deadtime.campaign.spec import Campaign, ReportSettings
from deadtime.campaign.store import Store
from deadtime.cost.loop import Loop
from deadtime.cost.objective import Objective
from deadtime.delay import SineDelay
from deadtime.plant.model import Plant
from deadtime.simulate.response import Response
from deadtime.simulate.scenario import Scenario
from deadtime.structures import PID, Structure, make_structure
from deadtime.study.compensators import (
    compensator_campaigns,
    compensator_rows,
    compensator_rules,
)
from deadtime.study.paper import PAPER_GAINS, paper_plant_name
from deadtime.study.result import (
    MarginsRow,
    ObjectiveCosts,
    ReferenceController,
    RobustnessRow,
    StudyResult,
)
from deadtime.study.robustness import sweep
from deadtime.study.tradeoff import study_tradeoff_campaign, tradeoff_points
from deadtime.study.verdicts import judge
from deadtime.tuning import amigo_pi, amigo_pid, half_rule_fopdt, half_rule_sopdt, simc_pi, simc_pid


def evaluate(scenario: Scenario, objectives: Mapping[str, Objective], plant: Plant,
             structure: Structure, gains: Mapping[str, float]) -> ObjectiveCosts:
    """One controller in the study's scenario: its metrics and F under each objective."""
    run = Loop(plant, structure, gains, scenario).evaluate()
    return ObjectiveCosts({name: run.cost(objective) for name, objective in objectives.items()},
                          run.metrics)


def reference_loops(campaign: Campaign) -> list[tuple[Plant, Structure]]:
    """The loops simulated a controller at a time after the runs (the classical
    baselines' PID, the compensator rules' loops on each plant's FOPDT model), for the
    compile phase before the runs."""
    loops: list[tuple[Plant, Structure]] = [(e.value, PID()) for e in campaign.plants]
    if campaign.report.compensator_ms:
        loops += [(e.value, design.structure) for e in campaign.plants
                  for _, design in compensator_rules(e.value) if not isinstance(design, str)]
    return loops


def classical_baselines(label: str, plant: Plant, scenario: Scenario,
                        objectives: Mapping[str, Objective]) -> list[ReferenceController]:
    """SIMC and AMIGO PI/PID (half-rule fits) of one plant in the study's scenario,
    stand-alone loops."""
    try:
        fo, so = half_rule_fopdt(plant), half_rule_sopdt(plant)
    except ValueError as exc:
        return [ReferenceController(label, "half rule", error=str(exc))]
    rows = []
    for rule, gains in (("SIMC PI", simc_pi(fo)), ("SIMC PID", simc_pid(so)),
                        ("AMIGO PI", amigo_pi(fo)), ("AMIGO PID", amigo_pid(fo))):
        structure = PID(fixed={"Kd": 0.0}) if gains["Kd"] == 0.0 else PID()
        rows.append(ReferenceController(label, rule, "pid (filtered, N = 100)", gains,
                                        evaluate(scenario, objectives, plant, structure, gains)))
    return rows


def paper_gains_rows(label: str, plant: Plant, derivative: str, scenario: Scenario,
                     objectives: Mapping[str, Objective]) -> list[ReferenceController]:
    """The paper's Tables 2/4/6 gains for one plant in the stand-alone loop and in a
    Smith predictor."""
    name = paper_plant_name(plant)
    rows = []
    for optimizer in ("fpa", "hbo"):
        gains = PAPER_GAINS.get((name or "", optimizer))
        if gains is None:
            continue
        for key in ("pipd", "sp-pipd"):
            structure = make_structure(key, derivative=derivative)
            rows.append(ReferenceController(label, optimizer, key, gains,
                                            evaluate(scenario, objectives, plant, structure,
                                                     gains)))
    return rows


def robustness_rows(cell: Cell, plant: Plant, structure: Structure,
                    gains: Mapping[str, float], scenario: Scenario, objective: Objective,
                    settings: ReportSettings) -> list[RobustnessRow]:
    """F and stability of a cell's best controller when the plant delay is θ(1 + δ),
    and under a sine-varying delay θ(1 + a·sin(2πt/P)); the model keeps θ."""
    sine = SineDelay(mean=plant.delay, amplitude=settings.sine_amplitude * plant.delay,
                     period=settings.sine_period)
    points = sweep(plant, structure, gains, scenario=scenario, objective=objective,
                   deltas=settings.delay_deltas, profiles=(sine,))
    return [RobustnessRow(cell, p) for p in points]


def margins_row(cell: Cell, plant: Plant, structure: Structure,
                gains: Mapping[str, float]) -> MarginsRow:
    """Margins (loop broken at the plant input) and the exact delay-stability interval of
    a cell's best controller."""
    return MarginsRow(cell, loop_robustness(plant, structure, gains, points=20_001))


def response_of(plant: Plant, structure: Structure, gains: Mapping[str, float],
                scenario: Scenario) -> Response:
    """A controller's response in the study's scenario (for the report's figures)."""
    return Loop(plant, structure, gains, scenario).evaluate().response


#: the cells whose best runs the report's response figures draw: PI-PD against the MSP
#: for HBO and FPA, and the MSP's HBO against its FPA
DRAWN = (("pipd", "hbo"), ("pipd", "fpa"), ("msp-pipd", "hbo"), ("msp-pipd", "fpa"))


@dataclass
class DerivedRows:
    """The rows a study derives from its runs, each a task on the executor: the
    classical baselines, the paper's gains, every cell's robustness and margins, the
    drawn cells' responses (``DRAWN``). ``collect`` fills them into the result."""

    baselines: list[Future[list[ReferenceController]]]
    paper_gains: list[Future[list[ReferenceController]]]
    robustness: list[Future[list[RobustnessRow]]]
    margins: list[Future[MarginsRow]]
    responses: dict[Cell, Future[Response]]

    def collect(self, result: StudyResult) -> None:
        result.baselines = [row for job in self.baselines for row in job.result()]
        result.paper_gains = [row for job in self.paper_gains for row in job.result()]
        result.robustness = [row for job in self.robustness for row in job.result()]
        result.margins = [job.result() for job in self.margins]
        result.responses = {cell: job.result() for cell, job in self.responses.items()}


def derive_rows(result: StudyResult, executor: int | Executor | None) -> DerivedRows:
    """Submit (or, without an Executor, compute here) every row the study derives from
    the records in ``result``: each task gets only its plant, loop, gains and settings."""
    campaign, scenario = result.campaign, result.scenario
    objectives = {name: result.objective(name) for name in result.objectives}
    plants = [(e.label, e.value) for e in campaign.plants]
    best = {cell: result.best_run(cell) for cell in result.cells()}
    drawn = [((objective, plant, structure, optimizer), run)
             for objective in result.objectives for plant in result.plants
             for structure, optimizer in DRAWN
             if (run := result.best_run((objective, plant, structure, optimizer))) is not None]
    return DerivedRows(
        baselines=[on_executor(executor, classical_baselines, label, plant, scenario,
                               objectives) for label, plant in plants],
        paper_gains=[on_executor(executor, paper_gains_rows, label, plant,
                                 campaign.derivative, scenario, objectives)
                     for label, plant in plants],
        robustness=[on_executor(executor, robustness_rows, cell, campaign.plant(cell[1]),
                                campaign.structure(cell[2]), _gains(run), scenario,
                                result.objective(cell[0]), campaign.report)
                    for cell, run in best.items()],
        margins=[on_executor(executor, margins_row, cell, campaign.plant(cell[1]),
                             campaign.structure(cell[2]), _gains(run))
                 for cell, run in best.items()],
        responses={cell: on_executor(executor, response_of, campaign.plant(cell[1]),
                                     campaign.structure(cell[2]), run.gains, scenario)
                   for cell, run in drawn})


def _gains(run: RunRecord | None) -> dict[str, float]:
    assert run is not None  # every cell has a best run (a study's cells all ran)
    return dict(run.gains)


def study_loops(campaign: Campaign) -> tuple[list[tuple[Plant, Structure]],
                                             list[tuple[Plant, Structure]]]:
    """The loops ``run_study`` tunes (its campaigns' runs) and those it simulates a
    controller at a time (the reference loops), for ``deadtime compile``."""
    tradeoff = study_tradeoff_campaign(campaign)
    campaigns = [campaign] + ([tradeoff] if tradeoff else []) + compensator_campaigns(campaign)
    return ([(run.plant, run.structure) for c in campaigns for run in c.runs()],
            reference_loops(campaign))


def run_study(campaign: Campaign, executor: int | Executor | None = None, *,
              store: Store | None = None, progress: bool | None = None) -> StudyResult:
    """Run every run of the study (reading back those ``store`` has), then its derived rows.

    Args:
        campaign: the study's spec (e.g. ``paper_study()``); it must have one scenario.
        executor: None (this process), worker processes (int; 0 = one per core), or
            any Executor (e.g. a Dask client's ``get_executor()``).
        store: a result store, which makes the study resumable; each finished run
            is stored at once.
        progress: show a progress bar (default: when stderr is a terminal).
    """
    start, cpu = time.perf_counter(), time.process_time()
    result = StudyResult(campaign, [])  # checks the spec is a study before anything runs
    tradeoff = study_tradeoff_campaign(campaign)
    compensators = compensator_campaigns(campaign)
    # the trade-off's and the compensators' runs keep the workers busy while this
    # process derives the rows of the study's own results
    executions = run_campaigns([campaign] + ([tradeoff] if tradeoff else []) + compensators,
                               executor, store=store, progress=progress,
                               own_loops=reference_loops(campaign))
    try:
        execution = next(executions)
        result.records = list(execution.records)
        computed, from_store = execution.computed, execution.skipped
        # the derived rows queue behind the trade-off's and the compensators' runs
        with one_blas_thread():  # when computed here: next to the workers
            derived = derive_rows(result, executor)
        if tradeoff is not None:
            extra = next(executions)
            result.tradeoff = tradeoff_points(tradeoff, extra.records)
            computed, from_store = computed + extra.computed, from_store + extra.skipped
        compensator_records = []
        for _ in compensators:
            extra = next(executions)
            compensator_records.append(list(extra.records))
            computed, from_store = computed + extra.computed, from_store + extra.skipped
        derived.collect(result)
        result.compensators = compensator_rows(campaign, compensators, compensator_records,
                                               executor)
        result.verdicts = judge(result)
    finally:
        executions.close()
    import numba
    import scipy

    result.info = {
        "seconds": time.perf_counter() - start, "main_cpu_seconds": time.process_time() - cpu,
        "runs": len(execution.records),
        "computed": computed, "from_store": from_store,
        "failed": len(result.failed), "infeasible": len(result.infeasible),
        "executor": type(executor).__name__ if isinstance(executor, Executor) else (
            "serial" if executor in (None, 1) else f"process:{executor}"),
        "python": platform.python_version(), "machine": platform.machine(),
        "processor": platform.processor() or platform.machine(), "numpy": np.__version__,
        "scipy": scipy.__version__, "numba": numba.__version__,
    }
    return result
