"""Runs in lockstep give, to the last bit, what each run gives alone."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from deadtime import DE, FPA, G2, HBO, PSO, Objective, RandomSearch, Scenario, make_structure
from deadtime.cost import BatchCost
from deadtime.cost.delay_range import DelayRobustness
from deadtime.cost.robust import GuaranteedRobustCost
from deadtime.optimize import minimize, minimize_many

SHORT = Scenario(t_final=30.0, dt=0.02, disturbance_time=15.0)
OPTIMIZERS = [HBO(pop_size=8), HBO(pop_size=8, preset="paper"), FPA(pop_size=8),
              FPA(pop_size=8, preset="paper"), PSO(pop_size=8), DE(pop_size=8),
              RandomSearch(pop_size=8)]


def _same(a, b) -> None:
    assert np.array_equal(a.x, b.x) and a.fun == b.fun and a.nfev == b.nfev
    assert a.nit == b.nit and a.message == b.message
    for field in ("nit", "nfev", "best"):
        assert np.array_equal(getattr(a.history, field), getattr(b.history, field))


def _costs():
    # the stand-alone PI-PD diverges for most of its box: some runs of a group diverge
    return {"msp": BatchCost(G2, make_structure("msp-pipd"), SHORT, Objective.paper(10, 1)),
            "pipd (diverging)": BatchCost(G2, make_structure("pipd"),
                                          replace(SHORT, divergence_bound=20.0),
                                          Objective.paper(10, 1))}


@pytest.mark.parametrize("optimizer", OPTIMIZERS,
                         ids=[f"{o.name}-{o.describe().get('preset') or 'canonical'}"
                              for o in OPTIMIZERS])
@pytest.mark.parametrize("size", [1, 3, 8])
def test_lockstep_equals_alone(optimizer, size: int) -> None:
    for name, cost in _costs().items():
        seeds = [np.random.SeedSequence(7, spawn_key=(k,)) for k in range(size)]
        penalty = cost.objective.penalty_base(cost.scenario)
        diverged = []

        def watched(x: np.ndarray, cost=cost, penalty=penalty, diverged=diverged) -> np.ndarray:
            f = cost(x)
            diverged.append(int(np.sum(f >= penalty)))
            return f

        together = minimize_many(watched, [optimizer] * size, bounds=cost.bounds, seeds=seeds,
                                 max_iter=4)
        for seed, result in zip(seeds, together, strict=True):
            _same(result, minimize(cost, optimizer, bounds=cost.bounds, seed=seed,
                                   max_iter=4))
        if name.startswith("pipd"):
            assert sum(diverged) > 0  # candidates diverged next to bounded ones


def test_lockstep_with_the_guaranteed_robust_cost() -> None:
    # pre-check and simulations of a candidate do not depend on its neighbours
    cost = GuaranteedRobustCost(G2, make_structure("msp-pipd"), SHORT,
                                Objective.paper(10, 1, DelayRobustness(-0.1, 0.1)))
    seeds = [3, 4, 5]
    together = minimize_many(cost, [HBO(pop_size=6)] * 3, bounds=cost.bounds, seeds=seeds,
                             max_iter=3)
    for seed, result in zip(seeds, together, strict=True):
        _same(result, minimize(cost, HBO(pop_size=6), bounds=cost.bounds, seed=seed,
                               max_iter=3))


def test_lockstep_needs_one_seed_per_run() -> None:
    cost = _costs()["msp"]
    with pytest.raises(ValueError, match="one seed per optimizer"):
        minimize_many(cost, [HBO()] * 2, bounds=cost.bounds, seeds=[1], max_iter=1)
    with pytest.raises(ValueError, match="one function per optimizer"):
        minimize_many([cost], [HBO()] * 2, bounds=cost.bounds, seeds=[1, 2], max_iter=1)


def test_runs_with_their_own_functions_equal_each_alone() -> None:
    # one function per run (other weights): the default evaluator calls each once per
    # step with its own runs' candidates
    costs = [BatchCost(G2, make_structure("msp-pipd"), SHORT, Objective.paper(w, 1))
             for w in (1, 10, 10)]
    seeds = [4, 5, 6]
    together = minimize_many(costs, [HBO(pop_size=6), PSO(pop_size=6), HBO(pop_size=6)],
                             bounds=costs[0].bounds, seeds=seeds, max_iter=3)
    for cost, opt, seed, result in zip(costs, [HBO(pop_size=6), PSO(pop_size=6),
                                               HBO(pop_size=6)], seeds, together, strict=True):
        _same(result, minimize(cost, opt, bounds=cost.bounds, seed=seed, max_iter=3))
