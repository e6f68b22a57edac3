"""Campaigns: determinism across executors, kill and resume, failures, bad input."""

from __future__ import annotations

import hashlib
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deadtime.campaign import Store, StoreError, load_campaign, open_executor, run_campaign
from deadtime.cli import main

SPEC = """
[campaign]
name = "test"
root_seed = 11
seeds = 2
pop_size = 6
iterations = 3
plants = ["G1", "exp(-2s)/(s+1)^2"]
structures = ["pipd", "msp-pipd"]

[[campaign.optimizers]]
name = "hbo"

[[campaign.optimizers]]
name = "de"
mutation = [0.5, 1.0]

[[campaign.scenarios]]
name = "nominal"
t_final = 40.0

[[campaign.scenarios]]
name = "sine"
t_final = 40.0
plant_delay = "sine:mean=2,amplitude=0.2,period=20"

[campaign.objective]
w1 = 10.0
w2 = 1.0
"""


@pytest.fixture
def spec(tmp_path: Path) -> Path:
    path = tmp_path / "spec.toml"
    path.write_text(SPEC)
    return path


def stored(path: Path) -> dict[str, tuple[float, str]]:
    with Store(path) as store:
        return {r["run_id"]: (r["fun"], repr(r["gains"])) for r in store.rows()}


def run(spec: Path, store: Path, executor: str) -> dict[str, int]:
    with open_executor(executor) as ex, Store(store) as s:
        return run_campaign(load_campaign(spec), s, ex, progress=False)


def test_same_results_on_every_executor(spec: Path, tmp_path: Path) -> None:
    reference = tmp_path / "serial.sqlite"
    assert run(spec, reference, "serial")["done"] == 32
    expected = stored(reference)
    assert len(expected) == 32 and all(v[0] is not None for v in expected.values())
    executors = ["process:2"]
    try:
        import distributed  # noqa: F401

        executors.append("dask:local")
    except ImportError:  # pragma: no cover
        pass
    for executor in executors:
        path = tmp_path / f"{executor.replace(':', '_')}.sqlite"
        assert run(spec, path, executor)["done"] == 32
        assert stored(path) == expected, executor  # gains and costs bit-identical


def test_rerun_skips_what_is_stored(spec: Path, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    run(spec, path, "serial")
    again = run(spec, path, "serial")
    assert again == {"skipped": 32, "done": 0, "failed": 0}
    with Store(path) as s:
        assert s.count() == 32
        assert all(g["pending"] == 0 for g in s.status())


def test_kill_and_resume_loses_nothing_and_stores_each_run_once(spec: Path,
                                                                tmp_path: Path) -> None:
    slow = tmp_path / "slow.toml"
    slow.write_text(SPEC.replace("iterations = 3", "iterations = 25")
                    .replace("seeds = 2", "seeds = 3"))
    total = len(load_campaign(slow).runs)
    path = tmp_path / "killed.sqlite"
    cmd = [sys.executable, "-m", "deadtime.cli", "campaign", "run", str(slow), "--store",
           str(path), "--executor", "process:2"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            time.sleep(0.2)
            if path.exists():
                try:
                    done = sqlite3.connect(path).execute(
                        "SELECT COUNT(*) FROM results").fetchone()[0]
                except sqlite3.OperationalError:
                    continue
                if done >= 6:
                    break
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its workers, mid-way
    finally:
        proc.wait(timeout=30)
    partial = stored(path)
    done_before = sum(v[0] is not None for v in partial.values())
    assert 6 <= done_before < total, "the kill must come part-way"
    assert subprocess.run(cmd, check=False, capture_output=True).returncode == 0
    resumed = stored(path)
    with sqlite3.connect(path) as conn:
        ids = [r[0] for r in conn.execute("SELECT run_id FROM results")]
    assert len(ids) == len(set(ids)) == total
    uninterrupted = tmp_path / "whole.sqlite"
    run(slow, uninterrupted, "process:2")
    assert resumed == stored(uninterrupted)


def test_a_failing_run_is_recorded_and_the_campaign_goes_on(tmp_path: Path) -> None:
    spec = tmp_path / "f.toml"
    spec.write_text(SPEC.replace('plants = ["G1", "exp(-2s)/(s+1)^2"]',
                                 'plants = ["G1", "(s+2)/(s+1)"]'))
    path = tmp_path / "f.sqlite"
    counts = run(spec, path, "serial")
    assert counts["failed"] == 16 and counts["done"] == 16
    with Store(path) as s:
        failed = [r for r in s.rows() if r["status"] == "failed"]
    assert failed and "strictly proper" in failed[0]["error"]


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("content", [b"hello, not sqlite at all" * 100, "foreign"])
def test_corrupt_or_foreign_stores_are_refused_untouched(
    spec: Path, tmp_path: Path, content: bytes | str, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "x.sqlite"
    if content == "foreign":
        with sqlite3.connect(path) as conn:
            conn.execute("CREATE TABLE users (name TEXT)")
    else:
        path.write_bytes(content)  # type: ignore[arg-type]
    before = _digest(path)
    with pytest.raises(StoreError):
        Store(path)
    code = main(["campaign", "run", str(spec), "--store", str(path), "--executor", "serial"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "store" in err
    assert _digest(path) == before
    assert not Path(str(path) + "-wal").exists()


@pytest.mark.parametrize(
    ("edit", "fragment"),
    [
        (("seeds = 2", "sedes = 2"), "unknown key(s) in [campaign]: ['sedes']"),
        (('name = "hbo"', 'name = "hbx"'), "unknown optimizer 'hbx'"),
        (('name = "hbo"', 'name = "hbo"\npop = 3'), "unknown option(s) ['pop']"),
        (("t_final = 40.0", "t_final = nan"), "t_final must be finite"),
        (("t_final = 40.0", "t_final = 40.0\nwind = 3"), "unknown key(s) ['wind']"),
        (('"G1",', '"exp(-s/(s+1)",'), "campaign.plants[0]"),
        (("amplitude=0.2", "amplitude=3"), "amplitude (3) > mean (2)"),
        (("seeds = 2", "seeds = 2.5"), "campaign.seeds: must be an int"),
    ],
)
def test_spec_mistakes_name_the_key_and_touch_nothing(
    tmp_path: Path, edit: tuple[str, str], fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = tmp_path / "bad.toml"
    spec.write_text(SPEC.replace(*edit, 1))
    store = tmp_path / "never.sqlite"
    code = main(["campaign", "run", str(spec), "--store", str(store), "--executor", "serial"])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and err.count("\n") == 1
    assert not store.exists()


def test_unreachable_dask_scheduler_is_one_clear_error(
    spec: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    pytest.importorskip("distributed")
    store = tmp_path / "never.sqlite"
    code = main(["campaign", "run", str(spec), "--store", str(store), "--executor",
                 "dask:tcp://127.0.0.1:9"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler" in err
    assert not store.exists()


def test_status_export_and_report(spec: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "s.sqlite"
    run(spec, path, "serial")
    assert main(["campaign", "status", str(path)]) == 0
    out = capsys.readouterr().out
    assert "G1 | pipd | hbo | nominal" in out and out.strip().splitlines()[-1].split()[1:] == [
        "32", "0", "0"]
    csv_path = tmp_path / "runs.csv"
    assert main(["campaign", "export", str(path), "--csv", str(csv_path)]) == 0
    lines = csv_path.read_text().splitlines()
    assert len(lines) == 33 and lines[0].startswith("run_id,index,group,status,F")
    assert main(["campaign", "report", str(path), "--out", str(tmp_path / "rep")]) == 0
    assert "statistics.csv" in (tmp_path / "rep" / "report.html").read_text()


@pytest.mark.parametrize("name", ["../../etc/passwd", "a/b", ".hidden", "", "x" * 100, "a b"])
def test_campaign_names_cannot_be_paths(tmp_path: Path, name: str) -> None:
    from deadtime.campaign import campaign_from_mapping

    with pytest.raises(ValueError, match=r"campaign\.name"):
        campaign_from_mapping({"campaign": {"name": name, "plants": ["G1"],
                                            "structures": ["pipd"],
                                            "optimizers": [{"name": "random"}]}})


@pytest.mark.parametrize(
    ("table", "fragment"),
    [
        ({"plants": "G1"}, "campaign.plants"),
        ({"structures": ["pipd", 3]}, "unknown 3"),
        ({"optimizers": ["hbo"]}, "campaign.optimizers[0]"),
        ({"seeds": 10**9}, "campaign.seeds"),
        ({"root_seed": -1}, "campaign.root_seed"),
        ({"objective": {"w1": float("nan")}}, "weights must be finite"),
        ({"objective": {"w3": 1.0}}, "takes w1 and w2"),
        ({"scenarios": [{"dt": "fast"}]}, "dt must be a number"),
        ({"scenarios": [{"name": "a"}, {"name": "a"}]}, "names must differ"),
        ({"scenarios": [{"t_final": 1e300, "dt": 1e-300}]}, "exceeds the limit"),
    ],
)
def test_spec_values_of_the_wrong_type_or_size(table: dict, fragment: str) -> None:
    from deadtime.campaign import campaign_from_mapping

    base = {"plants": ["G1"], "structures": ["pipd"], "optimizers": [{"name": "random"}]}
    with pytest.raises(ValueError, match=pytest.importorskip("re").escape(fragment)):
        campaign_from_mapping({"campaign": base | table})
