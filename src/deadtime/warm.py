"""Compile kernels in another process while this one works.

On a fresh machine numba compiles every kernel on first use: for ``deadtime tune``
two simulator specializations (~9 s and ~6 s on 2 cores; benchmarks/README.md,
"Cold start"), and the exact delay analysis's ~40 kernels (~30 s), which ``tune``
runs interpreted meanwhile (``analysis.kernel_tier``). A second process compiles into
numba's disk cache what this one will need next — the simulator specializations it
is given, then the optimizers' move kernels (which a tuning interprets meanwhile,
``compile_cache.UntilCached``) and the analysis kernels, which do not depend on the
loop — so on two cores the compilations overlap, and this process loads them from
the cache when it gets there (and the next run loads everything).

``python -m deadtime.warm [JOBS]`` does the compiling (JOBS: a pickled list of
``simulate.batch.WarmJob``, removed once read); ``warm_in_background(jobs)``
starts it, once per cache (a lock file beside the cache), only when the cache lacks
the analysis kernels, i.e. on a fresh machine. Compiled code is the same either way:
results do not change.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from deadtime.compile_cache import WARMER_ENV, cache_index

LOCK_SECONDS = 600.0  # a warmer older than this is taken for dead
# The warmers this process started: held here so that a caller dropping its handle
# while the warmer runs does not make Popen warn (ResourceWarning), reaped when done.
_STARTED: list[subprocess.Popen[bytes]] = []


def analysis_dispatchers() -> list[Any]:
    from numba.core.registry import CPUDispatcher

    from deadtime.analysis import delay_kernels, polynomial_roots

    return [f for module in (delay_kernels, polynomial_roots) for f in vars(module).values()
            if isinstance(f, CPUDispatcher)]


def analysis_cache_is_cold() -> bool:
    """True when numba's disk cache has no index for some analysis kernel (False when
    this cannot be told: then nothing is started)."""
    indexes = [cache_index(f) for f in analysis_dispatchers()]
    if None in indexes:
        return False
    try:
        return any(not Path(str(index)).exists() for index in indexes)
    except OSError:
        return False


def _lock_path() -> Path:
    """The lock a running warmer holds for this cache (benchmarks/run.py waits on it by
    this name)."""
    cache = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).resolve().parent)
    tag = hashlib.sha1(cache.encode()).hexdigest()[:12]
    return Path(tempfile.gettempdir()) / f"deadtime-warm-{tag}.lock"


def _jobs_file(jobs: Sequence[Any]) -> list[str]:
    """The jobs pickled into a temporary file, as the warmer's argument ([]: no jobs,
    or jobs that do not pickle, which the process then compiles itself)."""
    if not jobs:
        return []
    handle, name = tempfile.mkstemp(prefix="deadtime-warm-", suffix=".pickle")
    try:
        with os.fdopen(handle, "wb") as file:
            pickle.dump(list(jobs), file)
    except (pickle.PicklingError, TypeError, AttributeError, OSError):
        Path(name).unlink(missing_ok=True)
        return []
    return [name]


def warm_in_background(jobs: Sequence[Any] = ()) -> subprocess.Popen[bytes] | None:
    """Start ``python -m deadtime.warm`` for ``jobs`` (``WarmJob``s, compiled in this
    order) and then the analysis kernels, when the cache lacks the analysis kernels and
    no other warmer for this cache is running; return it (None: nothing started)."""
    if os.environ.get("DEADTIME_NO_WARM") or not analysis_cache_is_cold():
        return None
    lock = _lock_path()
    try:
        if lock.exists() and time.time() - lock.stat().st_mtime < LOCK_SECONDS:
            return None
        lock.write_text(str(os.getpid()))
    except OSError:
        return None
    command = [sys.executable, "-m", "deadtime.warm", *_jobs_file(jobs)]
    # the warmer's lock in its environment: it removes it when done, and claims each
    # specialization it compiles (deadtime.compile_cache.compiling)
    env = os.environ | {"DEADTIME_NO_WARM": "1", WARMER_ENV: str(lock)}
    _STARTED[:] = [w for w in _STARTED if w.poll() is None]
    try:
        warmer = subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  start_new_session=True)
    except OSError:
        for name in [*command[3:], str(lock)]:
            Path(name).unlink(missing_ok=True)
        return None
    _STARTED.append(warmer)
    return warmer


def compile_analysis() -> None:
    """Run the exact delay analysis, the margins and Ms once on a small loop: every
    analysis kernel is compiled (or loaded) with the signatures the analysis uses."""
    from deadtime.analysis.delay_stability import delay_coverage, stability_interval
    from deadtime.analysis.kernel_tier import using
    from deadtime.analysis.margins import margins
    from deadtime.analysis.sensitivity import max_sensitivity
    from deadtime.plant.model import Plant
    from deadtime.structures import make_structure

    plant = Plant((1.0,), (2.0, 3.0, 1.0), 1.0)
    structure = make_structure("msp-pipd")
    gains = {"Kp1": 0.5, "Ki": 0.1, "Kd": 0.2, "Kp2": 0.1, "Kc1": 0.1, "Kc2": 0.1}
    with using("compiled"):
        stability_interval(plant, structure, gains)
        delay_coverage(plant, structure, structure.gains_from_mapping(gains), 0.8, 1.2)
    margins(plant, structure, gains, points=201)  # L and |S| in compiled loops
    max_sensitivity(plant, structure, structure.gains_from_mapping(gains))


def compile_optimizers() -> None:
    """Compile (or load) the optimizers' move kernels (``compile_cache.UntilCached``) with
    the signatures a tuning calls them with: a short run of each on a sphere."""
    import numpy as np

    from deadtime.optimize import FPA, HBO, fpa, hbo, minimize

    for module, optimizer in ((hbo, HBO()), (fpa, FPA())):
        module._move.use_compiled()  # a pool's worker has no warmer's environment
        minimize(lambda x: np.sum(np.square(x), axis=1), optimizer, bounds=[(-1.0, 1.0)] * 3,
                 seed=0, max_iter=2)


def _read_jobs(path: str) -> list[Any]:
    try:
        with open(path, "rb") as file:
            return list(pickle.load(file))
    finally:
        Path(path).unlink(missing_ok=True)


def main(argv: Sequence[str]) -> None:
    from deadtime.simulate.batch import warm_up

    try:
        for job in _read_jobs(argv[0]) if argv else ():
            try:
                warm_up(job)
            except Exception:  # the process that needs it compiles it then
                continue
        compile_optimizers()
        compile_analysis()
    finally:
        lock = os.environ.get(WARMER_ENV)
        if lock:
            Path(lock).unlink(missing_ok=True)


if __name__ == "__main__":
    main(sys.argv[1:])
