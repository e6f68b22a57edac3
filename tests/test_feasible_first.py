"""Ms-constrained searches start feasible: starting points in ``minimize``, and a
controller known to meet the bound (SIMC's PI detuned along τc) for ``tune``."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G1, G2, G3, DeadtimeError, Objective, make_structure, tune
from deadtime.analysis.sensitivity import max_sensitivity
from deadtime.optimize import HBO, PSO, RandomSearch, minimize
from deadtime.plant import parse_plant
from deadtime.simulate.scenario import Scenario
from deadtime.tuning.feasible import feasible_start, first_order
from deadtime.tuning.tune import tune_many, tuning_cost


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum((x - 0.3) ** 2, axis=1)


def test_a_start_replaces_the_first_member_and_the_rest_is_drawn_as_without_it() -> None:
    seen: list[np.ndarray] = []

    def recording(x: np.ndarray) -> np.ndarray:
        seen.append(x.copy())
        return sphere(x)

    bounds = [(-1.0, 1.0)] * 3
    minimize(recording, RandomSearch(pop_size=6), bounds=bounds, max_iter=1, seed=5)
    plain = seen[0]
    seen.clear()
    minimize(recording, RandomSearch(pop_size=6), bounds=bounds, max_iter=1, seed=5,
             x0=[0.3, 0.3, 7.0])
    started = seen[0]
    assert started[0].tolist() == [0.3, 0.3, 1.0]  # clipped to the box
    assert np.array_equal(started[1:], plain[1:])  # the same random stream for the rest


@pytest.mark.parametrize("optimizer", [HBO(pop_size=8), PSO(pop_size=8), RandomSearch(pop_size=8)])
def test_the_result_is_never_worse_than_the_start(optimizer) -> None:
    start = np.array([0.3, 0.3, 0.31])
    result = minimize(sphere, optimizer, bounds=[(-5.0, 5.0)] * 3, max_iter=2, seed=1,
                      x0=start)
    assert result.fun <= sphere(start[None])[0]


def test_starts_are_checked() -> None:
    with pytest.raises(DeadtimeError, match="x0 must be"):
        minimize(sphere, HBO(pop_size=4), bounds=[(-1.0, 1.0)] * 3, max_iter=1, x0=[0.0, 0.0])
    with pytest.raises(DeadtimeError, match="x0 must be finite"):
        minimize(sphere, HBO(pop_size=4), bounds=[(-1.0, 1.0)] * 3, max_iter=1,
                 x0=[0.0, np.nan, 0.0])


@pytest.mark.parametrize("plant", [G1, G2, G3], ids=["G1", "G2", "G3"])
@pytest.mark.parametrize("key", ["pipd", "pid", "sp-pipd", "msp-pipd"])
@pytest.mark.parametrize("bound", [1.4, 1.6])
def test_the_start_meets_the_bound(plant, key: str, bound: float) -> None:
    structure = make_structure(key)
    cost = tuning_cost(plant, structure, Scenario(), Objective.paper(10.0, 1.0, ms_max=bound))
    start = feasible_start(cost, plant, structure)
    assert start is not None
    full = structure.expand(start)
    ms = float(max_sensitivity(plant, structure, full).ms[0])  # independently of the cost
    assert ms <= bound
    # the most aggressive of the ladder that meets it: not a controller switched off
    assert ms > 1.05


def test_a_search_that_met_no_feasible_controller_now_starts_from_one() -> None:
    # PSO with seed 3 met no PI-PD with Ms <= 1.4 on G1 in 25 x 30 ("the best one found is
    # unstable at the nominal delay"); HBO with seed 0 finds one at Ms 1.361
    objective = Objective.paper(10.0, 1.0, ms_max=1.4)
    result = tune(G1, make_structure("pipd"), PSO(), max_iter=30, seed=3, objective=objective)
    ms = float(max_sensitivity(G1, result.structure,
                               result.structure.gains_from_mapping(result.gains)).ms[0])
    assert ms <= 1.4 + 1e-9
    # run again from the start, and both searches' evaluations counted
    assert result.optimization.nfev == 2 * PSO().evaluations_for(30)
    assert "run again from a controller within the Ms bound" in result.optimization.message
    # in lockstep with a run that needs no second search, each as it is alone
    other = tune(G1, make_structure("pipd"), PSO(), max_iter=30, seed=0, objective=objective)
    both = tune_many(G1, make_structure("pipd"), PSO(), [3, 0], max_iter=30,
                     objective=objective)
    for alone, together in zip((result, other), both, strict=True):
        assert not isinstance(together, DeadtimeError)
        assert together.gains == alone.gains and together.fun == alone.fun
        assert together.optimization.nfev == alone.optimization.nfev


def test_plants_without_a_usable_first_order_model_get_no_start() -> None:
    assert first_order(parse_plant("exp(-1s)/(s-1)")) is None  # unstable
    assert first_order(parse_plant("exp(-1s)/s^2")) is None  # two integrators
    assert first_order(parse_plant("-2*exp(-1s)/(s+1)")) is None  # negative gain
    assert first_order(parse_plant("3*exp(-1s)/(s*(2s+1))")) == ("integrating", 3.0, 0.0, 3.0)
    kind, k, t, delay = first_order(parse_plant("exp(-1s)/((4s+1)(s+1))"))
    assert (kind, k) == ("stable", 1.0) and t == pytest.approx(4.0) and delay == pytest.approx(2.0)


def test_a_bound_out_of_reach_says_so() -> None:
    # an unstable plant has no first-order start; Ms <= 1.4 is out of reach for it
    from deadtime.errors import Infeasible

    with pytest.raises(Infeasible, match="neither does SIMC's PI detuned along its τc"):
        tune(parse_plant("exp(-1s)/(s-1)"), make_structure("pid"), HBO(pop_size=6),
             max_iter=2, seed=0, objective=Objective.paper(10.0, 1.0, ms_max=1.4))
