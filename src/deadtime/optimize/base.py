"""The ask/tell contract every optimizer follows, its run state, and its result.

An optimizer is a frozen set of hyperparameters. ``start`` makes a fresh
:class:`State` (population, rng, counters) that only the optimizer's ``ask``
and ``tell`` mutate; :func:`deadtime.optimize.minimize` is the one loop.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.errors import DeadtimeError

FloatArray = NDArray[np.float64]


def as_bounds(bounds: Sequence[tuple[float, float]] | ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(low, high) pairs → lower and upper arrays, validated."""
    arr = np.asarray(bounds, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise DeadtimeError(
            f"bounds must be a non-empty sequence of (low, high) pairs, got shape {arr.shape}"
        )
    lower, upper = arr[:, 0].copy(), arr[:, 1].copy()
    bad = np.flatnonzero(~(np.isfinite(lower) & np.isfinite(upper) & (lower < upper)))
    if bad.size:
        i = int(bad[0])
        raise DeadtimeError(f"bounds[{i}] = ({lower[i]}, {upper[i]}): need finite low < high")
    return lower, upper


class Memory:
    """Base of an optimizer's own state between steps (a dataclass per optimizer)."""


@dataclass
class State:
    """Mutable run state. ``X``/``F`` is the population and its costs."""

    lower: FloatArray
    upper: FloatArray
    rng: np.random.Generator
    max_iter: int
    X: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    F: FloatArray = field(default_factory=lambda: np.zeros(0))
    best_x: FloatArray = field(default_factory=lambda: np.zeros(0))
    best_f: float = math.inf
    nit: int = 0  # completed iterations (0 while the initial population is pending)
    nfev: int = 0
    initialized: bool = False
    cursor: int = 0  # a sequential optimizer's next agent within the iteration
    memory: Memory | None = None  # what the optimizer keeps between steps (its own type)

    @property
    def dim(self) -> int:
        return int(self.lower.shape[0])

    @property
    def done(self) -> bool:
        return self.initialized and self.nit >= self.max_iter

    def uniform(self, n: int) -> FloatArray:
        """n points uniform in the box (paper eq. 8)."""
        return self.lower + (self.upper - self.lower) * self.rng.random((n, self.dim))

    def clip(self, x: FloatArray) -> FloatArray:
        # np.minimum/np.maximum: several times faster than np.clip on tiny arrays
        return np.minimum(np.maximum(x, self.lower), self.upper)

    def next_agent(self, agents: int) -> None:
        """Sequential updates: move to the next agent; after the last, an iteration is done."""
        cursor = self.cursor + 1
        if cursor == agents:
            cursor = 0
            self.nit += 1
        self.cursor = cursor

    def offer_best(self, x: FloatArray, f: float, *, ties: bool = False) -> None:
        """Keep (x, f) as the best so far if it is better (or equal, with ties=True)."""
        if f < self.best_f or (ties and f <= self.best_f):
            self.best_f = float(f)
            self.best_x = np.array(x, dtype=float)


@dataclass(frozen=True)
class Optimizer(ABC):
    """Base of the population-based, box-bounded minimizers.

    Attributes:
        pop_size: population size N (≥ 2).
    """

    pop_size: int = 25

    name: ClassVar[str] = "optimizer"

    def __post_init__(self) -> None:
        if not isinstance(self.pop_size, int | np.integer) or isinstance(self.pop_size, bool):
            raise DeadtimeError(f"{self.name}: pop_size must be an int, got {self.pop_size!r}")
        if self.pop_size < self.min_pop_size():
            raise DeadtimeError(
                f"{self.name}: pop_size must be >= {self.min_pop_size()}, got {self.pop_size}"
            )

    def min_pop_size(self) -> int:
        return 2

    # ------------------------------------------------------------ evaluation accounting
    def initial_evaluations(self) -> int:
        return self.pop_size

    def evaluations_per_iteration(self) -> int:
        return self.pop_size

    def evaluations_for(self, max_iter: int) -> int:
        return self.initial_evaluations() + self.evaluations_per_iteration() * max_iter

    def iterations_for(self, budget: int) -> int:
        """The most iterations whose evaluations fit in ``budget``."""
        if budget < self.initial_evaluations():
            raise DeadtimeError(
                f"{self.name}: budget ({budget}) is smaller than the initial population "
                f"({self.initial_evaluations()} evaluations)"
            )
        return (budget - self.initial_evaluations()) // self.evaluations_per_iteration()

    # ------------------------------------------------------------ ask / tell
    def start(self, lower: FloatArray, upper: FloatArray, max_iter: int,
              rng: np.random.Generator) -> State:
        return State(lower=lower, upper=upper, rng=rng, max_iter=max_iter)

    def ask(self, state: State) -> FloatArray:
        """The next candidates to evaluate, (n, d)."""
        if not state.initialized:
            return state.uniform(self.pop_size)
        return self._ask(state)

    def tell(self, state: State, X: FloatArray, f: FloatArray) -> None:
        """Report the costs (n,) of the candidates returned by the last ``ask``."""
        state.nfev += len(f)
        if not state.initialized:
            state.X = np.array(X, dtype=float)
            state.F = np.array(f, dtype=float)
            self._initialize(state)
            state.initialized = True
            return
        self._tell(state, X, f)

    def thresholds(self, state: State, X: FloatArray) -> FloatArray | None:
        """What each candidate of the last ``ask`` must not exceed to be of any use
        (its F above it changes nothing in ``tell``), or None when every F is needed
        exactly (the initial population). A cost may stop simulating a candidate once
        it is certainly above its threshold (early abandoning)."""
        if not state.initialized:
            return None
        return self._thresholds(state, X)

    def _thresholds(self, state: State, X: FloatArray) -> FloatArray | None:
        return None

    def _initialize(self, state: State) -> None:
        """Default: the best of the initial population (first of equals)."""
        i = int(np.argmin(state.F))
        state.offer_best(state.X[i], state.F[i])

    @abstractmethod
    def _ask(self, state: State) -> FloatArray: ...

    @abstractmethod
    def _tell(self, state: State, X: FloatArray, f: FloatArray) -> None: ...

    def describe(self) -> dict[str, object]:
        """Hyperparameters as a JSON-ready dict."""
        out: dict[str, object] = {"name": self.name}
        for f in fields(self):
            out[f.name] = getattr(self, f.name)
        return out


@dataclass(frozen=True)
class History:
    """Per-iteration record; index 0 is the initial population.

    Attributes:
        nit: iteration numbers 0..nit.
        nfev: evaluations used up to the end of each iteration.
        best: best cost found so far at the end of each iteration.
    """

    nit: NDArray[np.int64]
    nfev: NDArray[np.int64]
    best: FloatArray


@dataclass(frozen=True)
class OptimizeResult:
    """What :func:`minimize` returns; field names follow scipy.optimize."""

    x: FloatArray
    fun: float
    nfev: int
    nit: int
    success: bool
    message: str
    history: History
    optimizer: dict[str, object]
    nonfinite: int = 0


@dataclass(frozen=True)
class IterationInfo:
    """Passed to ``callback`` after each iteration; return True from it to stop."""

    nit: int
    nfev: int
    x: FloatArray
    fun: float


def check_probability(name: str, field_name: str, value: float) -> None:
    if not (isinstance(value, int | float) and 0.0 <= float(value) <= 1.0):
        raise DeadtimeError(f"{name}: {field_name} must be in [0, 1], got {value!r}")


def check_choice(name: str, field_name: str, value: object, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise DeadtimeError(f"{name}: {field_name} must be one of {allowed}, got {value!r}")
