"""The filtered Smith predictor against its exact nominal closed loops (docs/structures.md,
"Filtered Smith predictor"): with a perfect model

    Y/R = C·Pn/(1 + C·Gn),      Y/D = Pn·[1 − C·Gn·Fr·e^{−Ls}/(1 + C·Gn)],

so the set-point response is a rational step response delayed by L, and the load
response the difference of two, delayed by L and 2L (the rational parts from
scipy.signal, the delays exact). Fr = 1 must be the classical Smith predictor to
the last bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import Plant, Scenario, simulate
from deadtime.structures import FilteredSmithPredictor, SmithPredictor, lead_lag
from deadtime.structures.filters import PredictionFilter
from tests.fidelity.references import rational_step, series_step

T_D, D_AMP = 40.0, 0.3  # the load step


def _setpoint_and_load(n: np.ndarray, d: np.ndarray, delay: float, cr: tuple, cy: tuple,
                       fr: PredictionFilter, t: np.ndarray) -> np.ndarray:
    """y(t) for r = step at 0 and d = D_AMP·step at T_D: C_r (on r) and C_y (on the
    feedback) as (num, den), Gn = n/d, Fr."""
    loop_den = np.polyadd(np.polymul(cy[1], d), np.polymul(cy[0], n))  # 1 + Cy·Gn
    setpoint = rational_step(np.polymul(np.polymul(cr[0], n), cy[1]),
                             np.polymul(cr[1], loop_den), t - delay)
    direct = rational_step(n, d, t - T_D - delay)
    # C·Gn/(1 + C·Gn), Gn and Fr in series
    second = series_step([(np.polymul(cy[0], n), loop_den), (n, d),
                          (np.array(fr.num), np.array(fr.den))], t - T_D - 2 * delay)
    return setpoint + D_AMP * (direct - second)


CASES = {
    # stable FOPDT, a fractional delay; Fr of the first-order rule's form
    "stable": (Plant((1.5,), (4.0, 1.0), 2.37), lead_lag(3.1, 0.9, 1)),
    # integrating, Fr of the second-order form (Fr(0) = 1: no offset under a load)
    "integrating": (Plant((0.4,), (1.0, 0.0), 1.53), lead_lag(4.2, 0.8, 2)),
}
PI = {"stable": {"Kp": 0.9, "Ki": 0.25}, "integrating": {"Kp": 0.6, "Ki": 0.02}}


def _pi(case: str) -> tuple[tuple, tuple]:
    kp, ki = PI[case]["Kp"], PI[case]["Ki"]
    c = (np.array([kp, ki]), np.array([1.0, 0.0]))
    return c, c


def _error(case: str, dt: float, structure: str = "pi") -> float:
    plant, fr = CASES[case]
    scenario = Scenario(t_final=100.0, dt=dt, disturbance=D_AMP, disturbance_time=T_D)
    if structure == "pi":
        fsp, gains = FilteredSmithPredictor(controller="pi", fr=fr), PI[case]
        cr, cy = _pi(case)
    else:  # PI-PD, filtered derivative: Cr = Kp1 + Ki/s, Cy = Kp1 + Kp2 + Ki/s + Kd·Ns/(s+N)
        gains = {"Kp1": 0.7, "Ki": 0.2, "Kd": 0.6, "Kp2": 0.2}
        fsp = FilteredSmithPredictor(controller="pipd", fr=fr, filter_n=20.0)
        nf = 20.0
        cr = (np.array([0.7, 0.2]), np.array([1.0, 0.0]))
        num = np.polyadd(np.polymul([0.9, 0.2], [1.0, nf]), [0.6 * nf, 0.0, 0.0])
        cy = (num, np.polymul([1.0, 0.0], [1.0, nf]))
    response = simulate(plant, fsp, gains, scenario)
    expected = _setpoint_and_load(np.array(plant.num), np.array(plant.den), plant.delay,
                                  cr, cy, fr, response.t)
    assert not response.diverged[0]
    return float(np.max(np.abs(response.y[0] - expected)))


@pytest.mark.parametrize("case", sorted(CASES))
def test_fsp_follows_its_exact_closed_loop(case: str) -> None:
    assert _error(case, 0.01) <= 1.5e-3  # observed 5.6e-4 (stable), 9.8e-4 (integrating)


@pytest.mark.parametrize("case", sorted(CASES))
def test_fsp_error_falls_at_least_first_order_in_dt(case: str) -> None:
    coarse, fine = _error(case, 0.02), _error(case, 0.01)
    assert coarse / fine >= 1.8


def test_fsp_with_a_pipd_and_a_filtered_derivative_follows_its_exact_closed_loop() -> None:
    assert _error("stable", 0.01, "pipd") <= 1.5e-3  # observed 4.9e-4


@pytest.mark.parametrize("controller", ["pi", "pid", "pipd"])
def test_fr_equal_to_one_is_the_classical_smith_predictor_to_the_last_bit(
        controller: str) -> None:
    plant = Plant((1.0,), (1.0, 3.0, 3.0, 1.0), 4.537)
    model = Plant((1.1,), (1.0, 3.2, 3.1, 1.0), 4.213)  # a mismatched model too
    gains = {"pi": {"Kp": 0.5, "Ki": 0.15}, "pid": {"Kp": 0.6, "Ki": 0.2, "Kd": 0.3},
             "pipd": {"Kp1": 0.6, "Ki": 0.2, "Kd": 0.4, "Kp2": 0.1}}[controller]
    scenario = Scenario(t_final=60.0, disturbance=-0.4, disturbance_time=30.0, u_max=1.3,
                        noise_std=0.01)
    for derivative in ("ideal", "filtered"):
        sp = simulate(plant, SmithPredictor(controller=controller, model_plant=model,
                                            derivative=derivative), gains, scenario)
        fsp = simulate(plant, FilteredSmithPredictor(controller=controller, model_plant=model,
                                                     derivative=derivative), gains, scenario)
        np.testing.assert_array_equal(fsp.y, sp.y)
        np.testing.assert_array_equal(fsp.u, sp.u)


def test_fr_shapes_only_the_load_response() -> None:
    plant, fr = CASES["stable"]
    scenario = Scenario(t_final=100.0, disturbance=D_AMP, disturbance_time=T_D)
    with_fr = simulate(plant, FilteredSmithPredictor(fr=fr), PI["stable"], scenario)
    without = simulate(plant, FilteredSmithPredictor(), PI["stable"], scenario)
    before = with_fr.t < T_D + plant.delay  # the prediction error is 0 until the load
    np.testing.assert_allclose(with_fr.y[0, before], without.y[0, before], atol=1e-12, rtol=0)
    assert np.max(np.abs(with_fr.y[0] - without.y[0])) > 1e-2


@pytest.mark.parametrize(("num", "den", "fragment"), [
    ((1.0, 0.0, 1.0), (1.0, 1.0), "proper"),
    ((2.0,), (1.0, 1.0), r"Fr\(0\) must be 1"),
    ((1.0,), (1.0, -1.0, 1.0), "stable"),
    ((1.0, float("nan")), (1.0, 1.0), "finite"),
])
def test_a_bad_filter_is_refused_with_the_reason(num: tuple, den: tuple, fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        PredictionFilter(num, den)


def test_an_ideal_derivative_on_the_filtered_error_is_refused() -> None:
    with pytest.raises(ValueError, match="derivative='filtered'"):
        FilteredSmithPredictor(controller="pid", derivative="ideal", fr=lead_lag(2.0, 1.0))
    FilteredSmithPredictor(controller="pid", derivative="ideal", fr=lead_lag(2.0, 1.0),
                           fixed={"Kd": 0.0})  # no derivative action: fine


UNSTABLE = Plant((0.8,), (5.0, -1.0), 1.2)  # 0.8·e^{−1.2s}/(5s − 1)


def _unstable_error(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """(t, |y − exact|) of the unstable rule's FSP (T0 = 3, Tf = 1) over 100 s, a load at
    40 s; simulating it must not warn (the predictor runs as one stable system)."""
    import warnings

    from deadtime.simulate.simulator import InternalStabilityWarning
    from deadtime.tuning.rules import fsp_rule

    design = fsp_rule(UNSTABLE, t0=3.0, tf=1.0)
    kp, ki = design.gains["Kp"], design.gains["Ki"]
    c = (np.array([kp, ki]), np.array([1.0, 0.0]))
    scenario = Scenario(t_final=100.0, dt=dt, disturbance=D_AMP, disturbance_time=T_D)
    with warnings.catch_warnings():
        warnings.simplefilter("error", InternalStabilityWarning)
        response = simulate(UNSTABLE, design.structure, design.gains, scenario)
    assert not response.diverged[0]
    expected = _setpoint_and_load(np.array(UNSTABLE.num), np.array(UNSTABLE.den),
                                  UNSTABLE.delay, c, c, design.structure.error_filter,
                                  response.t)
    return response.t, np.abs(response.y[0] - expected)


def test_an_unstable_plant_follows_its_exact_closed_loop_with_no_mode_left_inside() -> None:
    """The rule's Fr cancels the pole at +0.2 in S = Gn − Fr·Pn, so the exact closed loop is
    stable, and the predictor realized as one stable system (Gs + FIR − Hs·e^{−Ls},
    docs/structures.md §4b) follows it at first order in dt: observed 2.26e-3 at
    dt = 0.01 and 1.13e-3 at 0.005 over the whole run (the set-point transient: the
    sampled PI on an unstable plant under Kc = 5.4; the stable plants' 1.5e-3 is met at
    0.005), and after the load 2.4e-4 that does not grow. (The model and its delayed
    copy simulated apart kept the pole inside: that error grew as dt·e^{t/5}, to 1e-2
    by 20 s after the load.)"""
    t, coarse = _unstable_error(0.01)
    _, fine = _unstable_error(0.005)
    assert coarse.max() <= 2.5e-3 and fine.max() <= 1.5e-3
    assert 1.8 <= coarse.max() / fine.max() <= 2.2
    after = t > T_D
    assert coarse[after].max() <= 5e-4
    # no growth: the last 20 s are far below the first 20 s after the load
    assert coarse[t > 80].max() < 0.01 * coarse[after & (t <= 60)].max()


def test_a_second_order_unstable_model_with_a_cancelling_filter_follows_its_closed_loop(
        ) -> None:
    """4·e^{−0.537s}/((2s − 1)(0.25s + 1)) (a fractional delay, a stable pole beside the
    unstable one, so S splits into an FIR, Gs and Hs of order 3), a PI placing 1 + C·Gn's
    roots at −1.5 and −1 ± j, Fr = (1 + βs)/(1 + 0.4s)² with Fr(0.5)·e^{−0.5·0.537} = 1.
    This fast loop on an unstable plant magnifies the sampled law's error (observed
    9.0e-3 at dt = 0.01 and 4.5e-3 at 0.005, in the set-point transient, as the Smith
    predictor's there); what matters here is first order and that nothing grows after
    the load (observed 4.4e-7 over the last 5 s)."""
    import warnings

    from deadtime.simulate.simulator import InternalStabilityWarning

    plant = Plant((2.0,), tuple(np.polymul([2.0, -1.0], [0.25, 1.0])), 0.537)
    p, tf = 0.5, 0.4
    fr = lead_lag(((1 + tf * p) ** 2 * np.exp(plant.delay * p) - 1) / p, tf, 2)
    gains = {"Kp": 1.75, "Ki": 0.75}
    c = (np.array([1.75, 0.75]), np.array([1.0, 0.0]))
    errors = []
    for dt in (0.01, 0.005):
        scenario = Scenario(t_final=60.0, dt=dt, disturbance=D_AMP, disturbance_time=T_D)
        with warnings.catch_warnings():
            warnings.simplefilter("error", InternalStabilityWarning)
            response = simulate(plant, FilteredSmithPredictor(fr=fr), gains, scenario)
        expected = _setpoint_and_load(np.array(plant.num), np.array(plant.den), plant.delay,
                                      c, c, fr, response.t)
        errors.append(np.abs(response.y[0] - expected))
    t = response.t
    assert errors[0].max() <= 1.2e-2
    assert 1.8 <= errors[0].max() / errors[1].max() <= 2.2
    assert errors[1][t > 55].max() <= 1e-5


def test_an_unstable_model_whose_pole_fr_misses_is_refused_a_stable_realization() -> None:
    from deadtime.simulate.simulator import InternalStabilityWarning

    with pytest.warns(InternalStabilityWarning, match=r"does not cancel.*\|Fr\(p\)"):
        simulate(UNSTABLE, FilteredSmithPredictor(fr=lead_lag(3.0, 1.0, 2)),
                 {"Kp": 5.4, "Ki": 0.7}, Scenario(t_final=5.0))
