"""The one optimization loop: ask, evaluate the batch, tell, record."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from deadtime.errors import DeadtimeError
from deadtime.optimize.base import (
    FloatArray,
    History,
    IterationInfo,
    Optimizer,
    OptimizeResult,
    as_bounds,
)

BatchFunction = Callable[[FloatArray], ArrayLike]

# A population whose state would need more than this is refused up front.
MAX_STATE_BYTES = 2 * 1024**3


def _iterations(optimizer: Optimizer, budget: int | None, max_iter: int | None) -> int:
    for name, value in (("budget", budget), ("max_iter", max_iter)):
        if value is not None and (not isinstance(value, int | np.integer) or isinstance(value,
                                                                                       bool)):
            raise DeadtimeError(f"{name} must be an int, got {value!r}")
    if max_iter is not None and max_iter < 0:
        raise DeadtimeError(f"max_iter must be >= 0, got {max_iter}")
    if budget is None and max_iter is None:
        raise DeadtimeError("give max_iter (iterations) or budget (evaluations)")
    limits = []
    if max_iter is not None:
        limits.append(int(max_iter))
    if budget is not None:
        limits.append(optimizer.iterations_for(int(budget)))
    return min(limits)


def minimize(
    fun: BatchFunction,
    optimizer: Optimizer,
    *,
    bounds: Sequence[tuple[float, float]] | ArrayLike,
    budget: int | None = None,
    max_iter: int | None = None,
    seed: int | np.random.SeedSequence | None = None,
    callback: Callable[[IterationInfo], Any] | None = None,
) -> OptimizeResult:
    """Minimize a batch function over a box.

    Args:
        fun: maps candidates (n, d) to costs (n,). Non-finite costs are treated
            as +inf for selection and counted in the result.
        optimizer: an optimizer instance (HBO, FPA, PSO, DE, RandomSearch).
        bounds: (low, high) per dimension.
        budget: the most evaluations to spend (counted per candidate, not per call).
        max_iter: the number of iterations. With both, the tighter one applies;
            iteration-scheduled algorithms (HBO, FPA) see the resulting T.
        seed: int or SeedSequence for the run's one ``np.random.Generator``.
        callback: called after every iteration (and after the initial
            population, as iteration 0); returning True stops the run.

    Returns:
        An :class:`OptimizeResult` with ``x, fun, nfev, nit, success, message``
        and the per-iteration ``history``.
    """
    lower, upper = as_bounds(bounds)
    iterations = _iterations(optimizer, budget, max_iter)
    # population, candidates, velocities/previous, random draws: about 8 arrays of (N, d)
    need = 8 * 8 * optimizer.pop_size * lower.size
    if need > MAX_STATE_BYTES:
        raise DeadtimeError(
            f"{optimizer.name}: pop_size {optimizer.pop_size} in {lower.size} dimensions needs "
            f"about {need / 1024**3:.1f} GiB of optimizer state; the limit is "
            f"{MAX_STATE_BYTES / 1024**3:.0f} GiB"
        )
    if isinstance(seed, int | np.integer) and not isinstance(seed, bool) and seed < 0:
        raise DeadtimeError(f"seed must be >= 0, got {seed}")
    rng = np.random.default_rng(seed)
    state = optimizer.start(lower, upper, iterations, rng)
    hist_nit: list[int] = []
    hist_nfev: list[int] = []
    hist_best: list[float] = []
    nonfinite = 0
    stopped = False
    last_recorded = -1
    while not state.done:
        X = optimizer.ask(state)
        raw = np.asarray(fun(X), dtype=float)
        if raw.shape != (X.shape[0],):
            raise DeadtimeError(
                f"fun must map candidates of shape (n, d) to costs of shape (n,); "
                f"got {raw.shape} for n = {X.shape[0]}"
            )
        bad = ~np.isfinite(raw)
        if bad.any():
            nonfinite += int(bad.sum())
            raw = np.where(bad, np.inf, raw)
        optimizer.tell(state, X, raw)
        if state.initialized and state.nit != last_recorded:
            last_recorded = state.nit
            hist_nit.append(state.nit)
            hist_nfev.append(state.nfev)
            hist_best.append(state.best_f)
            if callback is not None and callback(
                IterationInfo(state.nit, state.nfev, state.best_x.copy(), state.best_f)
            ):
                stopped = True
                break
    finite = bool(np.isfinite(state.best_f))
    if stopped:
        message = f"stopped by callback after {state.nit} iterations"
    elif not finite:
        message = "no candidate had a finite cost"
    else:
        message = f"completed {state.nit} iterations"
    message += f" ({state.nfev} evaluations)"
    if nonfinite:
        message += f"; {nonfinite} evaluations returned non-finite costs (treated as +inf)"
    best_x = state.best_x if state.best_x.size else state.X[0]
    return OptimizeResult(
        x=np.array(best_x, dtype=float),
        fun=float(state.best_f),
        nfev=state.nfev,
        nit=state.nit,
        success=finite and not stopped,
        message=message,
        history=History(np.array(hist_nit, dtype=np.int64), np.array(hist_nfev, dtype=np.int64),
                        np.array(hist_best)),
        optimizer=optimizer.describe(),
        nonfinite=nonfinite,
    )
