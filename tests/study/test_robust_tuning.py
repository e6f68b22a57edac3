"""Robust tuning with a guarantee: the controllers it returns hold up where they should."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deadtime import G1, G2, G3, HBO, Objective, Scenario, make_structure, tune
from deadtime.analysis import stability_interval
from deadtime.cost import BatchCost
from deadtime.cost.delay_range import DelayRobustness
from deadtime.delay import ConstantDelay, RandomWalkDelay, SineDelay
from deadtime.simulate import simulate


def _check(plant, seed: int) -> float:
    """Tune MSP + PI-PD for ±20 %; check the guarantee; return its nominal F."""
    structure = make_structure("msp-pipd")
    objective = Objective.paper(10.0, 1.0, DelayRobustness(-0.2, 0.2))
    result = tune(plant, structure, HBO(), max_iter=30, seed=seed, objective=objective)
    low, high = 0.8 * plant.delay, 1.2 * plant.delay
    assert stability_interval(plant, structure, result.gains).covers(low, high)
    free = structure.free_from_mapping(result.gains)
    weights = Objective.paper(10.0, 1.0)
    nominal = float(BatchCost(plant, structure, Scenario(), weights)(free)[0])
    # F on 41 delays of the range, not the tuning grid: finite, within 2× nominal
    for delay in np.linspace(low, high, 41):
        f = BatchCost(plant, structure, Scenario(plant_delay=ConstantDelay(float(delay))),
                      weights)(free)[0]
        assert math.isfinite(f) and f <= 2.0 * nominal, (plant, seed, delay, f, nominal)
    # delays that move inside the range keep the loop bounded
    for profile in (SineDelay(mean=plant.delay, amplitude=0.2 * plant.delay, period=10.0),
                    RandomWalkDelay(start=plant.delay, step=0.05 * plant.delay,
                                    low=low, high=high, seed=seed)):
        run = simulate(plant, make_structure("msp-pipd", model_plant=plant), result.gains,
                       Scenario(plant_delay=profile))
        assert not run.diverged[0]
        assert np.abs(run.e[0, (run.t >= 20.0) & (run.t < 50.0)]).max() < 0.2
    return nominal


@pytest.mark.slow
@pytest.mark.ci_sample
def test_robust_tuning_on_g2_covers_the_range_and_holds_up_between_grid_points() -> None:
    for seed in range(3):
        _check(G2, seed)


@pytest.mark.slow
@pytest.mark.parametrize("plant", [G1, G2, G3], ids=["G1", "G2", "G3"])
def test_robust_tuning_on_every_paper_plant_with_ten_seeds(plant) -> None:
    prices = []
    for seed in range(10):
        nominal = _check(plant, seed)
        plain = tune(plant, make_structure("msp-pipd"), HBO(), max_iter=30, seed=seed,
                     objective=Objective.paper(10.0, 1.0))
        prices.append(nominal / plain.fun - 1.0)
    assert 0.0 < np.median(prices) < 0.5  # robustness costs something, not everything
