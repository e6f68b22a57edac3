"""A real Dask cluster on loopback: a ``dask scheduler`` and two ``dask worker``
processes (the entry points distributed ships), one of them killed with SIGKILL part
way through a benchmark; the batch completes, its results equal a serial run's, and
a second run on the same store computes nothing."""

from __future__ import annotations

import json
import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

pytest.importorskip("distributed")

BATCH = ('[[plant]]\nlabel = "lag"\nplant = "exp(-1s)/(4s+1)"\n'
         '[[plant]]\nlabel = "delay"\nplant = "exp(-3s)/((s+1)^2)"\n')
SETTINGS = ["--ms", "1.6", "--methods", "simc-pi", "--structures", "PI,PI-PD,MSP-PI-PD",
            "--seeds", "2", "--pop", "10", "--iterations", "15"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _dask(*args: str) -> subprocess.Popen[bytes]:
    """``dask scheduler`` or ``dask worker`` (``python -m`` of the same entry points)."""
    from deadtime.campaign.executor import dask_environment

    # as docs/campaigns.md, "On a cluster", starts them
    env = os.environ | {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"} | \
        dask_environment()
    return subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_" + args[0],
                             *args[1:]], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)


@pytest.fixture
def cluster() -> Iterator[tuple[str, list[subprocess.Popen[bytes]]]]:
    from distributed import Client

    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    scheduler = _dask("scheduler", "--host", "127.0.0.1", "--port", str(port),
                      "--dashboard-address", ":0")
    workers: list[subprocess.Popen[bytes]] = []
    try:
        time.sleep(1.0)
        workers = [_dask("worker", address, "--nthreads", "1", "--no-nanny",
                         "--no-dashboard") for _ in range(2)]
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in [*workers, scheduler]:
            p.kill()
            p.wait()


def _benchmark(out: Path, *extra: str) -> subprocess.Popen[str]:
    """The benchmark in a process of its own, its output to ``out``.log."""
    with open(f"{out}.log", "w") as log:  # the child keeps its own descriptor
        return subprocess.Popen([sys.executable, "-m", "deadtime.cli", "benchmark", "--batch",
                                 str(out.parent / "small.toml"), *SETTINGS, "--out", str(out),
                                 *extra], stdout=log, stderr=subprocess.STDOUT, text=True)


def _log(out: Path) -> str:
    return Path(f"{out}.log").read_text()


def _results(out: Path) -> dict[str, object]:
    data = json.loads((out / "results.json").read_text())
    data.pop("info")
    return data


def _stored(store: Path) -> int:
    if not store.exists():
        return 0
    try:
        with sqlite3.connect(store, timeout=1.0) as db:
            return int(db.execute("SELECT COUNT(*) FROM results").fetchone()[0])
    except sqlite3.OperationalError:  # not created yet
        return 0


@pytest.mark.slow
@pytest.mark.ci_sample
def test_a_killed_worker_loses_nothing_and_a_rerun_computes_nothing(
        tmp_path: Path, cluster: tuple[str, list[subprocess.Popen[bytes]]]) -> None:
    address, workers = cluster
    (tmp_path / "small.toml").write_text(BATCH)
    serial = _benchmark(tmp_path / "serial", "--executor", "serial")
    assert serial.wait(timeout=900) == 0, _log(tmp_path / "serial")
    store = tmp_path / "runs.sqlite"
    run = _benchmark(tmp_path / "dask", "--executor", f"dask:{address}", "--store",
                     str(store))
    deadline = time.monotonic() + 600
    while _stored(store) < 3 and time.monotonic() < deadline and run.poll() is None:
        time.sleep(0.2)
    assert run.poll() is None, "the benchmark finished before a worker could be killed"
    killed_at = _stored(store)
    os.kill(workers[0].pid, signal.SIGKILL)
    assert run.wait(timeout=900) == 0, _log(tmp_path / "dask")
    print(f"worker killed with {killed_at} runs stored; {_log(tmp_path / 'dask').splitlines()[-3]}")
    assert workers[0].wait(timeout=10) == -signal.SIGKILL
    assert _results(tmp_path / "dask") == _results(tmp_path / "serial")
    again = _benchmark(tmp_path / "again", "--executor", f"dask:{address}", "--store",
                       str(store))
    assert again.wait(timeout=600) == 0
    out = _log(tmp_path / "again")
    assert "(0 tuning runs computed," in out, out
    assert _results(tmp_path / "again") == _results(tmp_path / "serial")
