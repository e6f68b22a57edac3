"""The delay-analysis kernels interpreted (``analysis.kernel_tier``: a fresh machine's
first analyses, while numba compiles them) give the compiled kernels' results to the
bit, and hand the call to the compiled kernels wherever they might not."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from deadtime import Plant, make_structure
from deadtime.analysis import kernel_tier
from deadtime.analysis.delay_stability import delay_coverage, stability_intervals
from deadtime.errors import DeadtimeError
from deadtime.structures import lead_lag

PLANTS = [Plant((1.0,), (1.0, 3.0, 3.0, 1.0), 4.537), Plant((1.0,), (2.0, 3.0, 1.0), 1.0),
          Plant((0.5,), (1.0, 0.5, -0.5), 0.5), Plant((0.4,), (1.0, 0.0), 1.53),
          Plant((1.5,), (4.0, 1.0), 2.37)]
STRUCTURES = ("pid", "pipd", "sp-pipd", "msp-pipd", "fsp-pi", "fsp-pipd")


def _bits(value: Any) -> Any:
    """A value as comparable bits: floats by their bytes, arrays by dtype and bytes."""
    if isinstance(value, np.ndarray):
        return (str(value.dtype), value.shape, value.tobytes())
    if isinstance(value, (float, np.floating)):
        return struct.pack("d", float(value))
    if isinstance(value, (bool, np.bool_)):
        return ("bool", bool(value))
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (list, tuple)):
        return tuple(_bits(v) for v in value)
    if isinstance(value, dict):
        return {k: _bits(v) for k, v in value.items()}
    return value


def _analyses(plant: Plant, key: str, gains: np.ndarray) -> list[Any]:
    opts: dict[str, Any] = {"derivative": "filtered"}
    if key.startswith("fsp"):
        opts["fr"] = lead_lag(2.0, 0.7, 2)
    structure = make_structure(key, **opts)
    out: list[Any] = []
    for row in gains:  # one at a time: a loop past the analysis's reach raises
        try:
            for interval in stability_intervals(plant, structure, row[None, :]):
                out.append([interval.to_dict(), interval.count_at_zero,
                            list(interval.frequencies),
                            interval.walk(0.9 * plant.delay, 1.1 * plant.delay)
                            if interval.horizon >= 1.1 * plant.delay else None])
        except DeadtimeError as error:
            out.append(str(error))
    coverage = delay_coverage(plant, structure, gains, 0.8 * plant.delay, 1.2 * plant.delay)
    out.append([coverage.share, coverage.gap, coverage.roots])
    return _bits(out)


def _candidates(key: str, rng: np.random.Generator, n: int) -> np.ndarray:
    structure = make_structure(key, derivative="filtered")
    low, high = np.array(structure.bounds).T
    return structure.expand(low + (high - low) * rng.random((n, len(low))) ** 2)


def test_interpreted_kernels_give_the_compiled_bits() -> None:
    rng = np.random.default_rng(3)
    before = kernel_tier.fallbacks()
    calls = 0
    for plant in PLANTS:
        for key in STRUCTURES:
            gains = _candidates(key, rng, 4)
            with kernel_tier.using("compiled"):
                compiled = _analyses(plant, key, gains)
            with kernel_tier.using("interpreted"):
                interpreted = _analyses(plant, key, gains)
            calls += 1 + 2 * len(gains)
            assert interpreted == compiled, (plant, key)
    # the comparison is of interpreted results, not of the compiled fallback's
    assert kernel_tier.fallbacks() - before <= calls // 10


def test_the_twins_are_python_calling_python() -> None:
    twin = kernel_tier.interpreted()
    for name in ("loop_coverage", "scan_crossings", "swept_count", "pair_crossings"):
        assert not hasattr(getattr(twin, name), "signatures"), name  # not a dispatcher
    # a kernel calls the other kernels' twins, not their dispatchers
    assert twin.loop_coverage.__globals__ is vars(twin)
    assert not hasattr(twin.real_polynomial_roots, "signatures")
    with pytest.raises(kernel_tier.NotInterpretable):  # numpy's LAPACK is not numba's
        twin.real_polynomial_roots.__globals__["lapack_eigenvalues"](np.eye(2))


def _intervals(plant: Plant, key: str, tier: str) -> Any:
    structure = make_structure(key, derivative="filtered")
    low, high = np.array(structure.bounds).T
    with kernel_tier.using(tier):
        return _bits([iv.to_dict() for iv in stability_intervals(
            plant, structure, structure.expand(((low + high) / 4)[None, :]))])


def test_a_long_crossing_scan_runs_compiled(monkeypatch) -> None:
    plant = Plant((1.0,), (2.0, 3.0, 1.0), 1.0)
    compiled = _intervals(plant, "msp-pipd", "compiled")
    monkeypatch.setattr(kernel_tier, "INTERPRETED_SCAN_POINTS", 10)
    before = kernel_tier.fallbacks()
    assert _intervals(plant, "msp-pipd", "interpreted") == compiled
    assert kernel_tier.fallbacks() == before + 1


def test_an_arithmetic_error_in_a_twin_runs_the_call_compiled(monkeypatch) -> None:
    plant = Plant((1.0,), (2.0, 3.0, 1.0), 1.0)
    compiled = _intervals(plant, "pipd", "compiled")

    def divides_by_zero(*args: Any) -> Any:
        return 1.0 / 0.0  # as Python raises where numba's error model gives inf

    monkeypatch.setattr(kernel_tier.interpreted(), "pair_crossings", divides_by_zero)
    before = kernel_tier.fallbacks()
    assert _intervals(plant, "pipd", "interpreted") == compiled
    assert kernel_tier.fallbacks() == before + 1


def test_a_cold_process_interprets_while_it_has_budget(monkeypatch) -> None:
    started: list[int] = []
    from deadtime import warm

    monkeypatch.setattr(warm, "warm_in_background", lambda: started.append(1))
    monkeypatch.setitem(kernel_tier._state, "compiled_ready", False)
    monkeypatch.setitem(kernel_tier._state, "interpreted_seconds", 0.0)
    monkeypatch.setattr(warm, "analysis_cache_is_cold", lambda: True)
    monkeypatch.setattr(warm, "analysis_dispatchers", lambda: [type("D", (), {"signatures": []})])
    assert kernel_tier._choose() == "interpreted" and started == [1]
    monkeypatch.setitem(kernel_tier._state, "interpreted_seconds",
                        kernel_tier.INTERPRET_SECONDS)
    assert kernel_tier._choose() == "compiled"  # the budget is spent
    monkeypatch.setitem(kernel_tier._state, "interpreted_seconds", 0.0)
    monkeypatch.setattr(warm, "analysis_cache_is_cold", lambda: False)
    assert kernel_tier._choose() == "compiled"  # the cache has them
    monkeypatch.setattr(warm, "analysis_cache_is_cold", lambda: True)
    assert kernel_tier._choose() == "compiled"  # and stays so for the process
    assert started == [1]


FRESH = """
import json
from numba.core import event
recorder = event.install_recorder("numba:compile")
rec = recorder.__enter__()
from deadtime import G2, make_structure
from deadtime.analysis import stability_interval
s = make_structure("msp-pipd")
GAINS = {"Kp1": 0.6, "Ki": 0.05, "Kd": 1.0, "Kp2": 0.5, "Kc1": 0.1, "Kc2": 0.2}
iv = stability_interval(G2, s, GAINS)
recorder.__exit__(None, None, None)
print(json.dumps({"compiled": sum(ev.is_start for _, ev in rec.buffer), "lo": iv.lo,
                  "hi": iv.hi, "crossings": len(iv.crossings)}))
"""


def test_a_fresh_machine_s_first_analysis_compiles_nothing(tmp_path: Path) -> None:
    from deadtime import G2
    from deadtime.analysis import stability_interval

    env = os.environ | {"NUMBA_CACHE_DIR": str(tmp_path), "DEADTIME_NO_WARM": "1"}
    done = subprocess.run([sys.executable, "-c", FRESH], env=env, check=True,
                          capture_output=True, text=True)
    fresh = json.loads(done.stdout.splitlines()[-1])
    with kernel_tier.using("compiled"):
        here = stability_interval(G2, make_structure("msp-pipd"),
                                  {"Kp1": 0.6, "Ki": 0.05, "Kd": 1.0, "Kp2": 0.5,
                                   "Kc1": 0.1, "Kc2": 0.2})
    assert fresh["compiled"] == 0
    assert (fresh["lo"], fresh["hi"], fresh["crossings"]) == (here.lo, here.hi,
                                                              len(here.crossings))
    assert not any(tmp_path.rglob("*.nbi"))  # and wrote nothing to the cache
