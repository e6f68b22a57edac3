"""The one optimization loop: ask, evaluate the batch, tell, record."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any, Protocol, runtime_checkable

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


@runtime_checkable
class AbandoningFunction(Protocol):
    """A batch function that can also be told, per candidate, the value it must beat to
    matter (``Optimizer.thresholds``): a candidate that cannot may come back with any
    value above its threshold, so the function may stop evaluating it early."""

    def __call__(self, x: FloatArray, /) -> ArrayLike: ...

    def below(self, x: FloatArray, thresholds: FloatArray, /) -> ArrayLike: ...


def _abandoning(fun: object, wanted: bool) -> Callable[[FloatArray, FloatArray],
                                                       ArrayLike] | None:
    """``fun.below`` when early abandoning is wanted and ``fun`` supports it."""
    return fun.below if wanted and isinstance(fun, AbandoningFunction) else None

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


def _starts(x0: ArrayLike | None, lower: FloatArray, upper: FloatArray,
            pop_size: int) -> FloatArray | None:
    """Validated starting points (k, d), clipped to the box, or None."""
    if x0 is None:
        return None
    x = np.atleast_2d(np.asarray(x0, dtype=float))
    if x.ndim != 2 or x.shape[1] != lower.size or not 0 < x.shape[0] <= pop_size:
        raise DeadtimeError(f"x0 must be (k, {lower.size}) with 1 <= k <= pop_size "
                            f"({pop_size}), got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise DeadtimeError("x0 must be finite")
    clipped: FloatArray = np.minimum(np.maximum(x, lower), upper)
    return clipped


class OptimizationRun:
    """One optimizer run as explicit state: ask for candidates, tell their costs.

    ``minimize`` drives one; ``minimize_many`` drives several in lockstep. All
    the bookkeeping (non-finite costs, history, callback, message) lives here,
    so a run gives the same result whoever drives it.
    """

    def __init__(self, optimizer: Optimizer, lower: FloatArray, upper: FloatArray,
                 iterations: int, seed: int | np.random.SeedSequence | None,
                 callback: Callable[[IterationInfo], object] | None = None,
                 x0: ArrayLike | None = None) -> None:
        # population, candidates, velocities/previous, random draws: ~8 arrays of (N, d)
        need = 8 * 8 * optimizer.pop_size * lower.size
        if need > MAX_STATE_BYTES:
            raise DeadtimeError(
                f"{optimizer.name}: pop_size {optimizer.pop_size} in {lower.size} dimensions "
                f"needs about {need / 1024**3:.1f} GiB of optimizer state; the limit is "
                f"{MAX_STATE_BYTES / 1024**3:.0f} GiB"
            )
        if isinstance(seed, int | np.integer) and not isinstance(seed, bool) and seed < 0:
            raise DeadtimeError(f"seed must be >= 0, got {seed}")
        self.optimizer = optimizer
        self.callback = callback
        self.state = optimizer.start(lower, upper, iterations, np.random.default_rng(seed))
        self.hist_nit: list[int] = []
        self.hist_nfev: list[int] = []
        self.hist_best: list[float] = []
        self.nonfinite = 0
        self.stopped = False
        self._last_recorded = -1
        self._pending: FloatArray | None = None
        self._x0 = _starts(x0, lower, upper, optimizer.pop_size)

    @property
    def done(self) -> bool:
        return self.stopped or self.state.done

    def ask(self) -> FloatArray:
        """The next candidates (n, d)."""
        X = self.optimizer.ask(self.state)
        if self._x0 is not None and not self.state.initialized:
            X = X.copy()  # the initial population: its first rows are the given starts
            X[:len(self._x0)] = self._x0
        self._pending = X
        return X

    def thresholds(self) -> FloatArray | None:
        """The last ``ask``'s thresholds (``Optimizer.thresholds``)."""
        assert self._pending is not None
        return self.optimizer.thresholds(self.state, self._pending)

    def tell(self, costs: ArrayLike) -> None:
        """The costs (n,) of the candidates of the last ``ask``."""
        X = self._pending
        assert X is not None, "tell() without ask()"
        raw = np.asarray(costs, dtype=float)
        if raw.shape != (X.shape[0],):
            raise DeadtimeError(
                f"fun must map candidates of shape (n, d) to costs of shape (n,); "
                f"got {raw.shape} for n = {X.shape[0]}"
            )
        bad = ~np.isfinite(raw)
        if bad.any():
            self.nonfinite += int(bad.sum())
            raw = np.where(bad, np.inf, raw)
        state = self.state
        self.optimizer.tell(state, X, raw)
        self._pending = None
        if state.initialized and state.nit != self._last_recorded:
            self._last_recorded = state.nit
            self.hist_nit.append(state.nit)
            self.hist_nfev.append(state.nfev)
            self.hist_best.append(state.best_f)
            if self.callback is not None and self.callback(
                IterationInfo(state.nit, state.nfev, state.best_x.copy(), state.best_f)
            ):
                self.stopped = True

    def result(self) -> OptimizeResult:
        state = self.state
        finite = bool(np.isfinite(state.best_f))
        if self.stopped:
            message = f"stopped by callback after {state.nit} iterations"
        elif not finite:
            message = "no candidate had a finite cost"
        else:
            message = f"completed {state.nit} iterations"
        message += f" ({state.nfev} evaluations)"
        if self.nonfinite:
            message += (f"; {self.nonfinite} evaluations returned non-finite costs (treated "
                        "as +inf)")
        best_x = state.best_x if state.best_x.size else state.X[0]
        return OptimizeResult(
            x=np.array(best_x, dtype=float),
            fun=float(state.best_f),
            nfev=state.nfev,
            nit=state.nit,
            success=finite and not self.stopped,
            message=message,
            history=History(np.array(self.hist_nit, dtype=np.int64),
                            np.array(self.hist_nfev, dtype=np.int64), np.array(self.hist_best)),
            optimizer=self.optimizer.describe(),
            nonfinite=self.nonfinite,
        )


def minimize(
    fun: BatchFunction,
    optimizer: Optimizer,
    *,
    bounds: Sequence[tuple[float, float]] | ArrayLike,
    budget: int | None = None,
    max_iter: int | None = None,
    seed: int | np.random.SeedSequence | None = None,
    callback: Callable[[IterationInfo], object] | None = None,
    early_abandoning: bool = True,
    x0: ArrayLike | None = None,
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
        early_abandoning: when ``fun`` is an ``AbandoningFunction`` (the costs here
            are), pass each candidate the value it must beat to matter (``Optimizer.
            thresholds``), so that a cost can stop simulating a certain loser. It
            changes no result: the run is the same to the last bit.
        x0: starting points, (k, d) or one (d,), k ≤ the population: they replace the
            first k members of the initial population (clipped to the box), as
            ``scipy.optimize.differential_evolution``'s ``x0``; the other members are
            drawn as without them (the same random stream). The optimizers keep their
            best, so the result is no worse than the best start.

    Returns:
        An :class:`OptimizeResult` with ``x, fun, nfev, nit, success, message``
        and the per-iteration ``history``.
    """
    lower, upper = as_bounds(bounds)
    run = OptimizationRun(optimizer, lower, upper, _iterations(optimizer, budget, max_iter),
                          seed, callback, x0)
    below = _abandoning(fun, early_abandoning)
    while not run.done:
        X = run.ask()
        thresholds = run.thresholds() if below is not None else None
        run.tell(fun(X) if below is None or thresholds is None else below(X, thresholds))
    return run.result()


# Evaluates the candidates of several runs at once: items (fun, candidates (n, d),
# thresholds (n,) or None) → one array of costs (n,) per item.
ManyEvaluator = Callable[[Sequence[tuple[Any, FloatArray, FloatArray | None]]],
                         Sequence[ArrayLike]]


def evaluate_by_function(items: Sequence[tuple[BatchFunction, FloatArray, FloatArray | None]]
                         ) -> list[FloatArray]:
    """``minimize_many``'s default evaluator: one call per distinct function, with the
    candidates of every run that minimizes it (thresholds of runs without: inf)."""
    groups: dict[int, list[int]] = {}
    for i, (fun, _, _) in enumerate(items):
        groups.setdefault(id(fun), []).append(i)
    out: list[FloatArray] = [np.zeros(0)] * len(items)
    for members in groups.values():
        fun = items[members[0]][0]
        X = np.concatenate([items[i][1] for i in members])
        limits = [items[i][2] for i in members]
        below = _abandoning(fun, not all(t is None for t in limits))
        if below is None:
            costs = np.asarray(fun(X), dtype=float)
        else:
            thresholds = np.concatenate([np.full(len(items[i][1]), np.inf) if t is None else t
                                         for i, t in zip(members, limits, strict=True)])
            costs = np.asarray(below(X, thresholds), dtype=float)
        if costs.shape != (X.shape[0],):
            raise DeadtimeError(f"fun must map candidates of shape (n, d) to costs of shape "
                                f"(n,); got {costs.shape} for n = {X.shape[0]}")
        start = 0
        for i in members:
            out[i] = costs[start:start + len(items[i][1])]
            start += len(items[i][1])
    return out


def minimize_many(
    fun: BatchFunction | Sequence[BatchFunction],
    optimizers: Sequence[Optimizer],
    *,
    bounds: Sequence[tuple[float, float]] | ArrayLike,
    seeds: Sequence[int | np.random.SeedSequence | None],
    budget: int | None = None,
    max_iter: int | None = None,
    early_abandoning: bool = True,
    evaluate_many: ManyEvaluator | None = None,
    x0: Sequence[ArrayLike | None] | None = None,
) -> list[OptimizeResult]:
    """Several independent runs of ``minimize`` in lockstep, one cost call per step.

    Sequential optimizers (HBO, FPA) evaluate one candidate at a time and each
    depends on the last result, so one run cannot be batched; independent runs
    can. Each step asks every unfinished run for its next candidates, evaluates
    them all together and tells each run its own costs. As long as a cost scores
    each candidate independently of the others in the call (the compiled kernel
    and the costs here do, to the last bit), every result — x, fun, history,
    nfev — equals the run done alone.

    Args:
        fun: as for ``minimize``: one for every run, or one per run.
        optimizers: one per run (often the same optimizer k times).
        bounds, budget, max_iter: shared by every run.
        seeds: one per run.
        evaluate_many: how a step's candidates are evaluated (``ManyEvaluator``);
            default one call per distinct ``fun``. ``deadtime.cost.joint.
            JointEvaluation`` merges the kernel work of different costs of one loop.
        x0: one run's starting points each (or None), as for ``minimize``.

    Returns:
        One ``OptimizeResult`` per run, in order.
    """
    if len(optimizers) != len(seeds):
        raise DeadtimeError(f"give one seed per optimizer: {len(optimizers)} optimizers, "
                            f"{len(seeds)} seeds")
    funs = list(fun) if isinstance(fun, Sequence) else [fun] * len(optimizers)
    if len(funs) != len(optimizers):
        raise DeadtimeError(f"give one function per optimizer: {len(optimizers)} optimizers, "
                            f"{len(funs)} functions")
    lower, upper = as_bounds(bounds)
    starts = list(x0) if x0 is not None else [None] * len(optimizers)
    if len(starts) != len(optimizers):
        raise DeadtimeError(f"give one x0 (or None) per optimizer: {len(optimizers)} "
                            f"optimizers, {len(starts)} x0")
    runs = [OptimizationRun(opt, lower, upper, _iterations(opt, budget, max_iter), seed,
                            x0=start)
            for opt, seed, start in zip(optimizers, seeds, starts, strict=True)]
    abandon = [_abandoning(f, early_abandoning) is not None for f in funs]
    evaluate = evaluate_many or evaluate_by_function
    while active := [i for i, r in enumerate(runs) if not r.done]:
        items = []
        for i in active:
            X = runs[i].ask()
            limits = runs[i].thresholds() if abandon[i] else None
            if abandon[i] and limits is None:
                limits = np.full(len(X), np.inf)
            items.append((funs[i], X, limits))
        for i, costs in zip(active, evaluate(items), strict=True):
            runs[i].tell(costs)
    return [r.result() for r in runs]
