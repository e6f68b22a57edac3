"""Compile the delay-analysis kernels in another process while this one works.

On a fresh machine numba compiles every kernel on first use: for ``deadtime tune``
about 19 s for the simulator's two specializations, then ~30 s more for the exact
delay-stability analysis it prints at the end (2 cores; benchmarks/README.md, "Cold
start"). The analysis kernels do not depend on the loop (their arguments are
arrays), so a second process can compile them into numba's disk cache while this
one compiles the simulator and tunes: on two cores the two compilations overlap,
and when this process reaches the analysis it loads them from the cache.

``python -m deadtime.warm`` does the compiling; ``warm_analysis_in_background()``
starts it, once per cache (a lock file beside the cache), only when the cache
lacks the analysis kernels. Compiled code is the same either way: results do not
change.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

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
    try:
        return any(not Path(f._cache._cache_file._index_path).exists()
                   for f in analysis_dispatchers())
    except (AttributeError, OSError):
        return False


def _lock_path() -> Path:
    cache = os.environ.get("NUMBA_CACHE_DIR") or str(Path(__file__).resolve().parent)
    tag = hashlib.sha1(cache.encode()).hexdigest()[:12]
    return Path(tempfile.gettempdir()) / f"deadtime-warm-{tag}.lock"


def warm_analysis_in_background() -> subprocess.Popen[bytes] | None:
    """Start ``python -m deadtime.warm`` when the analysis kernels are not cached yet and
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
    env = os.environ | {"DEADTIME_NO_WARM": "1", "DEADTIME_WARM_LOCK": str(lock)}
    _STARTED[:] = [w for w in _STARTED if w.poll() is None]
    try:
        warmer = subprocess.Popen([sys.executable, "-m", "deadtime.warm"], env=env,
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)
    except OSError:
        return None
    _STARTED.append(warmer)
    return warmer


def compile_analysis() -> None:
    """Run the exact delay analysis once on a small loop: every analysis kernel is
    compiled (or loaded) with the signatures the analysis uses."""
    from deadtime.analysis.delay_stability import delay_coverage, stability_interval
    from deadtime.analysis.kernel_tier import using
    from deadtime.plant.model import Plant
    from deadtime.structures import make_structure

    plant = Plant((1.0,), (2.0, 3.0, 1.0), 1.0)
    structure = make_structure("msp-pipd")
    gains = {"Kp1": 0.5, "Ki": 0.1, "Kd": 0.2, "Kp2": 0.1, "Kc1": 0.1, "Kc2": 0.1}
    with using("compiled"):
        stability_interval(plant, structure, gains)
        delay_coverage(plant, structure, structure.gains_from_mapping(gains), 0.8, 1.2)


if __name__ == "__main__":
    try:
        compile_analysis()
    finally:
        lock = os.environ.get("DEADTIME_WARM_LOCK")
        if lock:
            Path(lock).unlink(missing_ok=True)
