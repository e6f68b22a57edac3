"""The fractional delay is exact: open-loop step responses match the analytic ones."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G2, OpenLoop, Plant, Scenario, simulate


def g2_step(t: np.ndarray, theta: float) -> np.ndarray:
    """Analytic step response of e^{-θs}/(s+1)^3."""
    tau = np.clip(t - theta, 0.0, None)
    return np.where(t >= theta, 1.0 - np.exp(-tau) * (1.0 + tau + tau**2 / 2.0), 0.0)


@pytest.mark.parametrize("theta", [4.987, 5.0, 0.0, 0.003, 0.01 * 7 + 1e-4])
def test_open_loop_step_matches_analytic_for_any_delay(theta: float) -> None:
    scenario = Scenario(t_final=30.0, dt=0.01, disturbance=0.0)
    response = simulate(G2.with_delay(theta), OpenLoop(), {"K": 1.0}, scenario)
    error = np.max(np.abs(response.y[0] - g2_step(response.t, theta)))
    assert error <= 1e-9


def test_input_disturbance_goes_through_the_same_delay() -> None:
    # y = G e^{-θs}(u + d): with no reference, y is the delayed step of size d at t_d.
    theta, t_d, amp = 2.345, 3.21, 0.7
    scenario = Scenario(t_final=20.0, dt=0.01, reference=0.0, disturbance=amp,
                        disturbance_time=t_d)
    response = simulate(G2.with_delay(theta), OpenLoop(), {"K": 1.0}, scenario)
    t_d_sampled = np.ceil(t_d / 0.01 - 1e-9) * 0.01  # the step acts from the next sample
    expected = amp * g2_step(response.t - t_d_sampled, theta)
    assert np.max(np.abs(response.y[0] - expected)) <= 1e-9


def test_first_order_plant_with_delay_below_one_sample() -> None:
    plant = Plant((2.0,), (3.0, 1.0), 0.0042)
    scenario = Scenario(t_final=10.0, dt=0.01, disturbance=0.0)
    response = simulate(plant, OpenLoop(), {"K": 1.5}, scenario)
    tau = np.clip(response.t - 0.0042, 0.0, None)
    expected = 3.0 * (1.0 - np.exp(-tau / 3.0))
    assert np.max(np.abs(response.y[0] - expected)) <= 1e-12


@pytest.mark.parametrize("order", [1, 6, 10])
def test_high_order_lags_match_the_erlang_step(order: int) -> None:
    # One order on each side of the kernel's code-generation switches (the larger
    # unroll budget from order 6, Φ as an array above 9) against
    # 1 − e^{-τ} Σ_{k<n} τ^k/k!, τ = t − θ. Each order is a kernel specialization of
    # its own, ~5 s to compile (benchmarks/README.md, "Cold start"): one per path.
    import math

    theta = 1.234
    plant = Plant((1.0,), tuple(np.poly([-1.0] * order)), theta)
    scenario = Scenario(t_final=40.0, dt=0.01, disturbance=0.0)
    for batch in (1, 9):  # one lane and a block of eight plus a lane
        response = simulate(plant, OpenLoop(), np.ones((batch, 1)), scenario)
        tau = np.clip(response.t - theta, 0.0, None)
        series = sum(tau**k / math.factorial(k) for k in range(order))
        exact = np.where(response.t >= theta, 1.0 - np.exp(-tau) * series, 0.0)
        assert np.max(np.abs(response.y - exact[None, :])) <= 1e-9
