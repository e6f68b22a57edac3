"""Closed loops against exact references (docs/structures.md §3) and finer simulations."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G2, PIPD, ModifiedSmithPredictor, Scenario, SmithPredictor, simulate
from tests.conftest import PAPER_GAINS
from tests.fidelity.references import (
    msp_disturbance_second_tf,
    msp_setpoint_tf,
    rational_step,
)

N2, D2 = np.array([1.0]), np.array([1.0, 3.0, 3.0, 1.0])
KP1, KI, KD, KP2 = PAPER_GAINS[("G2", "HBO")]
KC1 = 0.5
THETA = 5.0


def msp_gains(kc2: float = 0.0) -> dict[str, float]:
    return {"Kp1": KP1, "Ki": KI, "Kd": KD, "Kp2": KP2, "Kc1": KC1, "Kc2": kc2}


def setpoint_reference(t: np.ndarray) -> np.ndarray:
    num, den = msp_setpoint_tf(N2, D2, KP1, KI, KD, KP2, KC1)
    return rational_step(num, den, t - THETA)


def setpoint_error(dt: float, t_end: float = 60.0) -> float:
    scenario = Scenario(t_final=t_end, dt=dt, disturbance=0.0)
    response = simulate(G2, ModifiedSmithPredictor(), msp_gains(), scenario)
    return float(np.max(np.abs(response.y[0] - setpoint_reference(response.t))))


def test_msp_setpoint_equals_delayed_rational_closed_loop() -> None:
    assert setpoint_error(0.01) <= 2.5e-3  # observed 2.20e-3: first order in dt


def test_msp_setpoint_error_falls_at_least_first_order() -> None:
    coarse, fine = setpoint_error(0.02), setpoint_error(0.01)
    finer = setpoint_error(0.005)
    assert coarse / fine >= 1.8
    assert fine / finer >= 1.8


def disturbance_reference(t: np.ndarray, amp: float, t_d: float) -> np.ndarray:
    """r = step at 0 plus d = amp·step at t_d, Kc2 = 0 (two rational parts, θ and 2θ)."""
    first = rational_step(N2, D2, t - t_d - THETA)
    num, den = msp_disturbance_second_tf(N2, D2, KP1, KI, KD, KP2, KC1)
    second = rational_step(num, den, t - t_d - 2 * THETA)
    return setpoint_reference(t) + amp * (first - second)


def disturbance_error(dt: float) -> float:
    scenario = Scenario(t_final=100.0, dt=dt, disturbance=0.1, disturbance_time=50.0)
    response = simulate(G2, ModifiedSmithPredictor(), msp_gains(), scenario)
    expected = disturbance_reference(response.t, 0.1, 50.0)
    after = response.t >= 50.0  # where the disturbance acts (the set-point part is tested above)
    return float(np.max(np.abs(response.y[0, after] - expected[after])))


def test_msp_disturbance_response_equals_exact_reference() -> None:
    assert disturbance_error(0.01) <= 1e-4  # observed 4.2e-5


def test_msp_disturbance_error_falls_at_least_first_order() -> None:
    assert disturbance_error(0.02) / disturbance_error(0.01) >= 1.8


def test_classical_sp_is_msp_with_zero_kc() -> None:
    scenario = Scenario(t_final=100.0, dt=0.01)
    sp = simulate(G2, SmithPredictor(controller="pipd"),
                  {"Kp1": KP1, "Ki": KI, "Kd": KD, "Kp2": KP2}, scenario)
    msp = simulate(G2, ModifiedSmithPredictor(), {**msp_gains(), "Kc1": 0.0}, scenario)
    np.testing.assert_array_equal(sp.y, msp.y)


def test_standalone_pipd_converges_to_a_100x_finer_run() -> None:
    gains = {"Kp1": 0.3, "Ki": 0.08, "Kd": 0.5, "Kp2": 0.1}  # stable with the delay in the loop
    coarse = simulate(G2, PIPD(), gains, Scenario(dt=0.01))
    fine = simulate(G2, PIPD(), gains, Scenario(dt=0.0001))
    assert not coarse.diverged[0]
    error = np.max(np.abs(coarse.y[0] - fine.y[0, ::100]))
    assert error <= 5e-3
    assert error > 0.0  # the comparison is between two distinct discretizations


@pytest.mark.parametrize("derivative", ["ideal", "filtered"])
def test_msp_with_mismatched_model_delay_matches_finer_run(derivative: str) -> None:
    # With a model delay that is off by 0.37 s the predictor no longer cancels the
    # delay; the sampled loop must still converge to the continuous one.
    structure = ModifiedSmithPredictor(model_plant=G2.with_delay(4.63), derivative=derivative)
    gains = {"Kp1": 1.0, "Ki": 0.2, "Kd": 1.0, "Kp2": 0.2, "Kc1": 0.1, "Kc2": 0.3}
    coarse = simulate(G2, structure, gains, Scenario(dt=0.01))
    fine = simulate(G2, structure, gains, Scenario(dt=0.0002))
    assert not coarse.diverged[0]
    assert np.max(np.abs(coarse.y[0] - fine.y[0, ::50])) <= 5e-3


def test_kc2_leaves_the_setpoint_response_alone_with_a_perfect_model() -> None:
    scenario = Scenario(disturbance=0.0)
    a = simulate(G2, ModifiedSmithPredictor(), msp_gains(kc2=0.0), scenario)
    b = simulate(G2, ModifiedSmithPredictor(), msp_gains(kc2=0.8), scenario)
    np.testing.assert_array_equal(a.y, b.y)
    # ...but it does shape the disturbance response.
    c = simulate(G2, ModifiedSmithPredictor(), msp_gains(kc2=0.0), Scenario())
    d = simulate(G2, ModifiedSmithPredictor(), msp_gains(kc2=0.8), Scenario())
    assert np.max(np.abs(c.y - d.y)) > 1e-3


def test_setpoint_response_depends_on_kp2_plus_kc1_only() -> None:
    scenario = Scenario(disturbance=0.0)
    split = simulate(G2, ModifiedSmithPredictor(), msp_gains(), scenario)
    merged = simulate(G2, ModifiedSmithPredictor(),
                      {**msp_gains(), "Kp2": KP2 + KC1, "Kc1": 0.0}, scenario)
    np.testing.assert_allclose(split.y, merged.y, atol=1e-10)
