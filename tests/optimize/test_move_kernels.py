"""The optimizers' moves are plain Python on floats: they give, to the bit, the numba
kernels they replaced (written out here and compiled by the test), at the box's
faces, at signed zeros and in whole runs."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from deadtime.optimize import FPA, HBO, minimize
from deadtime.optimize import fpa as fpa_module
from deadtime.optimize import hbo as hbo_module

# values a move meets at the box's faces and at zero, where max/min and the sign of a
# zero could part ways between Python and numba
EDGES = np.array([0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 5e-324, 2.0, 0.5])


@njit
def _hbo_kernel(x, boss, mate, centre_on_mate, r, lam, gamma, p1, p2, lower, upper):  # type: ignore[no-untyped-def]
    d = x.shape[0]
    out = np.empty(d)
    has_mate = mate.shape[0] > 0
    for j in range(d):
        v = x[j]
        step = lam[j] * gamma
        if r[j] >= p1:
            if r[j] < p2 or not has_mate:
                v = boss[j] + step * abs(boss[j] - x[j])
            else:
                centre = mate[j] if centre_on_mate else x[j]
                v = centre + step * abs(mate[j] - x[j])
        out[j] = min(max(v, lower[j]), upper[j])
    return out


@njit
def _fpa_kernel(x, best, base, xj, xk, is_global, step, eps, lower, upper):  # type: ignore[no-untyped-def]
    d = x.shape[0]
    out = np.empty(d)
    for a in range(d):
        if is_global:
            v = x[a] + step[a] * (x[a] - best[a])
        else:
            v = base[a] + eps * (xj[a] - xk[a])
        out[a] = min(max(v, lower[a]), upper[a])
    return out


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


CASES = [(hbo_module, _hbo_args, _hbo_kernel), (fpa_module, _fpa_args, _fpa_kernel)]


@pytest.mark.parametrize(("module", "draw", "kernel"), CASES, ids=["hbo", "fpa"])
def test_a_move_gives_the_compiled_kernel_s_bits(module: object, draw: object,
                                                 kernel: object) -> None:
    rng = np.random.default_rng(7)
    for _ in range(3000):
        d = int(rng.integers(1, 8))
        lower, upper = -np.abs(_vector(rng, d)), np.abs(_vector(rng, d))
        args = draw(rng, d, lower, upper)  # type: ignore[operator]
        assert _same(module._move(*args), kernel(*args)), args  # type: ignore[attr-defined, operator]


@pytest.mark.parametrize("optimizer", [HBO(), FPA(), FPA(preset="paper")],
                         ids=["hbo", "fpa", "fpa-paper"])
def test_a_whole_run_is_the_compiled_kernel_s_run(
        optimizer: object, monkeypatch: pytest.MonkeyPatch) -> None:
    def sphere(x: np.ndarray) -> np.ndarray:
        return np.asarray(np.sum(np.square(x - 0.3), axis=1))

    def run() -> object:
        return minimize(sphere, optimizer, bounds=[(0.0, 1.0)] * 4, seed=3,  # type: ignore[arg-type]
                        max_iter=15)

    plain = run()
    module, kernel = (hbo_module, _hbo_kernel) if isinstance(optimizer, HBO) else \
        (fpa_module, _fpa_kernel)
    monkeypatch.setattr(module, "_move", kernel)
    compiled = run()
    assert _same(compiled.x, plain.x) and compiled.fun == plain.fun  # type: ignore[attr-defined]
    assert compiled.nfev == plain.nfev  # type: ignore[attr-defined]
