"""The local stage: a global search's result refined to a point no small step improves.

A population search (HBO 25 × 30) ends where its budget runs out, not at an optimum.
``refine`` polishes its results with a pattern search (a generalized pattern search
with random directions added, in the spirit of MADS: Audet & Dennis, SIAM J. Optim. 17
(2006) 188–217) on the cost as it is: a penalized candidate (Ms above the bound,
unstable) is worse than every feasible one, so a search that starts feasible stays
feasible, and the IAE's kinks (|e|) need no gradient. Each start is searched in
lockstep with the others, every poll of every start in one batch (one kernel call).
Where the cost exposes its constraint (``Constrained``: the Ms bound), the few best
distinct points are then polished by a projected quasi-Newton method along it
(``_polish``), where a pattern search stalls, and searched again.

Coordinates: each gain x is searched as y = asinh(x/s), s a small scale per gain —
logarithmic where gains span decades (a step h changes x by a factor ≈ e^{±h}),
linear near 0, so a gain can reach its structural bound 0 and leave it. The lower
bounds are kept; the upper ones only when asked (the benchmark's box is a guide for
the global search, not a constraint: docs/benchmark.md, "Certified optima").

The result carries a ``Certificate`` (docs/benchmark.md): after the search's step has
fallen below its floor, a final poll of ±h along every gain and 2·d random
directions (h = 0.005: ±0.5 % of a gain away from 0) finds no point lowering F by
more than 10⁻⁴ relative; with the Ms bound's value at the point and whether it is
active (within 10⁻³ of the bound), and the spread of the refined starts.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import partial
from typing import Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime import portable
from deadtime.cost.protocol import TuningCost

FloatArray = NDArray[np.float64]

CERTIFICATE_STEP = 0.005  # the final poll's step in the search coordinates (±0.5 %)
TOLERANCE = 1e-4  # a poll point lowering F by more than this (relative) is a descent
ACTIVE = 1e-3  # Ms within this of its bound: the constraint is active
FIRST_STEP = 0.1  # the search's first step (x changed by ≈ ±10 %)
LAST_STEP = 0.002  # the search stops once its step falls below this
LARGEST_STEP = 2.0  # a step never grows beyond this (x changed by ≈ e^{±2})
MAX_POLLS = 400  # per start; a start still moving then is not certified
SCALE = 1e-3  # s: a gain's linear-to-logarithmic scale, relative to its box's width
FAR = 1e3  # without the upper bounds, a gain stays below this × its box's width


@dataclass(frozen=True)
class Certificate:
    """How a refined controller is known to be a local optimum.

    Attributes:
        converged: the pattern search's step fell below its floor within its budget.
        decrease: the largest relative decrease of F the final poll found (≤
            ``tolerance``: no poll point improves on the controller).
        step, directions, tolerance: the final poll: its step, its points (2·d along
            the gains, 2·d random), the decrease it allows.
        ms, ms_bound: Ms of the controller and the bound it was tuned at (NaN: none).
        active: Ms within ``ACTIVE`` of its bound (else the optimum is interior,
            a stationary point of F alone).
        starts: the starts refined; spread: (worst − best)/best of their results.
        nfev: cost evaluations of the local stage, every start's.
    """

    converged: bool
    decrease: float
    step: float
    directions: int
    tolerance: float
    ms: float
    ms_bound: float
    active: bool
    starts: int
    spread: float
    nfev: int

    @property
    def certified(self) -> bool:
        return self.converged and self.decrease <= self.tolerance

    def to_dict(self) -> dict[str, float | int | bool]:
        return asdict(self) | {"certified": self.certified}


@dataclass(frozen=True)
class Refined:
    """The best refined start: its free gains ``x`` and cost ``fun``; ``funs`` every
    start's refined cost (in the order given); ``certificate`` as above."""

    x: FloatArray
    fun: float
    funs: tuple[float, ...]
    certificate: Certificate


def _unit_rows(rng: np.random.Generator, n: int, d: int) -> FloatArray:
    v = rng.standard_normal((n, d))
    out: FloatArray = v / np.linalg.norm(v, axis=1, keepdims=True)
    return out


class _Coordinates:
    """x = s·sinh(y) per gain, within the kept bounds (sinh and asinh the C library's:
    numpy's are SVML's on AVX-512 CPUs, ``deadtime.portable``)."""

    def __init__(self, scale: FloatArray, lower: FloatArray, upper: FloatArray) -> None:
        self.scale = scale
        self.lo = portable.arcsinh(lower / scale)
        self.hi = portable.arcsinh(upper / scale)

    def to_y(self, x: FloatArray) -> FloatArray:
        return np.clip(portable.arcsinh(x / self.scale), self.lo, self.hi)

    def clip(self, y: FloatArray) -> FloatArray:
        out: FloatArray = np.clip(y, self.lo, self.hi)
        return out

    def to_x(self, y: FloatArray) -> FloatArray:
        out: FloatArray = self.scale * portable.sinh(np.clip(y, self.lo, self.hi))
        return out


def _poll(y: FloatArray, steps: FloatArray, directions: FloatArray) -> FloatArray:
    """Every start's poll points (k, m, d): y + step·direction per start."""
    return y[:, None, :] + steps[:, None, None] * directions


class _Search:
    """The pattern search of the module docstring over several starts in lockstep."""

    def __init__(self, cost: TuningCost, coords: _Coordinates,
                 rngs: Sequence[np.random.Generator], d: int) -> None:
        self.cost, self.coords, self.rngs, self.d = cost, coords, rngs, d
        self.axes = np.vstack([np.eye(d), -np.eye(d)])
        self.nfev = 0

    def run(self, y: FloatArray, f: FloatArray, steps: FloatArray,
            starts: Sequence[int] | None = None) -> FloatArray:
        """Search from every row of ``y`` (costs ``f``; both updated in place) until
        its final poll passes or ``MAX_POLLS``; each start's final-poll decrease (inf:
        it never got there). ``starts``: which start each row is (default: row i is
        start i), whose own random directions it polls — so a start's search does not
        depend on the others searched beside it. ``nfev`` counts this run's
        evaluations."""
        d, coords, k = self.d, self.coords, y.shape[0]
        owners = list(range(k)) if starts is None else list(starts)
        self.nfev = 0
        steps = steps.astype(float).copy()
        polls = np.zeros(k, dtype=np.int64)
        done = np.zeros(k, dtype=bool)
        decrease = np.full(k, math.inf)
        certifying = np.zeros(k, dtype=bool)  # the next poll is the final one
        while not done.all():
            active = np.flatnonzero(~done)
            n_random = np.where(certifying[active], 2 * d, 2)
            m = 2 * d + int(n_random.max())
            directions = np.zeros((active.size, m, d))
            directions[:, :2 * d] = self.axes
            valid = np.ones((active.size, m), dtype=bool)
            for j, r in enumerate(n_random):
                directions[j, 2 * d:2 * d + r] = _unit_rows(self.rngs[owners[active[j]]],
                                                            int(r), d)
                valid[j, 2 * d + r:] = False
            step = np.where(certifying[active], CERTIFICATE_STEP, steps[active])
            points = coords.clip(_poll(y[active], step, directions))
            flat = points[valid]
            owner = np.repeat(np.arange(active.size), valid.sum(axis=1))
            values = np.asarray(self.cost.below(coords.to_x(flat), f[active][owner]),
                                dtype=float)
            self.nfev += flat.shape[0]
            for j, i in enumerate(active):
                mine = values[owner == j]
                best = int(np.argmin(mine))
                drop = (f[i] - mine[best]) / max(abs(f[i]), 1e-300)
                polls[i] += 1
                if certifying[i]:
                    decrease[i] = max(drop, 0.0)
                    certifying[i] = False
                    if drop <= TOLERANCE:
                        done[i] = True
                        continue
                if drop > 1e-12:
                    y[i], f[i] = flat[owner == j][best], mine[best]
                    steps[i] = min(2.0 * max(steps[i], CERTIFICATE_STEP), LARGEST_STEP)
                else:
                    steps[i] /= 2.0
                    certifying[i] = steps[i] < LAST_STEP
                if polls[i] >= MAX_POLLS and not certifying[i]:
                    done[i] = True
        return decrease


class Constrained(Protocol):
    """A cost whose constraint the polish can see: an inner cost F and g(x) ≤ bound
    (``SensitivityConstrainedCost``: Ms)."""

    inner: TuningCost
    bound: float

    def __call__(self, free: ArrayLike, /) -> FloatArray: ...

    def sensitivity(self, free: ArrayLike, *, stable: bool = False) -> FloatArray:
        """g of candidates (inf: unstable); ``stable``: known to be stable, unchecked."""
        ...

    def within_bound(self, free: ArrayLike, values: FloatArray) -> FloatArray:
        """The cost of candidates known to be within the bound whose inner cost is
        ``values``: what calling the cost would give, without computing F and g again."""
        ...


def _constraint(cost: TuningCost) -> Constrained | None:
    ok = all(hasattr(cost, a) for a in ("inner", "bound", "sensitivity", "within_bound"))
    return cast(Constrained, cost) if ok else None


FD_STEP = 1e-6  # forward differences of F and of the constraint, in the coordinates y
POLISH_ITERATIONS = 200  # quasi-Newton steps at most
TRIAL_STEPS = 8  # step lengths tried per iteration: 2T, T, … T/2⁶ (T: the full step; 8 lanes)
FIRST_LENGTH = 0.1  # the first steepest-descent step's length (later: the last step's)
PROGRESS = 1e-7  # an iteration lowering F by less (relative) ends the polish
NEAR = 1e-3  # g within this (relative) of the bound: the constraint is followed
UNSTABLE_MS = 10.0  # g of an unstable loop, for the polish (Ms there is inf), or 2×bound
POLISHED = 3  # searched starts polished at most (``_to_polish``)
DISTINCT = 1e-3  # two searched starts closer than this (in y) are one


def _dot(a: FloatArray, b: FloatArray) -> float:
    """a·b summed exactly (``math.fsum``): the same bits on every CPU and BLAS."""
    return math.fsum((a * b).tolist())


def _times(h: FloatArray, v: FloatArray) -> FloatArray:
    """h @ v, each row summed exactly."""
    return np.array([_dot(row, v) for row in h])


@dataclass
class _Linearized:
    """F's and g's forward-difference gradients at a point: ∇L = ∇F + λ∇g, with the
    multiplier λ ≥ 0 that makes ∇L tangent to the constraint where it is followed
    (``active``: g within ``NEAR`` of the bound and −∇F pointing out of it; else
    λ = 0); ``stuck``: the gains on their lower bound that descent would push below."""

    grad_f: FloatArray
    grad_g: FloatArray
    multiplier: float
    lagrangian: FloatArray
    norm_g: float
    active: bool
    stuck: NDArray[np.bool_]

    def tangent(self, v: FloatArray) -> FloatArray:
        """v projected on the constraint's tangent plane where it is followed."""
        if not self.active:
            return v
        return v - (_dot(v, self.grad_g) / self.norm_g) * self.grad_g

    def direction(self, h: FloatArray) -> FloatArray:
        """−h·∇L, without components through a lower bound, projected on the
        constraint's tangent plane where it is followed."""
        out = -_times(h, self.lagrangian)
        out[self.stuck] = 0.0
        out = self.tangent(out)
        out[self.stuck] = 0.0
        return out


def _cheapest(values: FloatArray, below: float, verified: Callable[[int], float]
              ) -> tuple[int, float] | None:
    """The cheapest row of ``values`` whose ``verified`` value (the full cost, which
    may penalize it) is under ``below``, tried cheapest first: (row, that value), or
    None."""
    for i in np.argsort(values, kind="stable"):
        if not values[i] < below:
            return None
        if (value := verified(int(i))) < below:
            return int(i), value
    return None


def _polish(cost: Constrained, coords: _Coordinates, y0: FloatArray, f0: float
            ) -> tuple[FloatArray, float, int]:
    """A projected quasi-Newton method along the constraint g(y) ≤ bound from y0: (y,
    F, evaluations), no worse than (y0, f0). A pattern search stalls where the
    constraint is active and its feasible descent cone is narrow; this follows it, and
    its BFGS metric (of the Lagrangian's gradient, on the constraint's tangent plane)
    walks the long curved valleys along an Ms bound that steepest descent zigzags in.

    Each iteration: ∇F and ∇g by forward differences (the d neighbours in one batch,
    ``_Linearized``); the direction −H∇L, H the inverse-Hessian estimate (at first
    and after a reset the identity, the step then as long as the last one taken, or
    ``FIRST_LENGTH``), with no component through a lower bound the point sits on,
    projected on the tangent plane where the constraint is followed; ``TRIAL_STEPS``
    step lengths at once, each point above the bound pulled back along ∇g by a Newton
    step on g; the best feasible point lower than the current one is taken and H
    updated by BFGS (when the curvature sᵀv is positive). A failed iteration restarts
    once from the identity; a second one ends the polish.
    Element-wise arithmetic and exact sums only, no BLAS (so the same bits on every
    machine, as scipy's SLSQP, which calls BLAS, would not be)."""
    d = y0.size
    count = 0
    limit = cost.bound

    def evaluate(what: Callable[[FloatArray], ArrayLike], y: FloatArray) -> FloatArray:
        """``what`` (the constrained cost, F, or g) of the rows of ``y``."""
        nonlocal count
        count += y.shape[0]
        return np.asarray(what(coords.to_x(coords.clip(y))), dtype=np.float64)

    def full(points: FloatArray, values: FloatArray, i: int) -> float:
        """The full cost of row ``i`` of ``points`` (within the bound, F ``values[i]``)."""
        nonlocal count
        count += 1
        x = coords.to_x(coords.clip(points[i:i + 1]))
        return float(cost.within_bound(x, values[i:i + 1])[0])

    unstable = max(UNSTABLE_MS, 2.0 * limit)  # above the bound: an unstable loop is never in

    def ms(x: FloatArray, stable: bool = False) -> FloatArray:
        return np.minimum(np.asarray(cost.sensitivity(x, stable=stable), dtype=np.float64),
                          unstable)

    def linearized(y: FloatArray, f: float, g: float) -> _Linearized:
        near = y[None, :] + FD_STEP * np.eye(d)
        # neighbours of a stable loop (finite g) are stable: their g without the check
        # (the same g, but next to a gain at exactly 0, which the exact check may judge
        # a different loop: benchmarks/README.md, seventh session)
        fs, gs = evaluate(cost.inner, near), evaluate(partial(ms, stable=g < unstable), near)
        grad_f, grad_g = (fs - f) / FD_STEP, (gs - g) / FD_STEP
        norm_g = _dot(grad_g, grad_g)
        active = limit - g <= NEAR * limit and norm_g > 0.0 and _dot(grad_f, grad_g) < 0.0
        multiplier = -_dot(grad_f, grad_g) / norm_g if active else 0.0
        lagrangian = grad_f + multiplier * grad_g
        return _Linearized(grad_f, grad_g, multiplier, lagrangian, norm_g, active,
                           (y <= coords.lo) & (lagrangian > 0.0))

    y, f = coords.clip(y0.copy()), f0  # f: F at y (feasible, so the inner cost's F)
    g = float(evaluate(ms, y[None, :])[0])
    here = linearized(y, f, g)
    h, fresh = np.eye(d), True  # fresh: H is the identity (a steepest-descent step)
    length = FIRST_LENGTH
    for _ in range(POLISH_ITERATIONS):
        direction = here.direction(h)
        size = math.sqrt(_dot(direction, direction))
        if not size > 0.0:
            break
        if fresh:
            direction = direction * (length / size)
        elif size > LARGEST_STEP:
            direction = direction * (LARGEST_STEP / size)
        steps = np.array([2.0 / 2.0**k for k in range(TRIAL_STEPS)])
        trial = coords.clip(y[None, :] + steps[:, None] * direction[None, :])
        g_trial = evaluate(ms, trial)
        over = g_trial > limit
        if over.any() and here.norm_g > 0.0:  # back onto g = bound, a little inside
            pull = (g_trial[over] - limit * (1.0 - 1e-6)) / here.norm_g
            trial[over] = coords.clip(trial[over] - pull[:, None] * here.grad_g[None, :])
            g_trial[over] = evaluate(ms, trial[over])
        f_trial = np.full(trial.shape[0], np.inf)
        if (ok := g_trial <= limit).any():
            f_trial[ok] = evaluate(cost.inner, trial[ok])
        taken = _cheapest(f_trial, f * (1.0 - PROGRESS), partial(full, trial, f_trial))
        if taken is None:
            if fresh:
                break
            h, fresh = np.eye(d), True
            continue
        y_new, f_new, g_new = trial[taken[0]], taken[1], float(g_trial[taken[0]])
        there = linearized(y_new, f_new, g_new)
        # the change in ∇L at one multiplier (the new one): the Lagrangian's curvature
        s = there.tangent(y_new - y)
        v = there.tangent((there.grad_f - here.grad_f)
                          + there.multiplier * (there.grad_g - here.grad_g))
        sv, length = _dot(s, v), min(math.sqrt(_dot(s, s)), LARGEST_STEP)
        if sv > 1e-12 * math.sqrt(_dot(s, s) * _dot(v, v)):
            if fresh:  # the first curvature seen sets the metric's scale
                h = np.eye(d) * (sv / _dot(v, v))
            hv = _times(h, v)
            rho = 1.0 / sv
            h = (h + ((sv + _dot(v, hv)) * rho * rho) * np.outer(s, s)
                 - rho * (np.outer(hv, s) + np.outer(s, hv)))
            fresh = False
        y, f, g, here = y_new, f_new, g_new, there
    return y, f, count


def _to_polish(y: FloatArray, f: FloatArray) -> list[int]:
    """The searched starts the polish refines: up to ``POLISHED`` of the cheapest
    feasible ones, each at least ``DISTINCT`` (in y, along some gain) from those
    before it — the pattern search's ranking is not the polish's (most optima lie on
    the Ms bound, where the polish makes most of the progress)."""
    rows: list[int] = []
    for i in np.argsort(f, kind="stable"):
        if len(rows) == POLISHED or not math.isfinite(f[i]):
            break
        if all(np.abs(y[i] - y[j]).max() >= DISTINCT for j in rows):
            rows.append(int(i))
    return rows


def refine(cost: TuningCost, starts: ArrayLike, *, seed: int = 0,
           keep_upper: bool = True, scale: ArrayLike | None = None) -> Refined:
    """Refine every start (k, d_free) of ``cost`` by the pattern search of the module
    docstring; the best one's result, never worse than the best start. Starts the
    cost penalizes are searched too (a penalized F descends towards feasibility).

    ``keep_upper``: keep the cost's upper bounds (False: only its lower ones, and a
    gain at most ``FAR`` times its box's width: a loop no Ms bound allows);
    ``scale``: s per gain (default ``SCALE`` × the box's width, or × |x| of the
    largest start where the box is unbounded). The random directions come from
    ``seed``, one stream per start: the same starts and seed give the same result, and
    a start's search is the same whatever other starts are refined with it."""
    x0 = np.atleast_2d(np.asarray(starts, dtype=float))
    k, d = x0.shape
    bounds = np.asarray(cost.bounds, dtype=float).reshape(d, 2)
    width = np.where(np.isfinite(bounds[:, 1] - bounds[:, 0]), bounds[:, 1] - bounds[:, 0],
                     np.max(np.abs(x0), axis=0))
    width = np.where(width > 0.0, width, 1.0)
    lower = bounds[:, 0]
    upper = bounds[:, 1] if keep_upper else np.maximum(bounds[:, 0], 0.0) + FAR * width
    if scale is None:
        scale = SCALE * width
    coords = _Coordinates(np.asarray(scale, dtype=float), lower, upper)
    rngs = [np.random.default_rng([seed, i]) for i in range(k)]  # one stream per start
    y = coords.to_y(x0)
    f = np.asarray(cost(coords.to_x(y)), dtype=float)
    search = _Search(cost, coords, rngs, d)
    decrease = search.run(y, f, np.full(k, FIRST_STEP))
    nfev = k + search.nfev
    constraint = _constraint(cost)
    if constraint is not None:
        rows = _to_polish(y, f)
        for i in rows:
            polished = _polish(constraint, coords, y[i], f[i])
            nfev += polished[2]
            y[i], f[i] = polished[0], min(polished[1], f[i])
        if rows:  # from there, a short search and the final poll again
            ys, fs = y[rows], f[rows]
            decrease[rows] = search.run(ys, fs, np.full(len(rows), 4.0 * LAST_STEP), rows)
            y[rows], f[rows] = ys, fs
            nfev += search.nfev
    best = int(np.argmin(f))
    x = coords.to_x(y[best : best + 1])
    ms, bound = math.nan, math.nan
    if constraint is not None:
        ms, bound = float(constraint.sensitivity(x)[0]), constraint.bound
    finite = f[np.isfinite(f)]
    spread = float((finite.max() - f[best]) / abs(f[best])) if finite.size > 1 else 0.0
    certificate = Certificate(
        converged=bool(math.isfinite(decrease[best])),
        decrease=float(decrease[best]), step=CERTIFICATE_STEP, directions=4 * d,
        tolerance=TOLERANCE, ms=ms, ms_bound=bound,
        active=bool(math.isfinite(ms) and bound - ms <= ACTIVE), starts=k, spread=spread,
        nfev=nfev)
    return Refined(x[0], float(f[best]), tuple(map(float, f)), certificate)


def embedded(gains: dict[str, float], names: Sequence[str]) -> FloatArray:
    """A contained structure's gains as free gains ``names`` of the one containing it:
    the gains it shares by name, 0 for the others (the PI-PD's Kp1 is the PI's Kp)."""
    alias = {"Kp1": "Kp"}
    return np.array([gains.get(n, gains.get(alias.get(n, n), 0.0)) for n in names])


__all__ = ["Certificate", "Refined", "embedded", "refine"]
