"""Flower Pollination Algorithm (FPA).

References:
    X.-S. Yang, "Flower pollination algorithm for global optimization",
    Unconventional Computation and Natural Computation (UCNC 2012), LNCS 7445,
    pp. 240–249. Canonical form = Yang's MATLAB ``fpa_demo.m``.
    Lévy steps: R. N. Mantegna, "Fast, accurate algorithm for numerical
    simulation of Lévy stable stochastic processes", Phys. Rev. E 49, 1994.
    Paper variant: the seed paper §4.1, eqs. (8)–(10) and Table 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from deadtime import portable
from deadtime.errors import DeadtimeError
from deadtime.optimize.base import (
    FloatArray,
    Memory,
    Optimizer,
    State,
    check_choice,
    check_probability,
)

# Mantegna (1994) states his algorithm for 0.3 ≤ β ≤ 1.99; at β = 2, sin(πβ/2) = 0
# makes σ_u = 0 and every Lévy move a no-op.
BETA_RANGE = (0.3, 1.99)


def mantegna_sigma(beta: float) -> float:
    """σ_u of Mantegna's algorithm: (Γ(1+β) sin(πβ/2) / (Γ((1+β)/2) β 2^{(β−1)/2}))^{1/β}."""
    num = math.gamma(1.0 + beta) * math.sin(math.pi * beta / 2.0)
    den = math.gamma((1.0 + beta) / 2.0) * beta * 2.0 ** ((beta - 1.0) / 2.0)
    return float((num / den) ** (1.0 / beta))


def levy_steps(rng: np.random.Generator, shape: tuple[int, ...], beta: float) -> FloatArray:
    """Mantegna Lévy steps u/|v|^{1/β}, u ~ N(0, σ_u²), v ~ N(0, 1)."""
    u = rng.standard_normal(shape) * mantegna_sigma(beta)
    v = rng.standard_normal(shape)
    # the C library's pow per element: numpy's is SVML's on AVX-512 CPUs (other bits)
    return np.asarray(u / portable.power(np.abs(v), 1.0 / beta), dtype=float)


def _move(x: FloatArray, best: FloatArray, base: FloatArray, xj: FloatArray,
          xk: FloatArray, is_global: bool, step: FloatArray, eps: float, lower: FloatArray,
          upper: FloatArray) -> FloatArray:
    """Global x + L ⊙ (x − g*) or local base + ε(x_j − x_k), then the clip to the box.
    Plain Python on floats (a handful of gains: a few microseconds, nothing to
    compile), IEEE double operations in the written order."""
    x, best, base, xj, xk = x.tolist(), best.tolist(), base.tolist(), xj.tolist(), xk.tolist()
    step, lower, upper = step.tolist(), lower.tolist(), upper.tolist()
    out = []
    for a in range(len(x)):
        if is_global:
            v = x[a] + step[a] * (x[a] - best[a])
        else:
            v = base[a] + eps * (xj[a] - xk[a])
        out.append(min(max(v, lower[a]), upper[a]))
    return np.array(out)


@dataclass
class FlowerMemory(Memory):
    """FPA's state between steps: each flower's previous proposal (the local move's base
    in the authors' code), and one iteration's draws (global or local per flower, Lévy
    steps, ε, the two partner flowers j ≠ k)."""

    previous: FloatArray
    pollinate_globally: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    steps: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    eps: FloatArray = field(default_factory=lambda: np.zeros(0))
    j: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    k: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _flowers(state: State) -> FlowerMemory:
    memory = state.memory
    assert isinstance(memory, FlowerMemory)
    return memory


@dataclass(frozen=True)
class FPA(Optimizer):
    """Flower Pollination Algorithm.

    Canonical (defaults) = Yang's ``fpa_demo.m``: for each flower i, a global
    move x_i + L ⊙ (x_i − g*) with L = 0.01·Lévy(β = 1.5) **when rand > p**
    (p = 0.8, so 20 % global moves, although the paper's pseudocode says
    rand < p), else a local move S_i + ε(x_j − x_k) added to the flower's
    previous candidate S_i, ε ~ U(0, 1), j, k two distinct random flowers;
    clip to the box; greedy replacement with ≤; g* updated at once.

    Attributes:
        switch_probability: p.
        global_when: "above" (rand > p → global, Yang's code) or "below"
            (rand < p → global, the pseudocode and the seed paper).
        levy_scale: factor on the Lévy step (0.01 in the code).
        beta: Lévy exponent.
        local_base: "previous" (the flower's previous candidate S_i, the code)
            or "current" (the current solution x_i, the pseudocode).
        update: "sequential" (canonical) or "generational" (all N moves from
            one snapshot, evaluated in one call).
        preset: None, or "paper" for the seed paper's Table 1: p = 0.25 with
            rand < p → global, local moves on the current solution, and its
            "step size σ = 1" read as the Lévy scale (taken literally,
            x + 1·(g* − x) would copy g*).
    """

    switch_probability: float = 0.8
    global_when: Literal["above", "below"] = "above"
    levy_scale: float = 0.01
    beta: float = 1.5
    local_base: Literal["previous", "current"] = "previous"
    update: Literal["sequential", "generational"] = "sequential"
    preset: Literal["paper"] | None = None

    name: ClassVar[str] = "FPA"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.preset is not None:
            check_choice(self.name, "preset", self.preset, ("paper",))
            object.__setattr__(self, "switch_probability", 0.25)
            object.__setattr__(self, "global_when", "below")
            object.__setattr__(self, "levy_scale", 1.0)
            object.__setattr__(self, "local_base", "current")
        check_probability(self.name, "switch_probability", self.switch_probability)
        check_choice(self.name, "global_when", self.global_when, ("above", "below"))
        check_choice(self.name, "local_base", self.local_base, ("previous", "current"))
        check_choice(self.name, "update", self.update, ("sequential", "generational"))
        if not (math.isfinite(self.levy_scale) and self.levy_scale > 0):
            raise DeadtimeError(f"FPA: levy_scale must be finite and > 0, got {self.levy_scale!r}")
        if not (BETA_RANGE[0] <= self.beta <= BETA_RANGE[1]):
            raise DeadtimeError(f"FPA: beta must be in [{BETA_RANGE[0]}, {BETA_RANGE[1]}] "
                                f"(Mantegna's algorithm; at 2 every Lévy step is 0), "
                                f"got {self.beta!r}")

    def _initialize(self, state: State) -> None:
        super()._initialize(state)
        state.memory = FlowerMemory(state.X.copy())
        state.cursor = 0

    def _draw_iteration(self, state: State) -> None:
        """One iteration's random numbers at once: switch draws, Lévy steps, ε, partners."""
        n, rng, ex = self.pop_size, state.rng, _flowers(state)
        draw = rng.random(n)
        ex.pollinate_globally = draw > self.switch_probability \
            if self.global_when == "above" else draw < self.switch_probability
        ex.steps = self.levy_scale * levy_steps(rng, (n, state.dim), self.beta)
        ex.eps = rng.random(n)
        # Two distinct random flowers per move (randperm(n)(1:2) in the code).
        j = rng.integers(0, n, n)
        k = rng.integers(0, n - 1, n)
        ex.j, ex.k = j, k + (k >= j)

    def _move(self, state: State, i: int) -> FloatArray:
        ex = _flowers(state)
        x = state.X[i]
        base = ex.previous[i] if self.local_base == "previous" else x
        new: FloatArray = _move(
            x, state.best_x, base, state.X[ex.j[i]], state.X[ex.k[i]],
            bool(ex.pollinate_globally[i]), ex.steps[i], float(ex.eps[i]), state.lower,
            state.upper,
        )
        ex.previous[i] = new
        return new

    def _accept(self, state: State, i: int, x: FloatArray, f: float) -> None:
        if f <= state.F[i]:
            state.X[i] = x
            state.F[i] = f
        state.offer_best(x, f, ties=True)

    def _ask(self, state: State) -> FloatArray:
        if self.update == "sequential":
            if state.cursor == 0:
                self._draw_iteration(state)
            return self._move(state, state.cursor)[None, :]
        self._draw_iteration(state)
        return np.array([self._move(state, i) for i in range(self.pop_size)])

    def _thresholds(self, state: State, X: FloatArray) -> FloatArray:
        """A flower replaces its solution when not worse (≤), and g* is at most that."""
        if self.update == "sequential":
            return np.array([state.F[state.cursor]])
        return state.F.copy()

    def _tell(self, state: State, X: FloatArray, f: FloatArray) -> None:
        if self.update == "sequential":
            self._accept(state, state.cursor, X[0], float(f[0]))
            state.next_agent(self.pop_size)
            return
        for i in range(self.pop_size):
            self._accept(state, i, X[i], float(f[i]))
        state.nit += 1

