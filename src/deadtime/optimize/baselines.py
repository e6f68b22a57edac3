"""Baselines that HBO and FPA must be compared with: PSO, DE and random search.

References:
    PSO: J. Kennedy, R. Eberhart (1995); inertia weight: Y. Shi, R. Eberhart
    (1998); constriction defaults w = 0.7298, c1 = c2 = 1.49618: M. Clerc,
    J. Kennedy, IEEE Trans. Evol. Comput. 6(1), 2002.
    DE: R. Storn, K. Price, "Differential evolution", J. Global Optim. 11, 1997
    (rand/1/bin); out-of-box trial coordinates are redrawn uniformly, as
    ``scipy.optimize.differential_evolution`` does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from deadtime.errors import DeadtimeError
from deadtime.optimize.base import FloatArray, Memory, Optimizer, State, check_probability


@dataclass
class SwarmMemory(Memory):
    """PSO's state between steps: velocities, personal bests and their costs."""

    v: FloatArray
    p: FloatArray
    pf: FloatArray


def _swarm(state: State) -> SwarmMemory:
    memory = state.memory
    assert isinstance(memory, SwarmMemory)
    return memory


@dataclass(frozen=True)
class PSO(Optimizer):
    """Global-best particle swarm with inertia weight, synchronous (generational) updates.

    v ← w·v + c1·r1·(p − x) + c2·r2·(g − x), x ← clip(x + v); a coordinate that
    hits a bound has its velocity zeroed. |v| is limited to ``v_max`` × the box width.

    Attributes:
        inertia: w.
        cognitive: c1.
        social: c2.
        v_max: velocity limit as a fraction of the box width per dimension.
    """

    inertia: float = 0.7298
    cognitive: float = 1.49618
    social: float = 1.49618
    v_max: float = 0.5

    name: ClassVar[str] = "PSO"

    def __post_init__(self) -> None:
        super().__post_init__()
        for key in ("inertia", "cognitive", "social", "v_max"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value >= 0.0):
                raise DeadtimeError(f"PSO: {key} must be finite and >= 0, got {value!r}")
        if self.v_max == 0.0:
            raise DeadtimeError("PSO: v_max must be > 0")

    def _initialize(self, state: State) -> None:
        super()._initialize(state)
        width = state.upper - state.lower
        v = (2.0 * state.rng.random(state.X.shape) - 1.0) * width * self.v_max
        state.memory = SwarmMemory(v, state.X.copy(), state.F.copy())

    def _ask(self, state: State) -> FloatArray:
        ex, rng = _swarm(state), state.rng
        r1 = rng.random(state.X.shape)
        r2 = rng.random(state.X.shape)
        limit = (state.upper - state.lower) * self.v_max
        v = (self.inertia * ex.v + self.cognitive * r1 * (ex.p - state.X)
             + self.social * r2 * (state.best_x - state.X))
        v = np.clip(v, -limit, limit)
        x = state.X + v
        clipped = state.clip(x)
        v[clipped != x] = 0.0
        ex.v = v
        return clipped

    def _thresholds(self, state: State, X: FloatArray) -> FloatArray:
        """A particle's F matters only below its personal best (the best so far is at most
        that); its current F is kept but never read."""
        return np.asarray(_swarm(state).pf, dtype=float).copy()

    def _tell(self, state: State, X: FloatArray, f: FloatArray) -> None:
        ex = _swarm(state)
        state.X, state.F = X.copy(), f.copy()
        better = f < ex.pf
        ex.p[better] = X[better]
        ex.pf[better] = f[better]
        i = int(np.argmin(f))
        state.offer_best(X[i], f[i])
        state.nit += 1


@dataclass(frozen=True)
class DE(Optimizer):
    """Differential evolution, rand/1/bin, generational.

    Trial u = x_r1 + F·(x_r2 − x_r3) crossed binomially with the target
    (at least one coordinate from the mutant); u replaces the target when
    f(u) ≤ f(target).

    Attributes:
        mutation: F, or a (low, high) pair for dithering (a new F per generation).
        crossover: CR.
    """

    mutation: float | tuple[float, float] = 0.8
    crossover: float = 0.9

    name: ClassVar[str] = "DE"

    def min_pop_size(self) -> int:
        return 4  # the target plus three distinct others

    def __post_init__(self) -> None:
        super().__post_init__()
        check_probability(self.name, "crossover", self.crossover)
        pair = isinstance(self.mutation, tuple)
        values = self.mutation if isinstance(self.mutation, tuple) else (self.mutation,)
        if (pair and (len(values) != 2 or values[0] > values[1])) or not all(
                isinstance(v, int | float) and math.isfinite(v) and 0.0 < v <= 2.0
                for v in values):
            raise DeadtimeError(f"DE: mutation must be in (0, 2], or a (low, high) pair in "
                                f"(0, 2] with low <= high for dithering, got {self.mutation!r}")

    def _ask(self, state: State) -> FloatArray:
        rng, n, d = state.rng, self.pop_size, state.dim
        if isinstance(self.mutation, tuple):
            scale = rng.uniform(*self.mutation)
        else:
            scale = self.mutation
        # r1, r2, r3 distinct from each other and from the target.
        picks = np.empty((n, 3), dtype=np.int64)
        for i in range(n):
            others = rng.choice(n - 1, size=3, replace=False)
            picks[i] = others + (others >= i)
        mutant = state.X[picks[:, 0]] + scale * (state.X[picks[:, 1]] - state.X[picks[:, 2]])
        cross = rng.random((n, d)) < self.crossover
        cross[np.arange(n), rng.integers(0, d, n)] = True
        trial = np.where(cross, mutant, state.X)
        outside = (trial < state.lower) | (trial > state.upper)
        if outside.any():
            fresh = state.uniform(n)
            trial[outside] = fresh[outside]
        return trial

    def _thresholds(self, state: State, X: FloatArray) -> FloatArray:
        """A trial replaces its target when not worse (≤); the best is at most that."""
        return state.F.copy()

    def _tell(self, state: State, X: FloatArray, f: FloatArray) -> None:
        better = f <= state.F
        state.X[better] = X[better]
        state.F[better] = f[better]
        i = int(np.argmin(f))
        state.offer_best(X[i], f[i])
        state.nit += 1


@dataclass(frozen=True)
class RandomSearch(Optimizer):
    """Uniform samples in the box, ``pop_size`` per iteration: the floor to beat."""

    name: ClassVar[str] = "RandomSearch"

    def _ask(self, state: State) -> FloatArray:
        return state.uniform(self.pop_size)

    def _thresholds(self, state: State, X: FloatArray) -> FloatArray:
        """Only a new best matters."""
        return np.full(len(X), state.best_f)

    def _tell(self, state: State, X: FloatArray, f: FloatArray) -> None:
        i = int(np.argmin(f))
        state.offer_best(X[i], f[i])
        state.nit += 1
