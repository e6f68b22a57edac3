"""The compiled kernel behind a named interface: what it takes, as records, and how a
batch of candidates is cut into blocks and dispatched to its specializations.

The kernel (``deadtime.simulate.kernel``) takes some fifty positional arguments;
everything else builds them here, by name: ``PlantTables`` (the true plant's
discretization, its delay as tables), ``LoopTables`` (with the predictor's model),
``RunOptions`` (the scenario and the derivative filter), ``Abandoning`` (early
abandoning) and ``Sources`` (which delay-table row each candidate reads). A
specialization is compiled per combination of the kernel's compile-time
constants (orders, lanes, predictor and whether it is split, derivative form,
outputs); ``warm_up`` and
``warm_jobs`` compile those a set of loops needs before the runs start.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from functools import lru_cache
from typing import Any, NamedTuple

import llvmlite.binding as llvm  # type: ignore[import-untyped]
import numpy as np
from numba import typeof, types
from numpy.typing import NDArray

from deadtime.compile_cache import compiling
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
)
from deadtime.simulate.stable_predictor import stable_predictor
from deadtime.small_matrices import dot, expm, matvec
from deadtime.structures.filters import PredictionFilter

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]
# Φ as the kernel takes it: a tuple up to TUPLE_MAX_ORDER, else the flat array
Coefficients = tuple[float, ...] | FloatArray


class PlantTables(NamedTuple):
    """The true plant, discretized for the kernel; its delay as tables with one row per
    delay (one row for a constant delay, K + 1 for a time-varying one, several for
    lanes that differ in it: ``Simulator`` and ``DelayLanes``)."""

    phi: Coefficients
    gamma0: FloatArray
    gamma1: FloatArray
    c: FloatArray
    ca: FloatArray
    cb: float
    m: IntArray
    fractional: BoolArray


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
    the model (its exact discretization, Φ as coefficients; the plant's own without a
    predictor, which the kernel then does not read), the prediction filter and, for
    an unstable model, the split predictor's tables."""

    plant: PlantTables
    predictor: bool
    model: DelayedZOH
    model_phi: Coefficients
    fr: FilterTables = NO_FILTER
    split: SplitTables | None = None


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


# Every output for at most this many candidates (a tuning's or a lockstep group's
# results, a figure's traces): one lane at a time, the specialization a loop has
# anyway, instead of a block of eight with every output, which only this would need —
# a specialization more per loop shape to compile on a fresh machine (each worker of a
# study compiled six of them during its runs: benchmarks/README.md, "Cold start").
# Same bits either way (tests/test_kernel_lanes.py).
FULL_OUTPUT_ONE_LANE = LOCKSTEP_RUNS


def blocks(n: int, detail: tuple[bool, bool] = (False, False)) -> list[tuple[int, int, int]]:
    """(lanes, first, count) of the blocks a batch of n candidates runs in, computing
    ``detail`` (``switches``)."""
    if all(detail) and n <= FULL_OUTPUT_ONE_LANE:
        return [(1, 0, n)] if n else []
    body = n - n % VECTOR_LANES
    rest = n - body
    if rest > SCALAR_TAIL:
        return [(VECTOR_LANES, 0, n)]  # the last block of eight padded
    parts = [(VECTOR_LANES, 0, body)] if body else []
    if rest:
        parts.append((1, body, rest))
    return parts


# What one-lane code computes whatever a call needs: everything (``SCALAR_TAIL``).
ONE_LANE_DETAIL = (True, True)


# Compiled specializations by their compile-time constants. Calling a dispatcher
# with literal arguments re-types them on every call (~5 ms); the compiled entry
# point costs what any call does.
_ENTRY_POINTS: dict[tuple[Any, ...], Callable[..., None]] = {}


def _specialization(constants: tuple[Any, ...], args: tuple[Any, ...]) -> Callable[..., None]:
    entry = _ENTRY_POINTS.get(constants)
    if entry is None:
        signature = (tuple(types.literal(c) for c in constants)  # type: ignore[no-untyped-call]
                     + tuple(typeof(a) for a in args))  # type: ignore[no-untyped-call]
        high = UNROLL_ORDER < max(constants[0], constants[1]) <= TUPLE_MAX_ORDER
        if high:
            llvm.set_option("", f"-unroll-threshold={UNROLL_THRESHOLD}")
        try:
            with compiling(_simulate, signature):  # a warmer's: loaded once it is saved
                entry = _ENTRY_POINTS[constants] = _simulate.compile(signature)  # or loaded
        finally:
            if high:
                llvm.set_option("", f"-unroll-threshold={O3_UNROLL_THRESHOLD}")
    return entry


def run_batch(law: FloatArray, loop: LoopTables, ideal: bool, options: RunOptions,
              abandon: Abandoning, outputs: KernelOutput, sources: Sources = SHARED_DELAY,
              detail: tuple[bool, bool] = (True, True)) -> None:
    """Simulate every row of ``law`` (n, 7) and fill ``outputs``.

    ``ideal``: the derivative's form (True: ideal, False: filtered); ``detail``:
    what ``switches`` gives for the accumulator columns the caller needs.
    """
    plant, predictor, m, model_phi, fr, split = loop
    delayed_c, taps = (m.c, NO_TAPS) if split is None else split
    model = (model_phi, m.gamma, m.gamma0, m.gamma1, m.c, m.ca, m.cb, m.m, m.fractional,
             delayed_c, taps)
    nx = plant.c.shape[0]
    nm = m.c.shape[0]
    assert outputs.y is not None and outputs.u is not None and outputs.stop_step is not None
    filled = (outputs.acc, outputs.div_step, outputs.stop_step, outputs.y, outputs.u)
    for lanes, first, count in blocks(law.shape[0], detail):
        args = (first, count, law, *plant, *sources, *model, *fr, *options, *abandon,
                *filled)
        computed = ONE_LANE_DETAIL if lanes == 1 else detail
        constants = (nx, nm, fr.order, lanes, bool(predictor), split is not None,
                     bool(ideal), *(bool(d) for d in computed))
        _specialization(constants, args)(*constants, *args)
        if computed != detail:  # what a call did not ask for is NaN, whatever the block
            rows = slice(first, first + count)
            for wanted, group in zip(detail, (MOMENT_COLUMNS, WINDOW_COLUMNS), strict=True):
                if not wanted:
                    outputs.acc[rows, list(group)] = np.nan


# ---------------------------------------------------------------------- warm-up
class WarmJob(NamedTuple):
    """One specialization to compile: a loop (plant, structure), its batch size, the
    accumulator columns its calls read (None: all)."""

    plant: Any
    structure: Any
    candidates: int
    columns: frozenset[int] | None


def warm_jobs(loops: Iterable[tuple[Any, Any, frozenset[int] | None]],
              single: Iterable[tuple[Any, Any]] = ()) -> list[WarmJob]:
    """One job per kernel specialization that tuning these loops (plant, structure, the
    columns their objective reads) needs: blocks of 8 for their costs and 1 lane (a
    batch's tail, a tuned controller's metrics), which computes every output; and for
    the loops ``single`` (plant, structure), only ever simulated a few controllers at a
    time (a study's rule-tuned references), the 1-lane one alone."""
    jobs: dict[tuple[object, ...], WarmJob] = {}

    def add(plant: Any, structure: Any, n: int, needed: frozenset[int] | None) -> None:
        model = structure.model_for(plant) or plant
        split = (stable_predictor(model, structure.error_filter)
                 if structure.uses_predictor else None)
        order = split.order if split is not None else model.order
        key = (plant.order, order if structure.uses_predictor else plant.order,
               structure.error_filter.order, structure.uses_predictor, split is not None,
               structure.derivative, n, switches(needed))
        jobs.setdefault(key, WarmJob(plant, structure, n, needed))

    for plant, structure, columns in loops:
        add(plant, structure, VECTOR_LANES, columns)
        add(plant, structure, 1, None)
    for plant, structure in single:
        add(plant, structure, 1, None)
    return list(jobs.values())


def warm_up(job: WarmJob) -> None:
    """Compile (or load from the disk cache) the specialization of one job. A campaign
    maps this over its jobs before its runs, so that its workers compile different
    specializations side by side instead of each compiling all of them."""
    from deadtime.simulate.scenario import Scenario
    from deadtime.simulate.simulator import Simulator

    sim = Simulator(job.plant, job.structure,
                    Scenario(t_final=0.05, dt=0.01, disturbance_time=0.02))
    low, high = np.array(job.structure.bounds).T
    sim.run(job.structure.expand(np.tile((low + high) / 2.0, (job.candidates, 1))),
            columns=job.columns)


def specialization_count() -> int:
    """How many specializations this process has compiled or loaded so far."""
    return len(_ENTRY_POINTS)


__all__ = ["Abandoning", "FilterTables", "KernelOutput", "LoopTables", "PlantTables",
           "PredictorTables", "RunOptions", "Sources", "SplitTables", "WarmJob", "blocks",
           "matrix_coefficients", "predictor_tables", "run_batch", "switches", "warm_jobs",
           "warm_up"]
