"""Other machines, emulated on this one: the environments the workload runs under.

A machine changes a result's bits through the kernels its libraries pick for its CPU:
OpenBLAS's (``OPENBLAS_CORETYPE`` forces another one), numpy's SIMD loops
(``NPY_DISABLE_CPU_FEATURES`` switches off every level above numpy's baseline) and the
machine code numba generates (``NUMBA_CPU_NAME=generic``: no instruction beyond
x86-64's baseline). Only kernels this CPU can execute are forced.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# OpenBLAS core types, oldest first, with the CPU feature each needs (numpy's names)
OPENBLAS_CORES = (("Prescott", None), ("Nehalem", None), ("Sandybridge", "AVX"),
                  ("Haswell", "AVX2"), ("Zen", "AVX2"), ("SkylakeX", "AVX512F"))


def cpu_features() -> dict[str, bool]:
    from numpy._core._multiarray_umath import __cpu_features__

    return dict(__cpu_features__)


def dispatch_levels() -> list[str]:
    """numpy's dispatch targets above its baseline that this CPU has (switched off
    together, numpy runs its baseline loops)."""
    from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__

    found = cpu_features()
    return [f for f in __cpu_dispatch__ if found.get(f) and f not in __cpu_baseline__]


def environments() -> dict[str, dict[str, str]]:
    """name → the variables that make this machine compute as another one would."""
    found = cpu_features()
    cores = [name for name, need in OPENBLAS_CORES if need is None or found.get(need)]
    envs = {f"openblas-{name.lower()}": {"OPENBLAS_CORETYPE": name} for name in cores}
    levels = dispatch_levels()
    if levels:
        envs["numpy-baseline"] = {"NPY_DISABLE_CPU_FEATURES": " ".join(levels),
                                  "OPENBLAS_CORETYPE": "Prescott"}
    envs["numba-generic"] = {"NUMBA_CPU_NAME": "generic"}
    return envs


def run_workload(env: dict[str, str], out: Path, timeout: float = 1200.0
                 ) -> subprocess.CompletedProcess[str]:
    """The workload in a fresh interpreter with ``env`` added to this one's."""
    full = {**os.environ, **env}
    return subprocess.run([sys.executable, "-m", "tests.machines.workload", str(out)],
                          cwd=ROOT, env=full, capture_output=True, text=True,
                          timeout=timeout, check=False)
