"""Metrics against analytic values; the objective, its penalty, and the batch cost."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from deadtime import (
    G2,
    PIPD,
    BatchCost,
    ModifiedSmithPredictor,
    Objective,
    OpenLoop,
    Plant,
    Scenario,
    SmithPredictor,
    fopdt,
    simulate,
)


def open_loop_metrics(plant: Plant, scenario: Scenario):
    return BatchCost(plant, OpenLoop(), scenario).metrics([[1.0]])


def test_integral_metrics_of_a_delayed_first_order_step() -> None:
    theta, horizon = 1.3, 10.0
    sc = Scenario(t_final=horizon, dt=1e-3, disturbance=0.0)
    m = open_loop_metrics(fopdt(1.0, 1.0, theta), sc)
    decay = math.exp(-(horizon - theta))
    # e = 1 on [0, θ), then e^{-(t-θ)}; u ≡ 1.
    assert m.iae[0] == pytest.approx(theta + 1.0 - decay, abs=1e-6)
    assert m.ise[0] == pytest.approx(theta + (1.0 - decay**2) / 2.0, abs=1e-6)
    assert m.itae[0] == pytest.approx(theta**2 / 2 + (theta + 1) - (horizon + 1) * decay, abs=1e-5)
    itse = theta**2 / 2 + (2 * theta + 1) / 4 - (2 * horizon + 1) / 4 * decay**2
    assert m.itse[0] == pytest.approx(itse, abs=1e-5)
    assert m.iau[0] == pytest.approx(horizon, rel=1e-12)  # exact for a held input
    assert m.isu[0] == pytest.approx(horizon, rel=1e-12)


def test_step_metrics_of_an_underdamped_second_order() -> None:
    zeta, wn = 0.3, 2.0
    plant = Plant((wn**2,), (1.0, 2 * zeta * wn, wn**2))
    sc = Scenario(t_final=20.0, dt=1e-3, disturbance=0.0)
    m = open_loop_metrics(plant, sc)
    expected_overshoot = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert m.overshoot[0] == pytest.approx(expected_overshoot, abs=1e-3)
    # Rise and settling time from the analytic response on a fine grid.
    t = np.linspace(0.0, 20.0, 2_000_001)
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    rise = t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)]
    settle = t[np.flatnonzero(np.abs(y - 1) > 0.02)[-1]]
    assert m.rise_time[0] == pytest.approx(rise, abs=1e-4)
    assert m.settling_time[0] == pytest.approx(settle, abs=2e-3)


def test_step_metrics_ignore_the_disturbance_window() -> None:
    # A huge disturbance after the set-point response must not change its overshoot.
    quiet = Scenario(t_final=100.0, disturbance=0.0)
    loud = Scenario(t_final=100.0, disturbance=5.0, disturbance_time=50.0)
    gains = [[0.3, 0.08, 0.5, 0.1]]
    a = BatchCost(G2, PIPD(), quiet).metrics(gains)
    b = BatchCost(G2, PIPD(), loud).metrics(gains)
    assert a.overshoot[0] == b.overshoot[0]
    assert a.iae[0] < b.iae[0]


def test_costs_use_the_noise_free_output() -> None:
    # Open loop: the noise never reaches the plant, so the true error is unchanged.
    clean = open_loop_metrics(G2, Scenario(disturbance=0.0))
    noisy = open_loop_metrics(G2, Scenario(disturbance=0.0, noise_std=0.5, noise_seed=3))
    assert noisy.iae[0] == clean.iae[0]
    # In closed loop the noise is fed back: a different, reproducible result.
    gains = [[0.3, 0.08, 0.5, 0.1]]
    sc = Scenario(noise_std=0.05, noise_seed=7)
    first = BatchCost(G2, PIPD(derivative="filtered"), sc)(gains)
    again = BatchCost(G2, PIPD(derivative="filtered"), sc)(gains)
    quiet = BatchCost(G2, PIPD(derivative="filtered"))(gains)
    assert first[0] == again[0]
    assert first[0] != quiet[0]


def test_saturation_limits_u_and_the_integrator_does_not_wind_up() -> None:
    sc = Scenario(u_min=-1.5, u_max=1.5)
    gains = {"Kp1": 3.0, "Ki": 0.5, "Kd": 2.0, "Kp2": 0.5}
    response = simulate(G2, SmithPredictor(controller="pipd"), gains, sc)
    assert np.max(response.u) <= 1.5 and np.min(response.u) >= -1.5
    # The reference stays reachable (steady u = 1.1 < 1.5): y settles on it.
    assert response.y[0, -1] == pytest.approx(1.0, abs=1e-3)


def test_smith_model_sees_the_saturated_input() -> None:
    # Perfect model + saturation: y is the delay-free saturated loop shifted by θ.
    gains = {"Kp1": 3.0, "Ki": 0.5, "Kd": 2.0, "Kp2": 0.5}
    sc = Scenario(u_min=-1.2, u_max=1.2, disturbance=0.0)
    delayed = simulate(G2, SmithPredictor(controller="pipd"), gains, sc)
    free = simulate(G2.with_delay(0.0), SmithPredictor(controller="pipd"), gains, sc)
    shift = 500  # θ = 5 s at dt = 0.01
    np.testing.assert_allclose(delayed.y[0, shift:], free.y[0, :-shift], atol=1e-12)


def test_divergence_gets_a_finite_graded_penalty_above_every_stable_cost() -> None:
    sc = Scenario()
    cost = BatchCost(G2, PIPD(), sc)
    stable = [0.3, 0.08, 0.5, 0.1]
    unstable_late = [3.0, 0.5, 0.0, 0.0]
    unstable_early = [9.0, 1.5, 20.0, 4.0]
    values = cost([stable, unstable_late, unstable_early])
    metrics = cost.metrics([stable, unstable_late, unstable_early])
    assert list(metrics.diverged) == [False, True, True]
    assert metrics.diverged_at[2] < metrics.diverged_at[1]
    assert np.all(np.isfinite(values))
    base = Objective().penalty_base(sc)
    assert values[0] < base <= values[1] < values[2] <= 2 * base


def test_batch_equals_one_by_one_to_the_last_bit() -> None:
    rng = np.random.default_rng(1)
    cost = BatchCost(G2, ModifiedSmithPredictor())
    low, high = np.array(cost.bounds).T
    x = low + (high - low) * rng.random((37, cost.dim))  # crosses the kernel's block size
    batch = cost(x)
    single = np.array([cost(x[i : i + 1])[0] for i in range(len(x))])
    np.testing.assert_array_equal(batch, single)


def test_batch_cost_pickles_and_gives_the_same_numbers() -> None:
    cost = BatchCost(G2, ModifiedSmithPredictor(fixed={"Kc1": 0.5, "Kc2": 0.0}))
    x = np.array([[6.8, 0.54, 19.4, 1.2]])
    clone = pickle.loads(pickle.dumps(cost))
    np.testing.assert_array_equal(clone(x), cost(x))
    assert cost.names == ("Kp1", "Ki", "Kd", "Kp2")


def test_objective_weights() -> None:
    cost_iae = BatchCost(G2, PIPD(), objective=Objective({"iae": 1.0}))
    cost_u = BatchCost(G2, PIPD(), objective=Objective({"iau": 1.0}))
    both = BatchCost(G2, PIPD(), objective=Objective.paper(2.0, 0.5))
    x = [[0.3, 0.08, 0.5, 0.1]]
    assert both(x)[0] == pytest.approx(2.0 * cost_iae(x)[0] + 0.5 * cost_u(x)[0], rel=1e-14)
    with pytest.raises(ValueError, match="unknown metric"):
        Objective({"iea": 1.0})
    with pytest.raises(ValueError, match=">= 0"):
        Objective({"iae": -1.0})
    with pytest.raises(ValueError, match="at least one"):
        Objective({"iae": 0.0})
    with pytest.raises(ValueError, match="non-zero reference"):
        BatchCost(G2, PIPD(), Scenario(reference=0.0), Objective({"overshoot": 1.0}))


def test_biproper_plant_is_refused_for_closed_loop() -> None:
    with pytest.raises(ValueError, match="strictly proper"):
        BatchCost(Plant((1.0, 1.0), (1.0, 2.0), 1.0), PIPD())


@pytest.mark.parametrize("weights", [{"iae": 1.0, "iau": 1.0},
                                     {"ise": 2.0, "itae": 0.5, "isu": 0.1, "itse": 3.0}])
def test_cost_from_the_integrals_equals_the_cost_from_metrics(weights) -> None:
    objective = Objective(weights)
    cost = BatchCost(G2, ModifiedSmithPredictor(), Scenario(t_final=40.0),
                     objective)
    assert objective.uses_accumulators_only
    rng = np.random.default_rng(3)
    low, high = np.array(cost.bounds).T
    x = low + (high - low) * rng.random((12, cost.dim))
    x[4] = high * 40.0  # diverges: the penalty path too
    via_metrics = objective.combine(cost.metrics(x), cost.scenario)
    assert cost.metrics(x).diverged[4] and not cost.metrics(x).diverged.all()
    np.testing.assert_array_equal(cost(x), via_metrics)
    assert not Objective({"iae": 1.0, "overshoot": 0.1}).uses_accumulators_only


def test_an_objective_names_the_kernel_outputs_it_reads() -> None:
    from deadtime.simulate.kernel import IAE, IAU, ISE, ITAE

    assert Objective.paper(10.0, 1.0).columns == {IAE, IAU}
    assert Objective({"ise": 1.0, "itae": 2.0}).columns == {ISE, ITAE}
    # step-response figures come from Metrics, which reads every output
    assert Objective({"iae": 1.0, "overshoot": 0.1}).columns is None
