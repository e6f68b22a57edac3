"""Mechanics of the optimizers: heap, schedules, Lévy steps, budgets, seeds, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deadtime.optimize import (
    DE,
    FPA,
    HBO,
    PSO,
    RandomSearch,
    colleague_range,
    hbo_gamma,
    heap_parent,
    levy_steps,
    make_optimizer,
    mantegna_sigma,
    minimize,
)
from tests.optimize.problems import sphere

BOUNDS4 = [(-5.0, 5.0)] * 4
ALL = [HBO(), HBO(preset="paper"), HBO(update="generational"), FPA(), FPA(preset="paper"),
       FPA(update="generational"), PSO(), DE(), RandomSearch()]


def test_boss_and_colleagues_match_hbo_m_for_n25_d3() -> None:
    n, degree = 25, 3
    for c in range(2, n + 1):  # HBO.m's 1-based node c
        assert heap_parent(c - 1, degree) + 1 == (c + 1) // degree
        hi = math.ceil(math.log10(c * degree - c + 1) / math.log10(degree)) - 1
        low = (degree * degree ** (hi - 1) - 1) / (degree - 1) + 1
        high = min((degree * degree**hi - 1) / (degree - 1), n)
        assert colleague_range(c - 1, degree, n) == (round(low) - 1, round(high) - 1)
    assert colleague_range(0, 3, 25) == (0, 0)
    assert colleague_range(24, 3, 25) == (13, 24)


def test_gamma_schedule() -> None:
    gammas = [hbo_gamma(it, 30) for it in range(1, 31)]
    assert gammas[13] == 0.0  # it = 14: (14 + 1)/7.5 = 2
    assert gammas[0] == pytest.approx(abs(2 - 2 / 7.5))
    assert all(hbo_gamma(it, 20) == 2.0 for it in range(1, 21))  # T < 25: no cycle
    assert hbo_gamma(5, 50) == pytest.approx(abs(2 - 6 / 6.25))  # two cycles of 25
    assert hbo_gamma(14, 30, "formula") == pytest.approx(abs(2 - 14 / 7.5))
    assert hbo_gamma(15, 30, "linear") == 1.5


def test_levy_sigma_and_distribution() -> None:
    assert mantegna_sigma(1.5) == pytest.approx(0.6966, abs=5e-5)
    steps = levy_steps(np.random.default_rng(0), (200_000,), 1.5)
    # Symmetric and heavy-tailed: median |step| ≈ 0.6966·median|N|/median|N|^{2/3}.
    assert abs(np.median(steps)) < 0.01
    assert np.mean(np.abs(steps) > 10) > 1e-3  # far heavier tail than a Gaussian


@pytest.mark.parametrize("n", [25, 5, 14, 2])
def test_heap_invariant_after_every_replacement(n: int) -> None:
    # n = 5, 14, 2 have a last heap level with one node: no colleague, no hang.
    opt = HBO(pop_size=n)
    state = opt.start(np.full(4, -5.0), np.full(4, 5.0), 30, np.random.default_rng(3))
    while not state.done:
        x = opt.ask(state)
        opt.tell(state, x, sphere(x))
        if state.initialized:
            heap_f, heap_i = state.memory.heap_f, state.memory.heap_i
            assert sorted(heap_i) == list(range(n))
            np.testing.assert_array_equal(heap_f, state.F[heap_i])
            for c in range(1, n):
                assert heap_f[heap_parent(c, 3)] <= heap_f[c]
            assert state.best_f == heap_f[0] == state.F.min()


def test_budget_accounting() -> None:
    res = minimize(sphere, HBO(), bounds=BOUNDS4, max_iter=30, seed=0)
    assert res.nfev == 25 + 24 * 30 and res.nit == 30
    assert list(res.history.nfev[:3]) == [25, 49, 73]
    assert len(res.history.best) == 31
    assert np.all(np.diff(res.history.best) <= 0)
    res = minimize(sphere, HBO(preset="paper"), bounds=BOUNDS4, max_iter=30, seed=0)
    assert res.nfev == 25 + 25 * 30
    for opt in ALL:
        res = minimize(sphere, opt, bounds=BOUNDS4, budget=300, seed=1)
        assert res.nfev <= 300
        assert res.nfev > 300 - opt.evaluations_per_iteration()
    with pytest.raises(ValueError, match="budget"):
        minimize(sphere, HBO(), bounds=BOUNDS4, budget=10)


@pytest.mark.parametrize("opt", ALL, ids=lambda o: f"{o.name}")
def test_same_seed_same_result_and_inside_bounds(opt) -> None:
    seen: list[np.ndarray] = []

    def recording(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return sphere(x)

    bounds = [(-1.0, 2.0), (0.5, 0.7), (-3.0, -2.0), (10.0, 11.0)]
    a = minimize(recording, opt, bounds=bounds, max_iter=10, seed=np.random.SeedSequence(5))
    b = minimize(sphere, opt, bounds=bounds, max_iter=10, seed=np.random.SeedSequence(5))
    assert a.fun == b.fun and np.array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history.best, b.history.best)
    allx = np.vstack(seen)
    low, high = np.array(bounds).T
    assert np.all(allx >= low) and np.all(allx <= high)
    assert sum(len(x) for x in seen) == a.nfev
    c = minimize(sphere, opt, bounds=bounds, max_iter=10, seed=6)
    assert c.fun != a.fun


def test_generational_forms_evaluate_a_whole_population_per_call() -> None:
    sizes: list[int] = []

    def sizing(x: np.ndarray) -> np.ndarray:
        sizes.append(len(x))
        return sphere(x)

    minimize(sizing, HBO(update="generational"), bounds=BOUNDS4, max_iter=3, seed=0)
    assert sizes == [25, 24, 24, 24]
    sizes.clear()
    minimize(sizing, HBO(), bounds=BOUNDS4, max_iter=1, seed=0)
    assert sizes == [25] + [1] * 24


def test_nonfinite_costs_never_crash_a_run() -> None:
    def sometimes_nan(x: np.ndarray) -> np.ndarray:
        f = sphere(x)
        f[x[:, 0] > 1.0] = np.nan
        f[x[:, 1] > 3.0] = np.inf
        return f

    for opt in ALL:
        res = minimize(sometimes_nan, opt, bounds=BOUNDS4, max_iter=5, seed=2)
        assert np.isfinite(res.fun) and res.x[0] <= 1.0
        assert res.nonfinite > 0 and "non-finite" in res.message
    all_nan = minimize(lambda x: np.full(len(x), np.nan), HBO(), bounds=BOUNDS4, max_iter=2)
    assert not all_nan.success and "no candidate" in all_nan.message


def test_callback_sees_every_iteration_and_can_stop() -> None:
    seen: list[int] = []
    res = minimize(sphere, PSO(), bounds=BOUNDS4, max_iter=10, seed=0,
                   callback=lambda info: seen.append(info.nit) or info.nit >= 4)
    assert seen == [0, 1, 2, 3, 4]
    assert res.nit == 4 and not res.success and "callback" in res.message


@pytest.mark.parametrize(
    ("make", "fragment"),
    [
        (lambda: HBO(pop_size=1), "pop_size must be >= 2"),
        (lambda: HBO(pop_size=2.5), "pop_size must be an int"),  # type: ignore[arg-type]
        (lambda: HBO(degree=1), "degree"),
        (lambda: HBO(gamma_form="cosine"), "gamma_form"),  # type: ignore[arg-type]
        (lambda: HBO(preset="mealpy"), "preset"),  # type: ignore[arg-type]
        (lambda: FPA(switch_probability=1.5), "switch_probability"),
        (lambda: FPA(levy_scale=0.0), "levy_scale"),
        (lambda: DE(pop_size=3), "pop_size must be >= 4"),
        (lambda: DE(crossover=-0.1), "crossover"),
        (lambda: DE(mutation=3.0), "mutation"),
        # a tuple is a (low, high) dithering pair, nothing else
        (lambda: DE(mutation=(0.5,)), "a \\(low, high\\) pair"),
        (lambda: DE(mutation=(0.5, 0.7, 0.9)), "a \\(low, high\\) pair"),
        (lambda: DE(mutation=(0.9, 0.5)), "low <= high"),
        # at β = 2 Mantegna's σ_u is sin(π)-small: every Lévy move would be a no-op
        (lambda: FPA(beta=2.0), "beta must be in \\[0.3, 1.99\\]"),
        (lambda: FPA(beta=0.1), "beta must be in"),
        (lambda: make_optimizer("pso", inertia="0.7"),
         "option inertia = '0.7' has the wrong type \\(str\\); it takes float"),
        (lambda: make_optimizer("hbo", preset=1), "option preset = 1 has the wrong type"),
        (lambda: make_optimizer("de", mutation="big"), "it takes float or a \\(float, float\\)"),
        (lambda: make_optimizer("hbo", pop=3), "unknown option\\(s\\) \\['pop'\\]"),
        (lambda: PSO(inertia=-1.0), "inertia"),
        (lambda: make_optimizer("cmaes"), "unknown optimizer"),
    ],
)
def test_invalid_hyperparameters_name_the_field(make, fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        make()


def test_the_edges_of_the_valid_ranges_are_accepted() -> None:
    assert FPA(beta=1.99).beta == 1.99 and FPA(beta=0.3).beta == 0.3
    assert mantegna_sigma(1.99) > 0.05  # steps still move at the top of the range
    assert DE(mutation=(0.5, 0.5)).mutation == (0.5, 0.5)
    assert make_optimizer("pso", inertia=1).inertia == 1  # an int where a float is expected


def test_invalid_bounds_and_fun() -> None:
    with pytest.raises(ValueError, match=r"bounds\[1\]"):
        minimize(sphere, PSO(), bounds=[(0, 1), (2, 2)], max_iter=1)
    with pytest.raises(ValueError, match="pairs"):
        minimize(sphere, PSO(), bounds=[1, 2, 3], max_iter=1)
    with pytest.raises(ValueError, match=r"shape \(n,\)"):
        minimize(lambda x: x, PSO(), bounds=BOUNDS4, max_iter=1)
    with pytest.raises(ValueError, match="max_iter"):
        minimize(sphere, PSO(), bounds=BOUNDS4)


def test_presets_set_the_seed_paper_variants() -> None:
    hbo = HBO(preset="paper")
    assert (hbo.boss, hbo.gamma_form, hbo.colleagues) == ("best", "linear", "any")
    fpa = FPA(preset="paper")
    assert (fpa.switch_probability, fpa.global_when, fpa.levy_scale, fpa.local_base) == (
        0.25, "below", 1.0, "current")
    assert make_optimizer("hbo", preset="paper") == hbo
