"""Property-based tests: the parser, the simulator and the optimizers under random input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deadtime import BatchCost, Plant, Scenario, make_structure
from deadtime.cost import Objective
from deadtime.optimize import DE, FPA, HBO, PSO, RandomSearch, minimize
from deadtime.plant import PlantSyntaxError, parse_plant

coef = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


@st.composite
def plants(draw: st.DrawFn) -> Plant:
    n_den = draw(st.integers(1, 4))
    den = [draw(st.floats(0.1, 10.0))] + [draw(coef) for _ in range(n_den)]
    n_num = draw(st.integers(0, n_den))
    num = [draw(coef.filter(lambda v: abs(v) > 1e-6))] + [draw(coef) for _ in range(n_num)]
    delay = draw(st.one_of(st.just(0.0), st.floats(0.0, 50.0)))
    return Plant(tuple(num), tuple(den), delay)


@settings(max_examples=200, deadline=None)
@given(plants())
def test_str_and_parse_round_trip(plant: Plant) -> None:
    assert parse_plant(str(plant)) == plant


@settings(max_examples=400, deadline=500)
@given(st.one_of(st.text(max_size=120),
                 st.binary(max_size=120).map(lambda b: b.decode("latin-1")),
                 st.text(alphabet="s()+-*/^.0123456789e exp", max_size=60)))
def test_any_text_parses_or_raises_the_documented_error(text: str) -> None:
    try:
        plant = parse_plant(text)
    except PlantSyntaxError as exc:
        assert 0 <= exc.position <= len(text)
    except ValueError as exc:  # well formed but not a plant: improper, negative delay …
        assert str(exc)
    else:
        assert isinstance(plant, Plant) and plant.delay >= 0.0


def test_parser_bounds_its_work() -> None:
    with pytest.raises(PlantSyntaxError, match="exponent 99"):
        parse_plant("1/(s+1)^99")
    with pytest.raises(PlantSyntaxError, match="degree"):
        parse_plant("1/((s+1)^40)^40")
    with pytest.raises(PlantSyntaxError, match="degree"):
        parse_plant("(s+1)^30*(s+2)^30")
    with pytest.raises(PlantSyntaxError, match="longer than"):
        parse_plant("s+" * 600 + "1")


@st.composite
def loops(draw: st.DrawFn) -> tuple[Plant, str, np.ndarray, Scenario]:
    order = draw(st.integers(1, 3))
    poles = [draw(st.floats(-3.0, 1.0)) for _ in range(order)]
    den = tuple(np.poly(poles))
    gain = draw(st.floats(0.2, 5.0))
    dt = 0.05
    delay = draw(st.one_of(st.just(0.0), st.integers(0, 100).map(lambda m: m * dt),
                           st.floats(0.0, 100 * dt)))
    plant = Plant((gain,), den, delay)
    structure = draw(st.sampled_from(["pipd", "pid", "sp-pi", "sp-pipd", "msp-pipd"]))
    bounds = make_structure(structure).bounds
    x = np.array([[draw(st.floats(lo, hi)) for lo, hi in bounds]
                  for _ in range(draw(st.integers(1, 20)))])
    return plant, structure, x, Scenario(t_final=20.0, dt=dt, disturbance_time=10.0)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(loops())
def test_simulation_never_returns_nan_and_batches_equal_single_runs(case) -> None:
    import warnings

    plant, key, x, scenario = case
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # classical SP on an unstable draw warns, by design
        cost = BatchCost(plant, make_structure(key), scenario, Objective.paper(1.0, 1.0))
    values = cost(x)
    assert values.shape == (len(x),)
    assert np.all(np.isfinite(values))
    metrics = cost.metrics(x)
    base = Objective.paper(1.0, 1.0).penalty_base(scenario)
    assert np.all(values[metrics.diverged] >= base)
    assert np.all(values[~metrics.diverged] < base)
    single = np.array([cost(x[i:i + 1])[0] for i in range(len(x))])
    np.testing.assert_array_equal(values, single)


@settings(max_examples=60, deadline=None)
@given(st.sampled_from([HBO, FPA, PSO, DE, RandomSearch]),
       st.lists(st.tuples(st.floats(-1e3, 1e3), st.floats(1e-3, 1e3)), min_size=1, max_size=6),
       st.integers(4, 12), st.integers(12, 200), st.integers(0, 2**32 - 1))
def test_optimizers_stay_in_bounds_and_budget(cls, boxes, pop, budget, seed) -> None:
    bounds = [(lo, lo + width) for lo, width in boxes]
    low, high = np.array(bounds).T
    seen = []

    def fun(x: np.ndarray) -> np.ndarray:
        seen.append(x)
        return np.sum(np.sin(x) * x, axis=1)

    opt = cls(pop_size=pop)
    if budget < opt.initial_evaluations():
        with pytest.raises(ValueError, match="budget"):
            minimize(fun, opt, bounds=bounds, budget=budget, seed=seed)
        return
    res = minimize(fun, opt, bounds=bounds, budget=budget, seed=seed)
    allx = np.vstack(seen)
    assert np.all(allx >= low) and np.all(allx <= high)
    assert res.nfev == len(allx) <= budget
    assert math.isfinite(res.fun) and np.all(res.x >= low) and np.all(res.x <= high)
