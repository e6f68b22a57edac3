"""Heap-Based Optimizer (HBO).

References:
    Q. Askari, M. Saeed, I. Younas, "Heap-based optimizer inspired by corporate
    rank hierarchy for global optimization", Expert Systems with Applications
    161:113702, 2020 (eqs. 1–13 there). Canonical form = the authors' MATLAB
    ``HBO.m`` and ``colleaguesLimitsGenerator.m``.
    Paper variant: the seed paper §4.2, eqs. (11)–(18).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar, Literal

import numpy as np

from deadtime.errors import DeadtimeError
from deadtime.optimize.base import FloatArray, Memory, Optimizer, State, check_choice

GammaForm = Literal["code", "formula", "linear"]


def hbo_gamma(it: int, max_iter: int, form: GammaForm = "code") -> float:
    """γ at iteration ``it`` (1-based) of ``max_iter``.

    ``"code"``: γ = |2 − (mod(it, T/C) + 1)/(T/4C)|, C = floor(T/25), as in HBO.m
    (γ ≡ 2 when C = 0, i.e. T < 25, which is what MATLAB's inf arithmetic gives).
    ``"formula"``: the HBO paper's eq. without the +1.
    ``"linear"``: γ = 2 − it/T (the seed paper's eq. 13).
    """
    if form == "linear":
        return 2.0 - it / max_iter
    cycles = max_iter // 25
    if cycles == 0:
        return 2.0
    per_cycle = max_iter / cycles
    quarter = per_cycle / 4.0
    shift = 1.0 if form == "code" else 0.0
    return abs(2.0 - (math.fmod(it, per_cycle) + shift) / quarter)


def heap_parent(node: int, degree: int) -> int:
    """0-based parent of ``node`` in a ``degree``-ary heap."""
    return (node - 1) // degree


def colleague_range(node: int, degree: int, size: int) -> tuple[int, int]:
    """0-based inclusive range of the nodes on ``node``'s heap level (capped at size − 1)."""
    level, first = 0, 0
    width = 1
    while first + width <= node:
        first += width
        width *= degree
        level += 1
    return first, min(first + width - 1, size - 1)


def _move(x: FloatArray, boss: FloatArray, mate: FloatArray, centre_on_mate: bool,
          r: FloatArray, lam: FloatArray, gamma: float, p1: float, p2: float,
          lower: FloatArray, upper: FloatArray) -> FloatArray:
    """HBO.m's per-dimension update of one agent, then the clip to the box.

    r < p1: keep x_j; r < p2: learn from the boss; else learn from the colleague
    (centred on it when it is fitter). ``mate`` is None-like (size 0) when the
    agent has no colleague, and the boss rule then covers r ≥ p1. Plain Python on
    floats (a handful of gains: a few microseconds, nothing to compile), IEEE double
    operations in the written order.
    """
    x, boss, r, lam = x.tolist(), boss.tolist(), r.tolist(), lam.tolist()
    lower, upper = lower.tolist(), upper.tolist()
    has_mate = mate.shape[0] > 0
    mate = mate.tolist()
    out = []
    for j in range(len(x)):
        v = x[j]
        step = lam[j] * gamma
        if r[j] >= p1:
            if r[j] < p2 or not has_mate:
                v = boss[j] + step * abs(boss[j] - x[j])
            else:
                centre = mate[j] if centre_on_mate else x[j]
                v = centre + step * abs(mate[j] - x[j])
        out.append(min(max(v, lower[j]), upper[j]))
    return np.array(out)


_NO_MATE = np.zeros(0)


@dataclass
class HeapMemory(Memory):
    """HBO's state between steps: the heap (each node's cost and solution index), each
    node's colleague range, the order nodes move in, and one iteration's random
    numbers (r, λ per node and dimension, u per node, γ, p1, p2) with the solutions
    that move (generational updates)."""

    heap_f: FloatArray
    heap_i: np.ndarray
    ranges: list[tuple[int, int]]
    order: list[int]
    r: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    lam: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))
    u: FloatArray = field(default_factory=lambda: np.zeros(0))
    gamma: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    movers: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))


def _heap(state: State) -> HeapMemory:
    memory = state.memory
    assert isinstance(memory, HeapMemory)
    return memory


@dataclass(frozen=True)
class HBO(Optimizer):
    """Heap-Based Optimizer.

    Canonical (defaults) = the authors' ``HBO.m``: a heap of degree 3 over the
    population; node c learns from its boss (heap parent), a random colleague on
    its own heap level, or itself, per dimension with probabilities p1 = 1 − it/T,
    p2 = p1 + (1 − p1)/2; the root is never moved, so each iteration costs N − 1
    evaluations; replacement is strictly greedy and followed by a sift-up.
    A node alone on its level has no colleague (``HBO.m`` loops forever there,
    e.g. N = 2, 5, 14 for D = 3): it learns from its boss instead.

    Attributes:
        degree: heap degree D (≥ 2).
        gamma_form: "code" (HBO.m, with the +1), "formula" (the paper's) or
            "linear" (2 − it/T, the seed paper).
        boss: "parent" (heap parent, canonical) or "best" (global best, seed paper).
        colleagues: "level" (same heap level, canonical) or "any" (any other agent).
        update: "sequential" (each agent sees the heap as the previous one left
            it, canonical) or "generational" (all N − 1 moves from one snapshot,
            evaluated in one call, then applied in the canonical order).
        preset: None, or "paper" for the seed paper's variant (boss = global best,
            γ = 2 − k/T, colleague = any other agent, every agent moves).
    """

    degree: int = 3
    gamma_form: GammaForm = "code"
    boss: Literal["parent", "best"] = "parent"
    colleagues: Literal["level", "any"] = "level"
    update: Literal["sequential", "generational"] = "sequential"
    preset: Literal["paper"] | None = None

    name: ClassVar[str] = "HBO"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.preset is not None:
            check_choice(self.name, "preset", self.preset, ("paper",))
            object.__setattr__(self, "gamma_form", "linear")
            object.__setattr__(self, "boss", "best")
            object.__setattr__(self, "colleagues", "any")
        if not isinstance(self.degree, int) or self.degree < 2:
            raise DeadtimeError(f"HBO: degree must be an int >= 2, got {self.degree!r}")
        check_choice(self.name, "gamma_form", self.gamma_form, ("code", "formula", "linear"))
        check_choice(self.name, "boss", self.boss, ("parent", "best"))
        check_choice(self.name, "colleagues", self.colleagues, ("level", "any"))
        check_choice(self.name, "update", self.update, ("sequential", "generational"))

    @property
    def moves_root(self) -> bool:
        """In the seed paper's variant every agent moves (the boss is the global best)."""
        return self.boss == "best"

    def evaluations_per_iteration(self) -> int:
        return self.pop_size if self.moves_root else self.pop_size - 1

    # ------------------------------------------------------------------ state
    def _initialize(self, state: State) -> None:
        n = self.pop_size
        heap_f = np.full(n, np.inf)
        heap_i = np.zeros(n, dtype=np.int64)
        for c in range(n):  # insert one by one, as HBO.m builds its heap
            heap_f[c], heap_i[c] = state.F[c], c
            self._sift_up(heap_f, heap_i, c)
            state.offer_best(state.X[c], state.F[c], ties=True)
        ranges = [colleague_range(c, self.degree, n) for c in range(n)]
        state.memory = HeapMemory(heap_f, heap_i, ranges, self._order())
        state.cursor = 0

    def _order(self) -> list[int]:
        """Nodes in the order they move within an iteration (HBO.m: c = N..2)."""
        last = 0 if self.moves_root else 1
        return list(range(self.pop_size - 1, last - 1, -1))

    def _sift_up(self, heap_f: FloatArray, heap_i: np.ndarray, node: int) -> None:
        t = node
        while t > 0:
            parent = heap_parent(t, self.degree)
            if heap_f[t] >= heap_f[parent]:
                break
            heap_f[t], heap_f[parent] = heap_f[parent], heap_f[t]
            heap_i[t], heap_i[parent] = heap_i[parent], heap_i[t]
            t = parent

    # ------------------------------------------------------------------ moves
    def _draw_colleague(self, state: State, node: int) -> int:
        """A heap node other than ``node``, uniform over its candidates; −1 when there is none."""
        if self.colleagues == "any":
            low, high = 0, self.pop_size - 1
        else:
            low, high = _heap(state).ranges[node]
        if high <= low:
            return -1
        # uniform over [low, high] minus ``node``: draw from high − low values, skip ``node``
        pick = low + min(int(_heap(state).u[node] * (high - low)), high - low - 1)
        return pick + 1 if pick >= node else pick

    def _draw_iteration(self, state: State) -> None:
        """All random numbers of one iteration at once (r, λ per node and dimension)."""
        n, d = self.pop_size, state.dim
        it, T = state.nit + 1, state.max_iter
        p1 = 1.0 - it / T
        ex = _heap(state)
        ex.gamma = hbo_gamma(it, T, self.gamma_form)
        ex.r = state.rng.random((n, d))
        ex.lam = 2.0 * state.rng.random((n, d)) - 1.0
        ex.u = state.rng.random(n)
        ex.p1, ex.p2 = p1, p1 + (1.0 - p1) / 2.0

    def _move(self, state: State, node: int) -> FloatArray:
        """The new position proposed for heap node ``node`` (HBO.m's position update)."""
        ex = _heap(state)
        heap_f, heap_i = ex.heap_f, ex.heap_i
        x = state.X[heap_i[node]]
        boss = state.best_x if self.boss == "best" else \
            state.X[heap_i[heap_parent(node, self.degree)]]
        mate = self._draw_colleague(state, node)
        mate_x = state.X[heap_i[mate]] if mate >= 0 else _NO_MATE
        fitter = mate >= 0 and heap_f[mate] < heap_f[node]
        out: FloatArray = _move(x, boss, mate_x, fitter, ex.r[node], ex.lam[node],
                                ex.gamma, ex.p1, ex.p2, state.lower, state.upper)
        return out

    def _accept(self, state: State, node: int, x: FloatArray, f: float) -> None:
        heap_f, heap_i = _heap(state).heap_f, _heap(state).heap_i
        if f < heap_f[node]:
            heap_f[node] = f
            state.X[heap_i[node]] = x
            state.F[heap_i[node]] = f
        state.offer_best(x, f)
        self._sift_up(heap_f, heap_i, node)

    # ------------------------------------------------------------------ ask / tell
    def _ask(self, state: State) -> FloatArray:
        ex = _heap(state)
        order = ex.order
        if self.update == "sequential":
            if state.cursor == 0:
                self._draw_iteration(state)
            return self._move(state, order[state.cursor])[None, :]
        self._draw_iteration(state)
        # Remember whose move each row is: sift-ups during tell reorder the heap.
        ex.movers = ex.heap_i[order].copy()
        return np.array([self._move(state, node) for node in order])

    def _thresholds(self, state: State, X: FloatArray) -> FloatArray:
        """A move replaces its node's solution only if strictly better than it, and then
        it is not the best so far either (the best is at most the node's value)."""
        ex = _heap(state)
        if self.update == "sequential":
            return np.array([ex.heap_f[ex.order[state.cursor]]])
        return np.array([ex.heap_f[node] for node in ex.order])

    def _tell(self, state: State, X: FloatArray, f: FloatArray) -> None:
        ex = _heap(state)
        order = ex.order
        if self.update == "sequential":
            self._accept(state, order[state.cursor], X[0], float(f[0]))
            state.next_agent(len(order))
            return
        heap_i = ex.heap_i
        for solution, x, value in zip(ex.movers, X, f, strict=True):
            node = int(np.flatnonzero(heap_i == solution)[0])
            self._accept(state, node, x, float(value))
        state.nit += 1

