"""Costs evaluated jointly (their kernel work merged) give, to the last bit, what each
cost gives alone; runs of other objectives and optimizers in one lockstep group too."""

from __future__ import annotations

import importlib
from dataclasses import replace

import numpy as np
import pytest

from deadtime import (
    DE,
    FPA,
    G1,
    G2,
    HBO,
    PSO,
    DeadtimeError,
    Objective,
    RandomSearch,
    Scenario,
    get_plant,
    make_structure,
)
from deadtime.cost import BatchCost
from deadtime.cost.delay_range import DelayRobustness
from deadtime.cost.joint import JointEvaluation
from deadtime.cost.robust import GuaranteedRobustCost
from deadtime.delay.profiles import ConstantDelay
from deadtime.simulate.simulator import Abandon, DelayLanes, Simulator
from deadtime.tuning import tune, tune_many

SHORT = Scenario(t_final=30.0, dt=0.02, disturbance_time=15.0)
SINE = ("sine:mean=100%,amplitude=10%,period=20",)
simulator_module = importlib.import_module("deadtime.simulate.simulator")


def _kernel_calls(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """Count the kernel's batch calls (each entry: the rows of one call)."""
    calls: list[int] = []
    original = simulator_module.run_batch

    def counted(law, *args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(law.shape[0])
        return original(law, *args, **kwargs)

    monkeypatch.setattr(simulator_module, "run_batch", counted)
    return calls


def test_rows_with_their_own_abandoning_terms_equal_their_own_calls() -> None:
    # one kernel call, rows with different running-cost terms (another weight, another
    # number of terms, padded with weight 0) and delays: each row stops where its own
    # call stops it, and its integrals are the same to the last bit
    structure = make_structure("msp-pipd")
    sims = [Simulator(G2, structure, replace(SHORT, plant_delay=ConstantDelay(d)))
            for d in (5.0, 4.2, 5.9)]
    lanes = DelayLanes(tuple(sims))
    rng = np.random.default_rng(3)
    low, high = np.array(structure.bounds).T
    n = 21
    full = structure.expand(low + (high - low) * rng.random((n, len(low))))
    which = np.arange(n) % 3
    terms = [(np.array([0, 4]), np.array([10.0, 1.0])), (np.array([0, 4]), np.array([1.0, 1.0])),
             (np.array([1, 0, 4]), np.array([2.0, 1.0, 0.5]))]
    kind = rng.integers(0, 3, n)
    exact = np.array([lanes.run(full[i:i + 1], which[i:i + 1]).acc[0, terms[kind[i]][0]]
                      @ terms[kind[i]][1] for i in range(n)])
    thresholds = exact * np.where(rng.random(n) < 0.5, 0.5, 2.0)
    columns = np.zeros((n, 3), dtype=np.int64)
    weights = np.zeros((n, 3))
    for i in range(n):
        c, w = terms[kind[i]]
        columns[i, :len(c)], weights[i, :len(w)] = c, w
    out = lanes.run(full, which, Abandon(thresholds, columns, weights))
    for i in range(n):
        c, w = terms[kind[i]]
        alone = sims[which[i]].run(full[i:i + 1], abandon=Abandon(thresholds[i:i + 1], c, w))
        np.testing.assert_array_equal(out.acc[i], alone.acc[0], err_msg=f"row {i}")
        assert out.stop_step[i] == alone.stop_step[0] and out.div_step[i] == alone.div_step[0]
    assert np.any(out.stop_step >= 0) and np.any(out.stop_step < 0)


def _costs() -> list[object]:
    msp = make_structure("msp-pipd")
    return [
        BatchCost(G2, msp, SHORT, Objective.paper(1, 1)),
        BatchCost(G2, msp, SHORT, Objective.paper(10, 1)),
        BatchCost(G2, msp, SHORT, Objective({"ise": 3.0, "iae": 1.0, "iau": 0.5})),
        GuaranteedRobustCost(G2, msp, SHORT, Objective.paper(10, 1, DelayRobustness(-0.1, 0.1))),
        GuaranteedRobustCost(G2, msp, SHORT, Objective.paper(10, 1, DelayRobustness(
            -0.2, 0.2, profiles=SINE))),
        BatchCost(G1, msp, SHORT, Objective.paper(10, 1)),  # another plant: its own family
    ]


def test_costs_evaluated_jointly_equal_each_cost_alone(
        monkeypatch: pytest.MonkeyPatch) -> None:
    costs = _costs()
    rng = np.random.default_rng(8)
    low, high = np.array(costs[0].bounds).T  # type: ignore[attr-defined]
    items = []
    for k, cost in enumerate(costs):
        x = low + (high - low) * rng.random((3 + k % 3, len(low))) ** 2
        alone = cost(x)  # type: ignore[operator]
        finite = np.isfinite(alone)
        thresholds = None if k == 2 else np.where(rng.random(len(x)) < 0.5, np.inf,
                                                  np.quantile(alone[finite], 0.5))
        items.append((cost, x, thresholds))
    reference = [cost(x, thr) if thr is not None else cost(x)  # type: ignore[operator]
                 for cost, x, thr in items]
    calls = _kernel_calls(monkeypatch)
    for cost, x, thr in items:
        cost(x, thr) if thr is not None else cost(x)  # type: ignore[operator]
    separate = len(calls)
    calls.clear()
    joint = JointEvaluation()(items)
    for k, (ref, got) in enumerate(zip(reference, joint, strict=True)):
        np.testing.assert_array_equal(got, ref, err_msg=f"cost {k}")
    assert 0 < len(calls) < separate  # merged: fewer kernel calls than one per cost


ONE_OF_EACH = [HBO(pop_size=6), FPA(pop_size=6, preset="paper"), PSO(pop_size=6),
               DE(pop_size=6), RandomSearch(pop_size=6), HBO(pop_size=6, preset="paper")]


@pytest.mark.parametrize("loop", ["MSP on G2", "MSP on an unstable plant"])
def test_a_group_of_other_objectives_and_optimizers_equals_each_run_alone(loop: str) -> None:
    if loop == "MSP on G2":
        plant, structure, scenario = G2, make_structure("msp-pipd"), SHORT
    else:  # many candidates diverge; the robust runs may find nothing covering the range
        plant = get_plant("exp(-0.5s)/(s-1)")
        structure = make_structure("msp-pipd", derivative="filtered",
                                   bounds_override={"Kc2": (0.0, 3.0)})
        scenario = replace(SHORT, divergence_bound=50.0)
    objectives = [Objective.paper(1, 1), Objective.paper(10, 1),
                  Objective.paper(10, 1, DelayRobustness(-0.1, 0.1)),
                  Objective.paper(10, 1, DelayRobustness(-0.2, 0.2, profiles=SINE))]
    runs = [(ONE_OF_EACH[k % len(ONE_OF_EACH)], objectives[k % len(objectives)], 100 + k)
            for k in range(10)]
    together = tune_many(plant, structure, [r[0] for r in runs], [r[2] for r in runs],
                         scenario=scenario, objective=[r[1] for r in runs], max_iter=3)
    for (optimizer, objective, seed), result in zip(runs, together, strict=True):
        try:
            alone = tune(plant, structure, optimizer, scenario=scenario, objective=objective,
                         max_iter=3, seed=seed)
        except DeadtimeError as exc:
            assert isinstance(result, DeadtimeError) and str(result) == str(exc)
            continue
        assert not isinstance(result, DeadtimeError)
        a, b = result.optimization, alone.optimization
        assert np.array_equal(a.x, b.x) and a.fun == b.fun and a.nfev == b.nfev
        for field in ("nit", "nfev", "best"):
            assert np.array_equal(getattr(a.history, field), getattr(b.history, field))
        assert result.gains == alone.gains


def test_an_objective_the_loop_cannot_have_fails_only_its_own_runs() -> None:
    # an ideal derivative on a first-order plant makes the loop neutral: no delay range
    # can be guaranteed, but the nominal runs of the same group still tune
    plant = get_plant("exp(-0.5s)/(s-1)")
    structure = make_structure("msp-pipd", bounds_override={"Kc2": (0.0, 3.0)})
    robust = Objective.paper(10, 1, DelayRobustness(-0.1, 0.1))
    out = tune_many(plant, structure, HBO(pop_size=4), [1, 2, 3], scenario=SHORT,
                    objective=[Objective.paper(10, 1), robust, Objective.paper(10, 1)],
                    max_iter=2)
    assert isinstance(out[1], DeadtimeError) and "neutral" in str(out[1])
    for i in (0, 2):
        alone = tune(plant, structure, HBO(pop_size=4), scenario=SHORT,
                     objective=Objective.paper(10, 1), max_iter=2, seed=i + 1)
        assert not isinstance(out[i], DeadtimeError) and out[i].gains == alone.gains


def test_a_group_needs_one_objective_and_optimizer_per_seed() -> None:
    with pytest.raises(DeadtimeError, match="one of the objectives per seed"):
        tune_many(G2, make_structure("pipd"), HBO(pop_size=4), [1, 2],
                  objective=[Objective.paper()], max_iter=1)
    with pytest.raises(DeadtimeError, match="one of the optimizers per seed"):
        tune_many(G2, make_structure("pipd"), [HBO(pop_size=4)], [1, 2], max_iter=1)
