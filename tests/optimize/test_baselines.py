"""Baselines: DE against scipy's, and every optimizer against random search."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import differential_evolution
from scipy.stats import mannwhitneyu

from deadtime.optimize import DE, FPA, HBO, PSO, RandomSearch, minimize
from tests.optimize.problems import rastrigin_unshifted, sphere


@pytest.mark.slow
@pytest.mark.ci_sample
def test_de_matches_scipy_rand1bin_on_the_same_budget() -> None:
    bounds = [(-5.0, 5.0)] * 4
    ours, theirs = [], []
    for seed in range(30):
        ours.append(minimize(sphere, DE(mutation=0.8, crossover=0.9), bounds=bounds,
                             max_iter=30, seed=seed).fun)
        init = np.random.default_rng(500 + seed).uniform(-5.0, 5.0, (25, 4))
        res = differential_evolution(
            lambda x: float(sphere(x[None, :])[0]), bounds, strategy="rand1bin",
            maxiter=30, popsize=25, init=init, mutation=0.8, recombination=0.9, tol=0,
            polish=False, seed=500 + seed,
        )
        theirs.append(res.fun)
    assert mannwhitneyu(ours, theirs).pvalue > 0.01
    assert np.median(ours) < 1.0


def _median_best(opt, budget: int) -> float:
    bounds = [(-5.12, 5.12)] * 10
    return float(np.median([minimize(rastrigin_unshifted, opt, bounds=bounds, budget=budget,
                                     seed=s).fun for s in range(30)]))


@pytest.mark.slow
@pytest.mark.parametrize(
    "opt", [HBO(), HBO(preset="paper"), HBO(update="generational"), FPA(preset="paper"), PSO(),
            DE()], ids=lambda o: f"{o.name}-{o.describe().get('preset') or 'canonical'}")
def test_optimizers_beat_random_search_on_rastrigin_10d(opt) -> None:
    budget = 750  # the paper's 25 × 30
    assert _median_best(opt, budget) < _median_best(RandomSearch(), budget)


@pytest.mark.slow
def test_canonical_fpa_beats_random_search_given_a_larger_budget() -> None:
    # At 750 evaluations Yang's canonical FPA (80 % local moves, Lévy scale 0.01) does
    # not beat random search on 10-D Rastrigin: median 93.6 vs 89.2 here, and the port
    # of fpa_demo.m in tests/optimize/reference_ports.py gives 94.9, so it is the
    # algorithm, not this implementation. With 2500 evaluations it does (67 vs 79).
    assert _median_best(FPA(), 2500) < _median_best(RandomSearch(), 2500)
