"""Which delay-analysis kernels a call runs: the compiled ones, or the same functions
interpreted while a fresh machine compiles them.

The exact delay analysis (``delay_stability``) runs ~40 numba kernels
(``delay_kernels``, ``polynomial_roots``) that take ~30 s to compile on a fresh
machine (benchmarks/README.md, "Cold start") — far longer than the one or two
analyses a ``deadtime tune`` prints at its end take as plain Python (0.01–0.1 s
each for the loops it tunes). So while numba's cache lacks them, an analysis runs
their Python twins: each kernel's own source (``Dispatcher.py_func``), with every call to another
kernel bound to that kernel's twin; a ``python -m deadtime.warm`` beside the
process compiles them into the cache for the next run.

The twin gives the same bits: the kernels are written as scalar loops of IEEE
double operations and libm calls, which Python performs in the same order on the
same libm (``tests/fidelity/test_kernel_tier.py`` compares both on random loops of
every structure). Where numba and Python part ways — numba's error models make a
division by zero, a NaN or an overflow a value where Python raises, and numba's
LAPACK is not numpy's — the twin raises, and the whole call runs compiled instead
(after any exception but a DeadtimeError, which the compiled kernels raise too).

Interpreted, a predictor loop's analysis takes 20–600 ms (20–30× the compiled call
from Python; benchmarks/README.md), so a process interprets at most
``INTERPRET_SECONDS`` in all and no crossing scan longer than
``INTERPRETED_SCAN_POINTS`` points: a robust tuning, which checks every candidate,
compiles (or loads) the kernels after its first few checks.
"""

from __future__ import annotations

import functools
import time
import types
from collections.abc import Callable, Generator
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Any, TypeVar

import numpy as np

from deadtime.analysis import delay_kernels, polynomial_roots
from deadtime.errors import DeadtimeError

F = TypeVar("F", bound=Callable[..., Any])

INTERPRET_SECONDS = 2.0  # per process; then the kernels are compiled (or loaded)
# A fine crossing scan of more points than this is left to the compiled kernel (at
# most ``delay_kernels.fine_scan_points``: ~0.8 s interpreted at this bound).
INTERPRETED_SCAN_POINTS = 20_000
_KERNEL_MODULES = (polynomial_roots, delay_kernels)
# Where the compiled kernel does not compute what its Python source would with numpy:
# numba's eigvals calls scipy's LAPACK, numpy its own.
_COMPILED_ONLY = frozenset({"lapack_eigenvalues"})


class NotInterpretable(ArithmeticError):
    """Raised by a twin where its result could differ from the compiled kernel's."""


# The kernels the current call runs (None: no tiered call is under way — compiled).
_ACTIVE: ContextVar[Any] = ContextVar("deadtime_analysis_kernels", default=None)
_FORCED: ContextVar[str | None] = ContextVar("deadtime_analysis_tier", default=None)
_state = {"interpreted_seconds": 0.0, "compiled_ready": False, "fallbacks": 0}


def _refuse(name: str) -> Callable[..., Any]:
    def refused(*args: Any) -> Any:
        raise NotInterpretable(f"{name} runs compiled only")
    return refused


def _guarded_scan(scan: Callable[..., Any], bound: Callable[..., Any]) -> Callable[..., Any]:
    def scan_crossings(a0: Any, a1: Any, b0: Any, model_delay: float, w_k: float,
                       ladder: Any, margin: float) -> Any:
        points = bound(w_k, model_delay)
        if not points <= INTERPRETED_SCAN_POINTS:
            raise NotInterpretable(f"a crossing scan of up to {points:.3g} points")
        return scan(a0, a1, b0, model_delay, w_k, ladder, margin)
    return scan_crossings


@functools.cache
def interpreted() -> types.ModuleType:
    """``delay_kernels`` with its kernels as plain Python functions calling one another:
    a module of twins (what its attributes name, the twins' calls find)."""
    twins = {module: types.ModuleType(f"{module.__name__}[interpreted]")
             for module in _KERNEL_MODULES}
    made: dict[int, Any] = {}
    for module, twin in twins.items():
        twin.__dict__.update(vars(module))
        for name, value in vars(module).items():
            source = getattr(value, "py_func", value)
            if not isinstance(source, types.FunctionType) or source.__module__ != module.__name__:
                continue
            made[id(value)] = _refuse(name) if name in _COMPILED_ONLY else types.FunctionType(
                source.__code__, twin.__dict__, source.__name__, source.__defaults__,
                source.__closure__)
    for twin in twins.values():  # every reference to a kernel now names its twin
        for name, value in list(vars(twin).items()):
            if id(value) in made:
                setattr(twin, name, made[id(value)])
    kernels = twins[delay_kernels]
    kernels.scan_crossings = _guarded_scan(  # type: ignore[attr-defined]
        vars(kernels)["scan_crossings"], vars(kernels)["fine_scan_points"])
    return kernels


def active() -> Any:
    """The kernels the running analysis uses (the ``delay_kernels`` module, or its twin)."""
    kernels = _ACTIVE.get()
    return delay_kernels if kernels is None else kernels


def _compiled_available() -> bool:
    """True once this process has the compiled kernels, or numba's cache holds them."""
    if not _state["compiled_ready"]:
        from deadtime.warm import analysis_cache_is_cold, analysis_dispatchers

        if all(f.signatures for f in analysis_dispatchers()) or not analysis_cache_is_cold():
            _state["compiled_ready"] = True
    return bool(_state["compiled_ready"])


def _choose() -> str:
    """"interpreted" while the compiled kernels are neither loaded nor cached and the
    budget lasts (a warmer then compiles them beside this process), else "compiled"."""
    if _state["interpreted_seconds"] >= INTERPRET_SECONDS or _compiled_available():
        return "compiled"
    from deadtime.warm import warm_in_background

    warm_in_background()
    return "interpreted"


def _run(kernels: Any, fn: Callable[..., Any], args: Any, kwargs: Any) -> Any:
    token = _ACTIVE.set(kernels)
    try:
        return fn(*args, **kwargs)
    finally:
        _ACTIVE.reset(token)


def _interpret(fn: Callable[..., Any], args: Any, kwargs: Any) -> Any:
    """fn on the twin; on anything where the twin may differ, fn compiled."""
    start = time.perf_counter()
    try:
        with np.errstate(divide="raise", over="raise", invalid="raise", under="ignore"):
            return _run(interpreted(), fn, args, kwargs)
    except DeadtimeError:  # the loop's own problem: the compiled kernels say the same
        raise
    except Exception:  # Python raised where numba computes a value: take that value
        _state["fallbacks"] += 1
    finally:
        _state["interpreted_seconds"] += time.perf_counter() - start
    return _run(delay_kernels, fn, args, kwargs)


def tiered(fn: F) -> F:
    """Run ``fn`` (an analysis entry point) on the kernels ``_choose`` picks; a call made
    inside another tiered call uses the same ones."""
    @functools.wraps(fn)
    def call(*args: Any, **kwargs: Any) -> Any:
        if _ACTIVE.get() is not None:
            return fn(*args, **kwargs)
        tier = _FORCED.get() or _choose()
        if tier == "compiled":
            return _run(delay_kernels, fn, args, kwargs)
        return _interpret(fn, args, kwargs)
    return call  # type: ignore[return-value]


@contextmanager
def using(tier: str) -> Generator[None, None, None]:
    """Run the analyses inside on one tier: "compiled" (``deadtime.warm`` compiles with
    it) or "interpreted" (tests; still compiled where the twin may differ)."""
    if tier not in ("compiled", "interpreted"):
        raise ValueError(f"unknown kernel tier {tier!r}")
    token = _FORCED.set(tier)
    try:
        yield
    finally:
        _FORCED.reset(token)


def fallbacks() -> int:
    """How many interpreted calls this process handed to the compiled kernels."""
    return int(_state["fallbacks"])
