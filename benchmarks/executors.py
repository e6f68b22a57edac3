"""The benchmark and the study on each executor, one after the other in one run:
wall time, runs per second, the ratio to ``process:2``, and the serial share (the main
process's CPU seconds over the machine's, from /proc/stat: keep the machine quiet).

    python benchmarks/executors.py [--workload benchmark|reproduce|both]
                                   [--executors process:2,dask:local,dask:tcp]

``dask:tcp`` starts a ``dask scheduler`` and two ``dask worker`` processes on loopback
(as docs/campaigns.md, "On a cluster", starts them) and stops them afterwards. Each
workload runs from an empty store with the kernels compiled (run it once before to
fill numba's cache).
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from deadtime.campaign.executor import dask_environment

ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"} | dask_environment()


def _busy() -> float:
    """CPU seconds the machine has spent busy since boot (every process)."""
    fields = open("/proc/stat").readline().split()[1:]
    user, nice, system, _idle, _iowait, irq, softirq, steal = map(int, fields[:8])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def _cluster() -> tuple[str, list[subprocess.Popen[bytes]]]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = os.environ | ENV
    address = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", str(port),
                               "--dashboard-address", ":0"], env=env,
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    time.sleep(1.0)
    procs += [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                "--nthreads", "1", "--no-dashboard"], env=env,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
              for _ in range(2)]
    from distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=120)
    return address, procs


def _run(workload: str, executor: str, folder: Path) -> dict[str, float]:
    out = folder / f"{workload}-{executor.replace(':', '-').replace('/', '')}"
    command = [sys.executable, "-m", "deadtime.cli", workload, "--out", str(out),
               "--executor", executor]
    busy, start = _busy(), time.perf_counter()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall, cpu = time.perf_counter() - start, _busy() - busy
    info = json.loads((out / "results.json").read_text())["info"]
    return {"wall": wall, "seconds": info["seconds"], "computed": info["computed"],
            "runs_per_second": info["computed"] / info["seconds"], "machine_cpu": cpu,
            "main_cpu": info["main_cpu_seconds"],
            "serial_share": info["main_cpu_seconds"] / cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workload", default="both", choices=("benchmark", "reproduce", "both"))
    parser.add_argument("--executors", default="process:2,dask:local,dask:tcp")
    args = parser.parse_args()
    workloads = ["benchmark", "reproduce"] if args.workload == "both" else [args.workload]
    kinds = args.executors.split(",")
    with tempfile.TemporaryDirectory() as tmp:
        for workload in workloads:
            rows = {}
            for kind in kinds:
                procs: list[subprocess.Popen[bytes]] = []
                try:
                    executor = kind
                    if kind == "dask:tcp":
                        address, procs = _cluster()
                        executor = f"dask:{address}"
                    rows[kind] = _run(workload, executor, Path(tmp))
                finally:
                    for p in procs:
                        p.kill()
                        p.wait()
                r = rows[kind]
                base = rows.get(kinds[0], r)
                print(f"{workload:9s} {kind:10s} wall {r['wall']:7.1f} s, {r['computed']:4d} "
                      f"runs in {r['seconds']:7.1f} s = {r['runs_per_second']:5.2f} runs/s "
                      f"({r['runs_per_second'] / base['runs_per_second']:.3f}× {kinds[0]}); "
                      f"serial share {r['serial_share']:.3f} ({r['main_cpu']:.1f} of "
                      f"{r['machine_cpu']:.1f} CPU s)", flush=True)


if __name__ == "__main__":
    main()
