"""Run a study: its campaign through the one pipeline, then the rows its report needs.

A study is a campaign plus its report: the runs go through
``deadtime.campaign.execute`` (any executor, optionally a store, so a study can
resume and run on a cluster); then, in this process, the classical baselines,
the paper's gains re-simulated, and the robustness and margins of every cell's
best controller.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Mapping
from concurrent.futures import Executor

import numpy as np

from deadtime.analysis import loop_robustness
from deadtime.blas import one_blas_thread
from deadtime.campaign.executor import run_campaigns
from deadtime.campaign.runs import Cell
from deadtime.campaign.spec import Campaign
from deadtime.campaign.store import Store
from deadtime.cost.loop import Loop
from deadtime.delay import SineDelay
from deadtime.plant.model import Plant
from deadtime.simulate.response import Response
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


def evaluate(result: StudyResult, plant: Plant, structure: Structure,
             gains: Mapping[str, float]) -> ObjectiveCosts:
    """One controller in the study's scenario: its metrics and F under each objective."""
    run = Loop(plant, structure, gains, result.scenario).evaluate()
    return ObjectiveCosts({name: run.cost(result.objective(name)) for name in result.objectives},
                      run.metrics)


def reference_loops(campaign: Campaign) -> list[tuple[Plant, Structure]]:
    """The loops this process simulates itself after the runs, a controller at a time
    (the classical baselines' PID, the compensator rules' loops on each plant's FOPDT
    model), for the compile phase before the runs."""
    loops: list[tuple[Plant, Structure]] = [(e.value, PID()) for e in campaign.plants]
    if campaign.report.compensator_ms:
        loops += [(e.value, design.structure) for e in campaign.plants
                  for _, design in compensator_rules(e.value) if not isinstance(design, str)]
    return loops


def classical_baselines(result: StudyResult) -> list[ReferenceController]:
    """SIMC and AMIGO PI/PID (half-rule fits) in the same scenario, stand-alone loops."""
    rows: list[ReferenceController] = []
    for entry in result.campaign.plants:
        try:
            fo, so = half_rule_fopdt(entry.value), half_rule_sopdt(entry.value)
        except ValueError as exc:
            rows.append(ReferenceController(entry.label, "half rule", error=str(exc)))
            continue
        for rule, gains in (("SIMC PI", simc_pi(fo)), ("SIMC PID", simc_pid(so)),
                            ("AMIGO PI", amigo_pi(fo)), ("AMIGO PID", amigo_pid(fo))):
            structure = PID(fixed={"Kd": 0.0}) if gains["Kd"] == 0.0 else PID()
            rows.append(ReferenceController(entry.label, rule, "pid (filtered, N = 100)", gains,
                                    evaluate(result, entry.value, structure, gains)))
    return rows


def resimulate_paper_gains(result: StudyResult) -> list[ReferenceController]:
    """The paper's Tables 2/4/6 gains in the stand-alone loop and in a Smith predictor."""
    rows = []
    for entry in result.campaign.plants:
        name = paper_plant_name(entry.value)
        for optimizer in ("fpa", "hbo"):
            gains = PAPER_GAINS.get((name or "", optimizer))
            if gains is None:
                continue
            for key in ("pipd", "sp-pipd"):
                structure = make_structure(key, derivative=result.campaign.derivative)
                rows.append(ReferenceController(entry.label, optimizer, key, gains,
                                          evaluate(result, entry.value, structure, gains)))
    return rows


def robustness_rows(result: StudyResult) -> list[RobustnessRow]:
    """F and stability of each cell's best controller when the plant delay is θ(1 + δ),
    and under a sine-varying delay θ(1 + a·sin(2πt/P)); the model keeps θ."""
    settings = result.campaign.report
    rows = []
    for cell in result.cells():
        best = result.best_run(cell)
        assert best is not None
        objective, plant_label, structure_label, _ = cell
        plant = result.campaign.plant(plant_label)
        sine = SineDelay(mean=plant.delay, amplitude=settings.sine_amplitude * plant.delay,
                         period=settings.sine_period)
        points = sweep(plant, result.campaign.structure(structure_label), best.gains,
                       scenario=result.scenario, objective=result.objective(objective),
                       deltas=settings.delay_deltas, profiles=(sine,))
        rows += [RobustnessRow(cell, p) for p in points]
    return rows


def margins_rows(result: StudyResult) -> list[MarginsRow]:
    """Margins (loop broken at the plant input) and the exact delay-stability interval of
    every cell's best controller."""
    rows = []
    for cell in result.cells():
        best = result.best_run(cell)
        assert best is not None
        rows.append(MarginsRow(cell, loop_robustness(
            result.campaign.plant(cell[1]), result.campaign.structure(cell[2]), best.gains,
            points=20_001)))
    return rows


#: the cells whose best runs the report's response figures draw: PI-PD against the MSP
#: for HBO and FPA, and the MSP's HBO against its FPA
DRAWN = (("pipd", "hbo"), ("pipd", "fpa"), ("msp-pipd", "hbo"), ("msp-pipd", "fpa"))


def best_responses(result: StudyResult) -> dict[Cell, Response]:
    """The response of every drawn cell's best run (``DRAWN``), in the study's scenario."""
    out: dict[Cell, Response] = {}
    for objective in result.objectives:
        for plant in result.plants:
            for structure, optimizer in DRAWN:
                cell = (objective, plant, structure, optimizer)
                run = result.best_run(cell)
                if run is None:
                    continue
                out[cell] = Loop(result.campaign.plant(plant),
                                 result.campaign.structure(structure), run.gains,
                                 result.scenario).evaluate().response
    return out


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
        with one_blas_thread():  # next to the workers, still running the trade-off
            result.baselines = classical_baselines(result)
            result.paper_gains = resimulate_paper_gains(result)
            result.robustness = robustness_rows(result)
            result.margins = margins_rows(result)
            result.responses = best_responses(result)
        if tradeoff is not None:
            extra = next(executions)
            result.tradeoff = tradeoff_points(tradeoff, extra.records)
            computed, from_store = computed + extra.computed, from_store + extra.skipped
        compensator_records = []
        for _ in compensators:
            extra = next(executions)
            compensator_records.append(list(extra.records))
            computed, from_store = computed + extra.computed, from_store + extra.skipped
        result.compensators = compensator_rows(campaign, compensators, compensator_records)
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
