"""`deadtime reproduce --store`: a killed study resumes to the same report; any executor."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from deadtime.campaign import campaign_from_mapping
from deadtime.cli import main
from deadtime.study import paper_study_mapping
from tests.stored import stored_runs


def _spec(tmp_path: Path, **changes: Any) -> Path:
    mapping = paper_study_mapping(seeds=3)
    mapping["campaign"] |= {"name": "small", "pop_size": 8, "iterations": 12,
                            "plants": ["G1", "G2"], "structures": ["pipd", "msp-pipd"],
                            "optimizers": [{"name": "hbo"}, {"name": "pso"}]} | changes
    mapping["campaign"]["report"] |= {"tradeoff_widths": [0.0, 0.2], "tradeoff_seeds": 1}
    path = tmp_path / "small.toml"
    path.write_text(campaign_from_mapping(mapping).to_toml())
    return path


def _results(out: Path) -> dict[str, Any]:
    """results.json without what depends on the machine and the moment (timings)."""
    data = json.loads((out / "results.json").read_text())
    data.pop("info")
    for run in data["runs"]:
        run.pop("seconds")
    return data



def test_a_killed_study_resumes_to_the_same_results(tmp_path: Path) -> None:
    from deadtime.campaign import load_campaign
    from deadtime.study.compensators import compensator_campaigns
    from deadtime.study.tradeoff import study_tradeoff_campaign

    spec = _spec(tmp_path)
    # the study's runs (2 plants × 2 structures × 2 optimizers × 3 objectives × 3 seeds),
    # its trade-off's (2 plants × 2 structures × 2 widths × 1 seed) and the
    # compensators' (2 plants × 2 structures × free and Ms <= 1.6 × 1 seed), all stored;
    # the compensators' free MSP runs are the study's own tracking HBO runs of seed 0
    # (the same content and seed: the same run, stored once)
    study = load_campaign(spec)
    parts = [study, study_tradeoff_campaign(study), *compensator_campaigns(study)]
    total = len({run.run_id for part in parts if part for run in part.runs()})
    assert total == 2 * 2 * 2 * 3 * 3 + 2 * 2 * 2 + 2 * 2 * 2 * 1 - 2
    store = tmp_path / "study.sqlite"
    out = tmp_path / "resumed"
    cmd = [sys.executable, "-m", "deadtime.cli", "reproduce", "--config", str(spec), "--out",
           str(out), "--store", str(store), "--executor", "process:2"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        # only against a hang: on a fresh machine the first runs wait for their kernels
        # to compile, beside another test process doing the same
        deadline = time.monotonic() + 900
        while (time.monotonic() < deadline and stored_runs(store) < 4
               and proc.poll() is None):
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)  # the study and its workers, mid-way
    finally:
        proc.wait(timeout=30)
    before = stored_runs(store)
    assert 4 <= before < total, "the kill must come part-way"
    assert not (out / "results.json").exists()
    resumed = subprocess.run(cmd, check=False, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert stored_runs(store) == total
    info = json.loads((out / "results.json").read_text())["info"]
    assert info["from_store"] == before and info["computed"] == total - before
    whole = tmp_path / "whole"
    assert main(["reproduce", "--config", str(spec), "--out", str(whole), "--executor",
                 "process:2"]) == 0
    assert _results(out) == _results(whole)
    for table in ("table_cost", "table_gains", "verdicts", "robustness", "margins"):
        path = Path("tables") / f"{table}.csv"
        assert (out / path).read_text() == (whole / path).read_text(), table


# the campaign layer's test_same_results_on_every_executor checks the same in CI
@pytest.mark.slow
def test_serial_process_and_dask_give_the_same_study(tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    spec = _spec(tmp_path, seeds=2, iterations=3, objectives={"tracking": {"w1": 10.0,
                                                                           "w2": 1.0}})
    outcomes = {}
    for executor in ("serial", "process:2", "dask:local"):
        out = tmp_path / executor.replace(":", "_")
        assert main(["reproduce", "--config", str(spec), "--out", str(out), "--executor",
                     executor]) == 0
        runs = _results(out)["runs"]
        outcomes[executor] = [(r["run_id"], r["fun"], r["gains"]) for r in runs]
    assert len(outcomes["serial"]) == 16
    assert outcomes["process:2"] == outcomes["serial"]
    assert outcomes["dask:local"] == outcomes["serial"]
