"""The compiled kernel behind a named interface: the records it takes, how a batch of
candidates is cut into blocks, and which specialization runs each block.

The kernel (``deadtime.simulate.kernel``) takes records and reads their fields by
name: ``PlantTables`` (the true plant's discretization, its delay as tables),
``ModelTables`` (the predictor's model), ``FilterTables`` (the prediction filter),
``RunOptions`` (the scenario and the derivative filter), ``Abandoning`` (early
abandoning), ``Sources`` (which delay-table row each candidate reads), ``Switches``
(run-time choices) and ``KernelOutput`` (what it fills). A specialization is compiled
per combination of its compile-time constants — the plant's, the model's and the
filter's orders and the lanes per block (``specialization_key``) — and cached on
disk by numba (``deadtime.precompile`` compiles those a command needs before its
work starts).
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Generator
from contextlib import contextmanager
from functools import lru_cache
from typing import Any, NamedTuple

import llvmlite.binding as llvm  # type: ignore[import-untyped]
import numpy as np
from numba import typeof, types
from numpy.typing import NDArray

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None  # type: ignore[assignment]

from deadtime.simulate.discretize import DelayedZOH, discretize, discretize_system, zoh
from deadtime.simulate.kernel import (
    MOMENT_COLUMNS,
    O3_UNROLL_THRESHOLD,
    SCALAR_TAIL,
    TUPLE_MAX_ORDER,
    UNROLL_ORDER,
    UNROLL_THRESHOLD,
    VECTOR_LANES,
    WINDOW_COLUMNS,
    _simulate,
    _simulate_one,
)
from deadtime.simulate.stable_predictor import stable_predictor
from deadtime.small_matrices import dot, expm, matvec
from deadtime.structures.filters import PredictionFilter

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
# Φ as the kernel takes it: a tuple up to TUPLE_MAX_ORDER, else the flat array
Coefficients = tuple[float, ...] | FloatArray


Row = tuple[float, ...]


def row(values: Any) -> Row:
    """A row of coefficients as the kernel takes it: a tuple (values it keeps in
    registers), one 0.0 for an empty row (numba cannot index an empty tuple; the
    kernel's loops over an order of 0 read none)."""
    flat = np.asarray(values, dtype=np.float64).ravel().tolist()
    return tuple(flat) if flat else (0.0,)


class PlantTables(NamedTuple):
    """The true plant, discretized for the kernel; its delay as tables with one row per
    delay (one row for a constant delay, K + 1 for a time-varying one, several for
    lanes that differ in it: ``Simulator`` and ``DelayLanes``)."""

    phi: Coefficients
    gamma0: FloatArray
    gamma1: FloatArray
    c: Row
    ca: Row
    cb: float
    m: IntArray
    fractional: BoolArray


class ModelTables(NamedTuple):
    """The predictor's model as the kernel runs it: the exact discretization (Φ as
    coefficients; Γ the delay-free input, Γ0 and Γ1 the delayed copy's), the delayed
    copy's output row (the model's own but in a split predictor) and a split
    predictor's FIR taps (tap i weighs u1e_{k−1−i}; empty otherwise). Without a
    predictor, order 0 (``model_tables(None)``)."""

    phi: Coefficients
    gamma: Row
    gamma0: Row
    gamma1: Row
    c: Row
    ca: Row
    cb: float
    m: int
    fractional: bool
    delayed_c: Row
    taps: FloatArray


def model_tables(m: DelayedZOH | None, split: SplitTables | None = None) -> ModelTables:
    """``ModelTables`` of a discretized model (and of its split predictor's parts); None:
    no predictor, a model of order 0 the kernel runs no states of."""
    if m is None:
        return ModelTables((0.0,), (0.0,), (0.0,), (0.0,), (0.0,), (0.0,), 0.0, 0, False,
                           (0.0,), NO_TAPS)
    delayed_c, taps = (m.c, NO_TAPS) if split is None else split
    return ModelTables(matrix_coefficients(m.phi), row(m.gamma), row(m.gamma0),
                       row(m.gamma1), row(m.c), row(m.ca), float(m.cb), int(m.m),
                       bool(m.fractional), row(delayed_c), np.ascontiguousarray(taps))


class FilterTables(NamedTuple):
    """The prediction filter Fr, exact for a held input: x ← Φ x + Γ e, ef = C x + D e
    (order 0 for Fr = 1: empty arrays, D = 1)."""

    phi: FloatArray  # row-major
    gamma: FloatArray
    c: FloatArray
    d: float

    @property
    def order(self) -> int:
        return int(self.c.shape[0])


NO_FILTER = FilterTables(np.zeros(0), np.zeros(0), np.zeros(0), 1.0)


def filter_tables(fr: PredictionFilter, dt: float, linear: bool = False) -> FilterTables:
    """Fr discretized exactly for an input held over each sample (``NO_FILTER`` for
    Fr = 1), or with ``linear`` for an input linear between its samples (the triangle
    hold; for Fr on the measured y of a split predictor, docs/structures.md §4b)."""
    if fr.is_identity:
        return NO_FILTER
    a, b, c, d = fr.state_space()
    phi, gamma = zoh(a, b, dt)
    if linear:
        # x_{k+1} = Φx_k + Γy_k + Λ(y_{k+1} − y_k), Λ = ∫_0^dt e^{A(dt−τ)}B·τ/dt dτ; in the
        # state ξ = x − Λy it is causal: ξ ← Φξ + (ΦΛ + Γ − Λ)y, ef = Cξ + (D + CΛ)y
        n = a.shape[0]
        big = np.zeros((n + 2, n + 2))
        big[:n, :n] = a * dt
        big[:n, n] = b * dt
        big[n, n + 1] = 1.0
        lam = np.ascontiguousarray(expm(big)[:n, n + 1])
        gamma = matvec(phi, lam) + gamma - lam
        d = d + float(dot(np.ascontiguousarray(c, dtype=float), lam))
    return FilterTables(np.ascontiguousarray(phi).ravel(), gamma, c, d)


class SplitTables(NamedTuple):
    """A predictor realized as one stable system (``stable_predictor``): the delayed
    copy's output row and the FIR's taps (the model is then diag(Gs, Hs))."""

    delayed_c: FloatArray
    taps: FloatArray


NO_TAPS = np.zeros(0)


class PredictorTables(NamedTuple):
    """A predictor's model and filter as the kernel runs them (and the export writes
    them): the model's discretization, Fr's, and the split predictor's tables (None
    unless split)."""

    model: DelayedZOH
    fr: FilterTables
    split: SplitTables | None


def predictor_tables(model: Any, fr: PredictionFilter, dt: float) -> PredictorTables:
    """The model discretized exactly and Fr for the held error, or, on an unstable model
    whose poles Fr cancels, the predictor split into stable parts (diag(Gs, Hs), the
    FIR's taps) with Fr on y, linear between samples (docs/structures.md §4b)."""
    split = stable_predictor(model, fr)
    if split is None:
        return PredictorTables(discretize(model, dt), filter_tables(fr, dt), None)
    return PredictorTables(
        discretize_system(split.a, split.b, split.c_now, model.delay, dt),
        filter_tables(fr, dt, linear=True),
        SplitTables(np.ascontiguousarray(split.c_delayed), split.taps(dt)))


class LoopTables(NamedTuple):
    """A loop as the kernel runs it: the plant, whether a model runs in the controller,
    the model (``ModelTables``), the prediction filter and whether the predictor is
    split (an unstable model: ``stable_predictor``)."""

    plant: PlantTables
    predictor: bool
    model: ModelTables
    fr: FilterTables = NO_FILTER
    split: bool = False


class RunOptions(NamedTuple):
    """The scenario (steps as sample indices) and the derivative filter's bandwidth."""

    filter_n: float
    dt: float
    steps: int
    reference: float
    k_reference: int
    disturbance: float
    k_disturbance: int
    u_min: float
    u_max: float
    bound: float
    noise: FloatArray
    k_window_end: int


class Abandoning(NamedTuple):
    """Early abandoning: candidate i stops once Σ weights[i, q]·∫(columns[i, q]) passes
    thresholds[i], checked every ``check`` steps (thresholds of size 0: never)."""

    thresholds: FloatArray
    columns: IntArray
    weights: FloatArray
    check: int


class Sources(NamedTuple):
    """Which delay-table row each candidate starts at, and whether it moves one row per
    step (``SHARED_DELAY``: row 0 for all, per step when the table has K + 1 rows)."""

    rows: IntArray
    varying: BoolArray


class KernelOutput(NamedTuple):
    """The kernel's results for n candidates: what ``run_batch`` fills, and what a
    ``Simulator`` returns.

    Attributes:
        acc: (n, 10) accumulators, columns ``kernel.ACC_COLUMNS``.
        div_step: (n,) sample index where a candidate diverged, −1 if it did not.
        y, u: (n, K+1) traces; (0, 0) arrays for ``run_batch`` when not traced, None in
            a simulator's result then.
        stop_step: (n,) sample index where a candidate was abandoned (its running
            cost passed its threshold), −1 if it ran to the end.
    """

    acc: FloatArray
    div_step: IntArray
    y: FloatArray | None
    u: FloatArray | None
    stop_step: IntArray | None = None


class Switches(NamedTuple):
    """The kernel's run-time switches: a predictor or not, split or not, the
    derivative's form (True: ideal, False: filtered), and whether to compute the
    other integrals (``moments``) and the step-response figures (``window``)."""

    predictor: bool
    split: bool
    ideal: bool
    moments: bool
    window: bool


# Runs a campaign tunes in lockstep: a sequential optimizer's candidates of this many
# runs fill two of the kernel's vector blocks.
LOCKSTEP_RUNS = 2 * VECTOR_LANES

SHARED_DELAY = Sources(np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.bool_))
NO_ABANDONING = Abandoning(np.zeros(0), np.zeros((0, 0), dtype=np.int64), np.zeros((0, 0)), 1)


def matrix_coefficients(phi: FloatArray) -> Coefficients:
    """Φ for the kernel, row-major: a tuple (values the compiler can keep in
    registers, so the lane loop vectorizes) up to TUPLE_MAX_ORDER, above it the
    flat array (numba refuses tuples of 1000 or more, and compiling unrolled
    sums of hundreds of terms takes minutes; such loops run unvectorized)."""
    flat = np.ascontiguousarray(phi, dtype=np.float64).ravel()
    return tuple(flat.tolist()) if phi.shape[0] <= TUPLE_MAX_ORDER else flat


@lru_cache(maxsize=64)  # called per kernel call with a cost's own (frozen) set
def switches(columns: frozenset[int] | None) -> tuple[bool, bool]:
    """(moments, window): the groups a call must compute to fill ``columns`` of the
    accumulators (None: all of them)."""
    if columns is None:
        return True, True
    wanted = set(columns)
    return bool(wanted & set(MOMENT_COLUMNS)), bool(wanted & set(WINDOW_COLUMNS))


def blocks(n: int) -> list[tuple[int, int, int]]:
    """(lanes, first, count) of the blocks a batch of n candidates runs in."""
    body = n - n % VECTOR_LANES
    rest = n - body
    if rest > SCALAR_TAIL:
        return [(VECTOR_LANES, 0, n)]  # the last block of eight padded
    parts = [(VECTOR_LANES, 0, body)] if body else []
    if rest:
        parts.append((1, body, rest))
    return parts


# Compiled specializations by their compile-time constants. Calling a dispatcher
# with literal arguments re-types them on every call (~5 ms); the compiled entry
# point costs what any call does.
_ENTRY_POINTS: dict[tuple[int, ...], Callable[..., None]] = {}


@contextmanager
def _one_compiler(kernel: Any) -> Generator[None, None, None]:
    """Held while this process compiles (or loads) a specialization: another process
    of this machine compiling into the same cache waits, then loads what this one
    saved. (numba saves a specialization by rewriting the kernel's cache index without
    a lock: two saves at once could keep one entry, or point it at the other's code.
    A command's compile phase avoids that by compiling before its workers start; this
    covers workers that compile without one, e.g. a cluster's on a fresh machine.)"""
    if fcntl is None:  # Windows: no flock; the compile phase alone
        yield
        return
    where = (os.environ.get("NUMBA_CACHE_DIR", "") + "\0" + kernel.py_func.__code__.co_filename
             + "\0" + kernel.py_func.__qualname__)
    name = hashlib.sha1(where.encode()).hexdigest()[:16]
    handle = os.open(os.path.join(tempfile.gettempdir(), f"deadtime-compile-{name}.lock"),
                     os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(handle, fcntl.LOCK_EX)
        yield
    finally:
        os.close(handle)  # releases the lock


def _specialization(constants: tuple[int, ...], args: tuple[Any, ...]) -> Callable[..., None]:
    entry = _ENTRY_POINTS.get(constants)
    if entry is None:
        signature = (tuple(types.literal(c) for c in constants)  # type: ignore[no-untyped-call]
                     + tuple(typeof(a) for a in args))  # type: ignore[no-untyped-call]
        high = UNROLL_ORDER < max(constants[0], constants[1]) <= TUPLE_MAX_ORDER
        if high:
            llvm.set_option("", f"-unroll-threshold={UNROLL_THRESHOLD}")
        try:
            kernel = _simulate if constants[3] > 1 else _simulate_one
            with _one_compiler(kernel):
                entry = _ENTRY_POINTS[constants] = kernel.compile(signature)  # or loaded
        finally:
            if high:
                llvm.set_option("", f"-unroll-threshold={O3_UNROLL_THRESHOLD}")
    return entry


def specialization_key(loop: LoopTables, lanes: int) -> tuple[int, int, int, int]:
    """The kernel's compile-time constants for ``loop`` in blocks of ``lanes``: the
    plant's, the model's (0 without a predictor) and the filter's orders and the lane
    count."""
    return len(loop.plant.c), len(loop.model.c) if loop.predictor else 0, loop.fr.order, lanes


def run_batch(law: FloatArray, loop: LoopTables, ideal: bool, options: RunOptions,
              abandon: Abandoning, outputs: KernelOutput, sources: Sources = SHARED_DELAY,
              detail: tuple[bool, bool] = (True, True)) -> None:
    """Simulate every row of ``law`` (n, 7) and fill ``outputs``.

    ``ideal``: the derivative's form (True: ideal, False: filtered); ``detail``:
    what ``switches`` gives for the accumulator columns the caller needs.
    """
    assert outputs.y is not None and outputs.u is not None and outputs.stop_step is not None
    flags = Switches(bool(loop.predictor), bool(loop.split), bool(ideal), *detail)
    for lanes, first, count in blocks(law.shape[0]):
        args = (first, count, law, loop.plant, sources, loop.model, loop.fr, options,
                abandon, flags, outputs)
        constants = specialization_key(loop, lanes)
        _specialization(constants, args)(*constants, *args)


def specialization_count() -> int:
    """How many specializations this process has compiled or loaded so far."""
    return len(_ENTRY_POINTS)


__all__ = ["Abandoning", "FilterTables", "KernelOutput", "LoopTables", "ModelTables",
           "PlantTables", "PredictorTables", "RunOptions", "Sources", "SplitTables",
           "Switches", "blocks", "matrix_coefficients", "model_tables", "predictor_tables",
           "row", "run_batch", "specialization_key", "switches"]
