"""The optimizers' move kernels interpreted (a fresh machine, ``compile_cache.UntilCached``)
give the compiled kernels' bits, and the wrapper interprets only while nothing is
compiled or cached."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime.compile_cache import UntilCached
from deadtime.optimize import FPA, HBO, minimize
from deadtime.optimize import fpa as fpa_module
from deadtime.optimize import hbo as hbo_module

# values a move meets at the box's faces and at zero, where max/min and the sign of a
# zero could part ways between Python and numba
EDGES = np.array([0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 5e-324, 2.0, 0.5])


def _vector(rng: np.random.Generator, d: int) -> np.ndarray:
    x = rng.uniform(-2.0, 2.0, d)
    edge = rng.random(d) < 0.4
    x[edge] = rng.choice(EDGES, int(edge.sum()))
    return x


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.tobytes() == b.tobytes()  # to the bit, signed zeros included


def _hbo_args(rng: np.random.Generator, d: int, lower: np.ndarray,
              upper: np.ndarray) -> tuple[object, ...]:
    mate = _vector(rng, d) if rng.random() < 0.7 else np.zeros(0)  # or no colleague
    return (_vector(rng, d), _vector(rng, d), mate, bool(rng.random() < 0.5), rng.random(d),
            2.0 * rng.random(d) - 1.0, float(rng.uniform(0.0, 2.0)), float(rng.random()),
            float(rng.random()), lower, upper)


def _fpa_args(rng: np.random.Generator, d: int, lower: np.ndarray,
              upper: np.ndarray) -> tuple[object, ...]:
    return (_vector(rng, d), _vector(rng, d), _vector(rng, d), _vector(rng, d),
            _vector(rng, d), bool(rng.random() < 0.5), 0.01 * _vector(rng, d),
            float(rng.random()), lower, upper)


@pytest.mark.parametrize(("module", "draw"), [(hbo_module, _hbo_args), (fpa_module, _fpa_args)],
                         ids=["hbo", "fpa"])
def test_a_move_interpreted_gives_the_compiled_bits(module: object, draw: object) -> None:
    rng = np.random.default_rng(7)
    kernel = module._move_kernel  # type: ignore[attr-defined]
    for _ in range(3000):
        d = int(rng.integers(1, 8))
        lower, upper = -np.abs(_vector(rng, d)), np.abs(_vector(rng, d))
        args = draw(rng, d, lower, upper)  # type: ignore[operator]
        assert _same(kernel.py_func(*args), kernel(*args)), args


@pytest.mark.parametrize("optimizer", [HBO(), FPA(), FPA(preset="paper")],
                         ids=["hbo", "fpa", "fpa-paper"])
def test_a_whole_run_interpreted_is_the_compiled_run(
        optimizer: object, monkeypatch: pytest.MonkeyPatch) -> None:
    def sphere(x: np.ndarray) -> np.ndarray:
        return np.asarray(np.sum(np.square(x - 0.3), axis=1))

    def run() -> object:
        return minimize(sphere, optimizer, bounds=[(0.0, 1.0)] * 4, seed=3,  # type: ignore[arg-type]
                        max_iter=15)

    compiled = run()
    module = hbo_module if isinstance(optimizer, HBO) else fpa_module
    monkeypatch.setattr(module, "_move", module._move_kernel.py_func)
    interpreted = run()
    assert _same(compiled.x, interpreted.x) and compiled.fun == interpreted.fun  # type: ignore[attr-defined]
    assert compiled.nfev == interpreted.nfev  # type: ignore[attr-defined]


class _FakeDispatcher:
    """A cached kernel's parts UntilCached reads: its Python, its compiled signatures, the
    cache index's path; calling it counts as running compiled."""

    def __init__(self, index: str) -> None:
        self.signatures: list[object] = []
        self.compiled_calls = 0
        self._cache = type("Cache", (), {"_cache_file": type("File", (), {
            "_index_path": index})()})()

    def py_func(self, x: float) -> float:
        return 2.0 * x

    def __call__(self, x: float) -> float:
        self.compiled_calls += 1
        self.signatures.append("float64")
        return 2.0 * x


def test_until_cached_interprets_only_while_nothing_is_compiled_or_cached(
        tmp_path: object, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DEADTIME_WARM_LOCK", raising=False)
    index = tmp_path / "kernel.nbi"  # type: ignore[operator]
    fake = _FakeDispatcher(str(index))
    wrapped = UntilCached(fake)
    assert wrapped(1.0) == 2.0 and fake.compiled_calls == 0  # cold: interpreted
    index.write_bytes(b"")  # a warmer saved it
    assert wrapped(1.0) == 2.0 and fake.compiled_calls == 1
    assert wrapped(1.0) == 2.0 and fake.compiled_calls == 2  # and stays compiled


def test_until_cached_compiles_after_its_budget_of_interpreted_calls(
        tmp_path: object, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DEADTIME_WARM_LOCK", raising=False)
    fake = _FakeDispatcher(str(tmp_path / "never.nbi"))  # type: ignore[operator]
    wrapped = UntilCached(fake)
    monkeypatch.setattr(wrapped, "INTERPRETED_CALLS", 5)
    for _ in range(5):
        wrapped(1.0)
    assert fake.compiled_calls == 0
    wrapped(1.0)
    assert fake.compiled_calls == 1


def test_a_warmer_always_compiles(tmp_path: object, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("DEADTIME_WARM_LOCK", "lock")
    fake = _FakeDispatcher(str(tmp_path / "never.nbi"))  # type: ignore[operator]
    UntilCached(fake)(1.0)
    assert fake.compiled_calls == 1


def test_the_warmer_compiles_the_signatures_every_optimizer_setting_calls() -> None:
    from deadtime.warm import compile_optimizers

    compile_optimizers()
    kernels = (hbo_module._move_kernel, fpa_module._move_kernel)
    before = [set(k.signatures) for k in kernels]
    assert all(before)

    def sphere(x: np.ndarray) -> np.ndarray:
        return np.asarray(np.sum(np.square(x - 0.3), axis=1))

    for optimizer in (HBO(), HBO(boss="best", colleagues="any", gamma_form="linear"), FPA(),
                      FPA(preset="paper")):
        minimize(sphere, optimizer, bounds=[(0.0, 1.0)] * 6, seed=1, max_iter=3)
    assert [set(k.signatures) for k in kernels] == before  # nothing compiled anew


def test_compile_optimizers_compiles_from_an_empty_cache_outside_a_warmer(tmp_path: object) -> None:
    # a pool's worker on a fresh machine: no warmer's environment, nothing cached
    import os
    import subprocess
    import sys

    code = ("from deadtime.warm import compile_optimizers\n"
            "from deadtime.optimize import fpa, hbo\n"
            "compile_optimizers()\n"
            "print(len(hbo._move_kernel.signatures), len(fpa._move_kernel.signatures))\n")
    env = {k: v for k, v in os.environ.items() if k != "DEADTIME_WARM_LOCK"}
    done = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                          text=True, env=env | {"NUMBA_CACHE_DIR": str(tmp_path)})
    assert done.stdout.split() == ["1", "1"]
    assert list(tmp_path.glob("**/*_move_kernel*.nbi"))  # type: ignore[attr-defined]
