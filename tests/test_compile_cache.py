"""numba's disk cache: a second process started with the same cache directory compiles
nothing (every kernel it needs is loaded); a new kernel specialization compiles only
the step, not the kernel's cold helpers again; and `tune` starts the analysis warmer
only while the cache lacks the analysis kernels (src/deadtime/warm.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

# Two loop shapes (two kernel specializations), one candidate each; prints how many
# times each of deadtime's compiled functions was compiled.
COUNT = """
import collections, json
from numba.core import event
cm = event.install_recorder("numba:compile")
rec = cm.__enter__()
from deadtime import G1, G2, Scenario, make_structure
from deadtime.simulate.simulator import Simulator
g = {"Kp1": 0.6, "Ki": 0.1, "Kd": 1.0, "Kp2": 0.5, "Kc1": 0.1, "Kc2": 0.1}
for plant, name in ((G2, "msp-pipd"), (G1, "pipd")):
    s = make_structure(name)
    gains = s.gains_from_mapping({k: v for k, v in g.items() if k in s.gain_names})
    Simulator(plant, s, Scenario(t_final=5, dt=0.01)).run(s.expand(gains))
cm.__exit__(None, None, None)
ours = collections.Counter(ev.data["dispatcher"].py_func.__qualname__
                           for _, ev in rec.buffer if ev.is_start
                           and ev.data["dispatcher"].py_func.__module__.startswith("deadtime"))
print(json.dumps(ours))
"""


def _compiled(cache: Path) -> dict[str, int]:
    env = os.environ | {"NUMBA_CACHE_DIR": str(cache)}
    done = subprocess.run([sys.executable, "-c", COUNT], env=env, check=True,
                          capture_output=True, text=True)
    counts: dict[str, int] = json.loads(done.stdout.splitlines()[-1])
    return counts


@pytest.mark.slow
def test_a_second_process_with_the_same_cache_compiles_nothing(tmp_path: Path) -> None:
    first = _compiled(tmp_path)  # an empty cache: both specializations compiled ...
    assert first["_simulate"] == 2
    # ... and the kernel's cold helpers once for both: they are typed without the
    # specialization's compile-time constants (a literal argument would make numba
    # compile them again for every specialization)
    helpers = {"_start_block", "_finish_block", "_record_trace", "_abandon"}
    assert {name: first.get(name) for name in helpers} == dict.fromkeys(helpers, 1)
    assert _compiled(tmp_path) == {}  # the same cache: loaded, not compiled


def test_the_warmer_starts_only_for_a_cache_without_the_analysis(tmp_path: Path,
                                                                monkeypatch) -> None:
    from deadtime import warm

    monkeypatch.delenv("DEADTIME_NO_WARM", raising=False)
    monkeypatch.setattr(warm, "_STARTED", [])
    started = []
    monkeypatch.setattr(warm.subprocess, "Popen", lambda *a, **k: started.append(a) or 1)
    monkeypatch.setattr(warm, "_lock_path", lambda: tmp_path / "warm.lock")
    monkeypatch.setattr(warm, "analysis_cache_is_cold", lambda: False)
    assert warm.warm_in_background() is None and not started
    monkeypatch.setattr(warm, "analysis_cache_is_cold", lambda: True)
    assert warm.warm_in_background() == 1 and len(started) == 1
    # a warmer already running for this cache (its lock is fresh): no second one
    assert warm.warm_in_background() is None and len(started) == 1



def test_a_dropped_warmer_handle_does_not_warn(tmp_path: Path, monkeypatch) -> None:
    # `tune` drops the warmer's handle while it still compiles; under pytest's
    # warnings-as-errors a collected running Popen was a ResourceWarning (a failure
    # in a test that ran `tune` in-process on an empty cache)
    import gc
    import warnings
    import weakref

    from deadtime import warm

    monkeypatch.delenv("DEADTIME_NO_WARM", raising=False)
    monkeypatch.setattr(warm, "_STARTED", [], raising=False)
    monkeypatch.setattr(warm, "_lock_path", lambda: tmp_path / "warm.lock")
    monkeypatch.setattr(warm, "analysis_cache_is_cold", lambda: True)
    real, made, raised = subprocess.Popen, [], []

    def start(_cmd, **kw):  # type: ignore[no-untyped-def]
        proc = real([sys.executable, "-c", "import time; time.sleep(3)"], **kw)
        made.append(weakref.ref(proc))  # not a reference: the test must not hold it
        return proc

    monkeypatch.setattr(warm.subprocess, "Popen", start)
    monkeypatch.setattr(sys, "unraisablehook", raised.append)  # errors in destructors
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert warm.warm_in_background() is not None  # and dropped at once
        gc.collect()
    assert not raised
    warmer = made[0]()
    assert warmer is not None and warmer.poll() is None  # still running, still held
    warmer.wait(timeout=30)


# Two processes compile different specializations of one cached kernel at once; numba
# leaves a window between reading the kernel's index and writing it back, widened here.
RACE_KERNEL = """
from numba import njit

from deadtime.compile_cache import serialize_saves


@njit(cache=True)
def twice(x):
    return x * 2


serialize_saves(globals())
"""
RACER = """
import os, sys, time
import numba.core.caching as caching
save_index = caching.IndexDataCacheFile._save_index
def slow_save_index(self, overloads):
    time.sleep(1.5)
    save_index(self, overloads)
caching.IndexDataCacheFile._save_index = slow_save_index
import numpy as np
import race_kernel
time.sleep(max(0.0, float(sys.argv[2]) - time.time()))  # both compile at the same moment
race_kernel.twice(np.int64(3) if sys.argv[1] == "int" else 3.5)
"""
LOADER = """
import json
import numpy as np
from numba.core import event
recorder = event.install_recorder("numba:compile")
rec = recorder.__enter__()
import race_kernel
values = [race_kernel.twice(np.int64(3)), race_kernel.twice(3.5)]
recorder.__exit__(None, None, None)
print(json.dumps({"compiled": sum(ev.is_start for _, ev in rec.buffer),
                  "values": [int(values[0]), float(values[1])]}))
"""


def test_simultaneous_saves_of_two_specializations_keep_both(tmp_path: Path) -> None:
    import time

    (tmp_path / "race_kernel.py").write_text(RACE_KERNEL)
    env = os.environ | {"NUMBA_CACHE_DIR": str(tmp_path / "cache"),
                        "PYTHONPATH": str(tmp_path)}
    start = str(time.time() + 3.0)
    racers = [subprocess.Popen([sys.executable, "-c", RACER, kind, start], env=env)
              for kind in ("int", "float")]
    assert [racer.wait(timeout=120) for racer in racers] == [0, 0]
    done = subprocess.run([sys.executable, "-c", LOADER], env=env, check=True,
                          capture_output=True, text=True)
    # without the lock the index written last has one of the two (measured: 1 compiled)
    assert json.loads(done.stdout.splitlines()[-1]) == {"compiled": 0, "values": [6, 7.0]}


def test_a_warmer_claims_what_it_compiles_and_others_wait_for_it(tmp_path: Path,
                                                                 monkeypatch) -> None:
    import threading
    import time

    from deadtime import compile_cache
    from deadtime.simulate.kernel import _simulate

    monkeypatch.setattr(compile_cache.tempfile, "gettempdir", lambda: str(tmp_path))
    claim = compile_cache._claim_path(_simulate, "a signature")
    monkeypatch.setenv(compile_cache.WARMER_ENV, "lock")
    with compile_cache.compiling(_simulate, "a signature"):  # the warmer's side
        assert claim.read_text() == str(os.getpid())
    assert not claim.exists()

    monkeypatch.delenv(compile_cache.WARMER_ENV)
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        claim.write_text(str(sleeper.pid))  # a live warmer compiles it
        threading.Timer(0.4, claim.unlink).start()  # ... and saves it 0.4 s later
        start = time.monotonic()
        with compile_cache.compiling(_simulate, "a signature"):
            waited = time.monotonic() - start
        assert 0.35 <= waited < 5.0
        claim.write_text(str(sleeper.pid))  # a warmer that never finishes: bounded
        monkeypatch.setattr(compile_cache, "CLAIM_WAIT_SECONDS", 0.3)
        start = time.monotonic()
        with compile_cache.compiling(_simulate, "a signature"):
            assert 0.25 <= time.monotonic() - start < 5.0
    finally:
        sleeper.kill()
        sleeper.wait()
    start = time.monotonic()  # a dead warmer's claim: no wait
    with compile_cache.compiling(_simulate, "a signature"):
        assert time.monotonic() - start < 0.2
    assert claim.exists()  # left by the dead warmer, harmless


@pytest.fixture
def warmer_commands(tmp_path: Path, monkeypatch) -> list[list[str]]:
    """The commands the warmer would be started with, on a cold cache (none started)."""
    from deadtime import warm

    monkeypatch.delenv("DEADTIME_NO_WARM", raising=False)
    monkeypatch.setattr(warm, "_STARTED", [])
    commands: list[list[str]] = []
    monkeypatch.setattr(warm.subprocess, "Popen", lambda cmd, **k: commands.append(cmd) or 1)
    monkeypatch.setattr(warm, "_lock_path", lambda: tmp_path / "warm.lock")
    monkeypatch.setattr(warm, "analysis_cache_is_cold", lambda: True)
    return commands


def test_the_warmer_is_handed_the_jobs_in_a_file_it_removes(warmer_commands) -> None:
    from deadtime import G2, make_structure, warm
    from deadtime.simulate.batch import warm_jobs

    jobs = [job for job in warm_jobs([(G2, make_structure("msp-pipd"), None)])
            if job.candidates == 1]
    assert warm.warm_in_background(jobs) == 1
    (command,) = warmer_commands
    assert command[1:3] == ["-m", "deadtime.warm"]
    assert warm._read_jobs(command[3]) == jobs
    assert not Path(command[3]).exists()


def test_jobs_that_do_not_pickle_start_the_warmer_without_them(tmp_path: Path, monkeypatch,
                                                               warmer_commands) -> None:
    from deadtime import warm

    monkeypatch.setattr(warm.tempfile, "tempdir", str(tmp_path))
    assert warm.warm_in_background([lambda: None]) == 1  # a lambda does not pickle
    assert warmer_commands == [[sys.executable, "-m", "deadtime.warm"]]
    assert not list(tmp_path.glob("deadtime-warm-*.pickle"))  # nothing left behind


def test_every_cached_kernel_of_the_package_saves_under_the_lock() -> None:
    # each module with cached kernels calls serialize_saves(globals()); a new one that
    # forgot would race again
    import importlib
    import pkgutil

    import deadtime

    unserialized = []
    for info in pkgutil.walk_packages(deadtime.__path__, "deadtime."):
        if ".app" in info.name or info.name.endswith("__main__"):  # an extra's; a command
            continue
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            cache_file = getattr(getattr(value, "_cache", None), "_cache_file", None)
            if cache_file is not None and value.py_func.__module__ == info.name:
                if not getattr(cache_file.save, "serialized", False):
                    unserialized.append(f"{info.name}.{name}")
    assert not unserialized
