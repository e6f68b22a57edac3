"""A small benchmark end to end: every controller's Ms recomputed independently, the
tuned costs are what is measured, the report's files, and a benchmark killed part-way
and resumed gives the same results.json."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from deadtime.benchmark.batches import load_batch
from deadtime.benchmark.optimal import OptimalSettings
from deadtime.benchmark.run import BenchmarkResult, BenchmarkSettings, run_benchmark
from deadtime.report.benchmark import write_benchmark_report
from deadtime.tuning.local import FAR
from tests.stored import stored_runs

from .reference import reference_ms

BATCH = """
[[plant]]
label = "SOPDT"
plant = "exp(-1s)/((2s+1)(0.5s+1))"
family = "lag"
[[plant]]
label = "integrating"
plant = "exp(-0.5s)/(s(0.5s+1))"
family = "integrating"
"""
SETTINGS = BenchmarkSettings(ms_levels=(1.6,), methods=("simc-pi", "fsp", "ppi"),
                             structures=("PI", "PI-PD", "MSP-PI-PD", "FSP-PI"),
                             optimal=OptimalSettings(pop_size=8, iterations=6, seeds=2))
CLI = ["--ms", "1.6", "--methods", "simc-pi,fsp,ppi", "--structures",
       "PI,PI-PD,MSP-PI-PD,FSP-PI", "--pop", "8", "--iterations", "6", "--seeds", "2"]
RUNS = 2 * (4 * 2 + 2)  # plants × (structures × seeds + the free MSP's seeds)


@pytest.fixture(scope="module")
def batch_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("batch") / "small.toml"
    path.write_text(BATCH)
    return path


@pytest.fixture(scope="module")
def serial(batch_file: Path, tmp_path_factory: pytest.TempPathFactory
           ) -> tuple[BenchmarkResult, Path]:
    result = run_benchmark(str(batch_file), load_batch(str(batch_file)), SETTINGS, None)
    out = tmp_path_factory.mktemp("serial")
    write_benchmark_report(result, out)
    return result, out


def test_every_controller_s_ms_is_recomputed_and_keeps_its_bound(serial) -> None:
    result, _ = serial
    plants = {c.plant.label: c.plant.plant for c in result.cases}
    checked = 0
    for e in result.entries:
        if e.criteria is None or not e.criteria.stable:
            continue
        structure = _structure(result, e)
        ms = reference_ms(plants[e.plant], structure, dict(e.gains))
        assert e.criteria.ms == pytest.approx(ms, abs=1e-3), (e.plant, e.method)
        if e.ms_target is not None:
            assert ms <= e.ms_target + 1e-3, (e.plant, e.method)
        checked += 1
    assert checked >= 16  # of 20 (no PPI on an integrating plant; a seed may find none)


def _structure(result: BenchmarkResult, entry):
    """The entry's structure rebuilt from the methods and campaigns (what was measured)."""
    from deadtime.benchmark.methods import RULES, detuned, published
    from deadtime.benchmark.optimal import optimal_campaigns

    case = next(c for c in result.cases if c.plant.label == entry.plant)
    if entry.kind == "optimal" or entry.method.startswith("MSP-PI-PD"):
        campaigns = optimal_campaigns(case.plant, case.model, case.experiments,
                                      SETTINGS.ms_levels, SETTINGS.structures, SETTINGS.optimal)
        label = "MSP-PI-PD" if entry.method.startswith("MSP-PI-PD") else entry.method
        return campaigns[0].structure(label)
    key = next(k for k, r in RULES.items() if r.name == entry.method)
    design = (published(case.plant.plant, case.model, key) if entry.ms_target is None
              else detuned(case.plant.plant, case.model, key, entry.ms_target))
    assert dict(design.gains) == dict(entry.gains)
    return design.structure


def test_a_tuned_controller_s_cost_is_its_measured_load_iae(serial) -> None:
    result, _ = serial
    tuned = [e for e in result.entries if e.seed_costs and e.criteria is not None
             and "(set-point" not in e.method]
    assert tuned
    for e in tuned:
        # an Ms bound implies a loop stable at θ0; without one (the paper's free MSP) a
        # search on a finite horizon may pick a slowly growing loop, measured as unstable
        assert e.criteria.stable or e.ms_target is None, (e.plant, e.method)
        if not e.criteria.stable:
            assert math.isnan(e.criteria.load_iae) and math.isinf(e.load_iae)
            continue
        best = min((c for c in e.seed_costs if math.isfinite(c)), default=math.inf)
        if e.certificate is None:  # the paper's free MSP: the best seed, as published
            assert e.criteria.load_iae == pytest.approx(best, rel=1e-9), (e.plant, e.method)
            continue
        # the local stage's optimum is what is measured, and never worse than a seed
        assert e.criteria.load_iae == pytest.approx(e.certificate["fun"], rel=1e-9)
        assert e.certificate["fun"] <= best, (e.plant, e.method)


def test_every_optimum_is_certified_and_no_box_bound_decides_it(serial) -> None:
    """Every optimal controller carries a certificate that holds, and none has a gain on
    its global search box's upper bound (the local stage keeps only the structural
    lower bound 0)."""
    result, _ = serial
    optimal = [e for e in result.entries if e.kind == "optimal" and e.criteria is not None]
    assert len(optimal) >= 6  # 4 structures × 2 plants, no SP on the integrating one
    for e in optimal:
        c = e.certificate
        assert c is not None and c["certified"], (e.plant, e.method, c)
        assert c["decrease"] <= 1e-4 and c["ms"] <= e.ms_target + 1e-9
        assert c["active"] == (e.ms_target - c["ms"] <= 1e-3)
        structure = _structure(result, e)
        for name, (low, high) in zip(structure.free_names, structure.bounds, strict=True):
            assert e.gains[name] != pytest.approx(high, rel=1e-6), (e.plant, e.method, name)
            # nor the local stage's own far cap
            assert e.gains[name] < (1 - 1e-6) * FAR * (high - low), (e.plant, e.method, name)


def test_a_structure_never_loses_to_one_it_contains(serial) -> None:
    """PI-PD contains PI (Kd = Kp2 = 0): its optimum at the same Ms is never worse."""
    from deadtime.benchmark.certify import violations

    result, _ = serial
    for case in result.cases:
        costs = {e.method: e.load_iae for e in result.at(1.6) if e.plant == case.plant.label
                 and e.kind == "optimal"}
        assert math.isfinite(costs["PI"]), case.plant.label
        assert costs["PI-PD"] <= costs["PI"] * (1 + 1e-9), case.plant.label
        assert violations(costs) == []


def test_models_identified_on_workers_are_those_identified_here(batch_file) -> None:
    # prepare() fits the models on the executor's workers: the same bits as in this
    # process, and a plant that cannot be fitted is a failed case with its reason
    import pickle
    from concurrent.futures import ProcessPoolExecutor

    from deadtime.benchmark.batches import BatchPlant
    from deadtime.benchmark.run import prepare
    from deadtime.plant import parse_plant

    batch = load_batch(str(batch_file))
    here = prepare(batch)
    with ProcessPoolExecutor(2) as pool:
        there = prepare(batch, executor=pool)
        # to the bit (pickles; a file's plants have parameter NaN, which == refuses)
        assert [(c.plant.label, pickle.dumps((c.model, c.experiments))) for c in there] == [
            (c.plant.label, pickle.dumps((c.model, c.experiments))) for c in here]
        bad = BatchPlant("x", "unstable", parse_plant("exp(-1s)/(s-1)"))
        *_, failed = prepare([*batch, bad], executor=pool)
        assert failed.model is None and failed.failure.startswith("unstable: ")


def test_the_combined_objective_is_a_set_point_step_then_a_load_step(batch_file) -> None:
    # the combined objective scores a set-point step and, once settled, a load step: the
    # cost of a known controller (SIMC's PI detuned to Ms 1.6 — no search, so no accident
    # of a trajectory on this machine decides it) is the sum of the two experiments' IAE,
    # each measured apart, up to the tails
    from deadtime.benchmark.criteria import measure
    from deadtime.benchmark.methods import detuned
    from deadtime.benchmark.optimal import optimal_campaigns
    from deadtime.benchmark.run import prepare
    from deadtime.cost.objective import BatchCost

    [case] = prepare(load_batch(str(batch_file))[:1])
    optimal = OptimalSettings(pop_size=8, iterations=6, seeds=1, objectives=("combined",))
    [campaign] = optimal_campaigns(case.plant, case.model, case.experiments, (1.6,), ("PI",),
                                   optimal)
    [run] = campaign.runs()
    horizon = case.experiments.load.t_final
    assert (run.scenario.reference, run.scenario.reference_time) == (1.0, 0.0)
    assert (run.scenario.disturbance, run.scenario.disturbance_time) == (1.0, horizon)
    design = detuned(case.plant.plant, case.model, "simc-pi", 1.6)
    gains = {"Kp": design.gains["Kp"], "Ki": design.gains["Ki"], "Kd": 0.0}
    c = measure(case.plant.plant, run.structure, gains, case.experiments)
    assert c.works and c.ms == pytest.approx(1.6, abs=2e-3)
    cost = BatchCost(run.plant, run.structure, run.scenario, run.objective)
    x = run.structure.free_from_mapping(gains)
    assert cost(x)[0] == pytest.approx(c.setpoint_iae + c.load_iae, rel=2e-3)
    # end to end, the benchmark names the objective; its tiny search's controller is
    # measured on the same two experiments whether or not it found one that works
    settings = BenchmarkSettings(ms_levels=(1.6,), methods=(), structures=("PI",),
                                 optimal=optimal)
    result = run_benchmark("one", load_batch(str(batch_file))[:1], settings, None)
    [entry] = [e for e in result.entries if e.kind == "optimal"]
    assert entry.method == "PI (set-point + load IAE)"
    tuned = entry.criteria
    if tuned is not None and tuned.works:
        assert entry.certificate["fun"] == pytest.approx(
            tuned.setpoint_iae + tuned.load_iae, rel=2e-3)
    else:
        assert math.isinf(entry.load_iae)


def test_a_fit_without_delay_or_a_plant_without_a_fit_does_not_stop_the_batch(tmp_path):
    """A lag-dominant plant with a lead whose FOPDT fit has no delay (L floored to
    10⁻³·T): its experiments still last many times its true delay; an unstable plant
    cannot be identified: every method fails on it, with the reason; the others are
    benchmarked and the report is written."""
    from deadtime.benchmark.batches import BatchPlant
    from deadtime.plant import parse_plant

    batch = [BatchPlant("user", "lead", parse_plant("exp(-0.3s)*(8s+1)/((10s+1)(0.5s+1))")),
             BatchPlant("user", "unstable", parse_plant("exp(-1s)/(s-1)"))]
    settings = BenchmarkSettings(ms_levels=(1.6,), methods=("simc-pi",), structures=("PI",),
                                 optimal=OptimalSettings(pop_size=4, iterations=2, seeds=1))
    result = run_benchmark("user", batch, settings, None)
    lead, unstable = result.cases
    assert lead.model is not None and lead.model.delay < 0.01
    assert lead.experiments.load.t_final >= 10 * 0.3
    assert unstable.model is None and "unstable" in unstable.failure
    rows = {(e.plant, e.method, e.ms_target) for e in result.entries}
    for plant in ("lead", "unstable"):
        assert {(plant, "SIMC PI", None), (plant, "SIMC PI", 1.6), (plant, "PI", 1.6)} <= rows
    assert all(e.criteria is None and "unstable" in e.note for e in result.entries
               if e.plant == "unstable")
    assert math.isfinite(min(e.load_iae for e in result.entries if e.plant == "lead"))
    write_benchmark_report(result, tmp_path)
    assert (tmp_path / "report.html").stat().st_size > 100


def test_the_smith_predictor_is_not_tuned_on_an_integrating_plant(serial) -> None:
    result, _ = serial
    ppi = [e for e in result.entries if e.plant == "integrating" and e.method == "PPI"]
    assert ppi and ppi[0].structure is None and math.isinf(ppi[0].load_iae)


def test_the_report_s_files(serial) -> None:
    _, out = serial
    for name in ("report.html", "results.json", "tables/headline.csv",
                 "tables/controllers.csv", "figures/profiles.png", "figures/winners.png",
                 "figures/robustness.png"):
        assert (out / name).stat().st_size > 100, name
    page = (out / "report.html").read_text()
    assert "MSP + PI-PD beats the PI-PD" in page
    data = json.loads((out / "results.json").read_text())
    assert len(data["plants"]) == 2 and data["settings"]["ms_levels"] == [1.6]



def _without_info(out: Path) -> dict[str, Any]:
    data = json.loads((out / "results.json").read_text())
    data.pop("info")
    return data


@pytest.mark.slow
def test_a_killed_benchmark_resumes_to_the_same_results(serial, batch_file: Path,
                                                        tmp_path: Path) -> None:
    _, reference = serial
    store, out = tmp_path / "b.sqlite", tmp_path / "resumed"
    cmd = [sys.executable, "-m", "deadtime.cli", "benchmark", "--batch", str(batch_file),
           *CLI, "--store", str(store), "--executor", "process:2", "--out", str(out)]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        # only against a hang: on a fresh machine the first runs wait for their kernels
        # to compile, beside another test process doing the same
        deadline = time.monotonic() + 900
        while (time.monotonic() < deadline and stored_runs(store) < 3
               and proc.poll() is None):
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    before = stored_runs(store)
    assert 3 <= before < RUNS, "the kill must come part-way"
    assert not (out / "results.json").exists()
    resumed = subprocess.run([*cmd, "--force"], check=False, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert stored_runs(store) == RUNS
    info = json.loads((out / "results.json").read_text())["info"]
    assert info["from_store"] >= before and info["computed"] + info["from_store"] == RUNS
    assert _without_info(out) == _without_info(reference)


@pytest.mark.slow
def test_dask_gives_the_serial_results(serial, batch_file: Path, tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    _, reference = serial
    out = tmp_path / "dask"
    cmd = [sys.executable, "-m", "deadtime.cli", "benchmark", "--batch", str(batch_file),
           *CLI, "--executor", "dask:local", "--out", str(out)]
    done = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert _without_info(out) == _without_info(reference)


@pytest.mark.parametrize(("args", "fragment"), [
    (["--ms", "1.4,x"], "--ms"),
    (["--ms", "0.9"], "Ms target must be a number > 1"),
    (["--methods", "simc-pi,zn"], "--methods: unknown zn"),
    (["--structures", "PI,PIDD"], "--structures: unknown PIDD"),
    (["--batch", "nowhere.toml"], "neither a batch"),
    (["--seeds", "0"], "--seeds"),
    (["--pop", "1"], "--pop"),
    (["--objectives", "load,fast"], "--objectives: give one or more of load, combined"),
])
def test_mistakes_are_one_line_and_exit_2(args: list[str], fragment: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    from deadtime.cli import main

    out = tmp_path / "out"
    assert main(["benchmark", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and fragment in err[0], err
    assert not out.exists()
