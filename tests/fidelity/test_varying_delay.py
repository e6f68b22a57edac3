"""Time-varying plant delay: accuracy against a 100× finer run, and the constant limit."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G2, ModifiedSmithPredictor, OpenLoop, Scenario, simulate
from deadtime.delay import RandomWalkDelay, SineDelay, StepsDelay

GAINS = {"Kp1": 1.0, "Ki": 0.2, "Kd": 1.0, "Kp2": 0.2, "Kc1": 0.1, "Kc2": 0.3}


def test_sine_delay_matches_a_100x_finer_simulation() -> None:
    profile = SineDelay(mean=5.0, amplitude=0.5, period=30.0)
    coarse = simulate(G2, ModifiedSmithPredictor(), GAINS, Scenario(plant_delay=profile))
    fine = simulate(G2, ModifiedSmithPredictor(), GAINS,
                    Scenario(dt=0.0001, plant_delay=profile))
    assert not coarse.diverged[0]
    error = np.max(np.abs(coarse.y[0] - fine.y[0, ::100]))
    assert 0.0 < error <= 5e-3
    # and the delay does vary: the response differs from the constant-delay one
    constant = simulate(G2, ModifiedSmithPredictor(), GAINS, Scenario())
    assert np.max(np.abs(coarse.y[0] - constant.y[0])) > 1e-2


def test_zero_amplitude_equals_the_constant_delay_exactly() -> None:
    flat = SineDelay(mean=5.0, amplitude=0.0, period=30.0)
    a = simulate(G2, ModifiedSmithPredictor(), GAINS, Scenario(plant_delay=flat))
    b = simulate(G2, ModifiedSmithPredictor(), GAINS, Scenario())
    np.testing.assert_array_equal(a.y, b.y)
    shifted = simulate(G2, ModifiedSmithPredictor(), GAINS,
                       Scenario(plant_delay=SineDelay(mean=4.3, amplitude=0.0, period=1.0)))
    direct = simulate(G2.with_delay(4.3), ModifiedSmithPredictor(model_plant=G2), GAINS,
                      Scenario())
    np.testing.assert_array_equal(shifted.y, direct.y)


def _g2_step(t: np.ndarray, theta: float) -> np.ndarray:
    tau = np.clip(t - theta, 0.0, None)
    return np.where(t >= theta, 1.0 - np.exp(-tau) * (1 + tau + tau**2 / 2), 0.0)


def test_each_input_change_sees_the_delay_in_force() -> None:
    # The plant's input is v(t − θ(t)): the reference step (t = 0) arrives after the
    # first delay, the disturbance step (t = 15 s) after the second; the drop of θ at
    # 20 s finds v already constant over the window it jumps back across.
    profile = StepsDelay(times=(0.0, 10.0, 20.0), values_=(2.003, 3.517, 1.25))
    scenario = Scenario(t_final=40.0, disturbance=1.0, disturbance_time=15.0,
                        plant_delay=profile)
    response = simulate(G2, OpenLoop(), {"K": 1.0}, scenario)
    t = response.t
    expected = _g2_step(t, 2.003) + _g2_step(t - 15.0, 3.517)
    assert np.max(np.abs(response.y[0] - expected)) <= 1e-9


@pytest.mark.parametrize("profile", [
    RandomWalkDelay(start=5.0, step=0.2, low=4.0, high=6.0, seed=3),
    StepsDelay(times=(0.0, 40.0), values_=(5.0, 6.0)),
])
def test_other_profiles_converge_with_dt(profile) -> None:
    coarse = simulate(G2, ModifiedSmithPredictor(), GAINS, Scenario(plant_delay=profile))
    fine = simulate(G2, ModifiedSmithPredictor(), GAINS,
                    Scenario(dt=0.001, plant_delay=profile))
    assert np.max(np.abs(coarse.y[0] - fine.y[0, ::10])) <= 5e-3
