"""Identification recovers known plants from records built independently of its simulator."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import DeadtimeError, Plant
from deadtime.identify import identify
from deadtime.simulate.forced import forced_response
from tests.identify.records import DT, SAMPLES, TRUE, exact_output, record, true_plant


@pytest.mark.parametrize("plant", [
    Plant((2.0, 1.0), (4.0, 1.2, 1.0), 4.537),  # a zero, complex poles
    Plant((0.3,), (2.0, 1.0, 0.0), 1.55),  # integrating
    Plant((1.0,), (1.0, 3.0, 3.0, 1.0), 4.987),  # third order
    Plant((1.0,), (1.0, -1.0), 0.5),  # unstable
    Plant((1.0,), (1.0, 1.0), 0.7),  # the delay an exact multiple of dt
])
def test_forced_response_is_exact_for_held_inputs(plant: Plant) -> None:
    t = np.arange(2000) * 0.05
    u = np.repeat(np.random.default_rng(0).choice([-1.0, 1.0], size=40), 50)
    reference = exact_output(plant, t, u)
    error = np.abs(forced_response(plant, u, 0.05) - reference).max()
    assert error <= 1e-11 * np.abs(reference).max()


def _relative_error(found: dict[str, float], true: dict[str, float]) -> float:
    return max(abs(found[k] - v) / abs(v) for k, v in true.items())


@pytest.mark.parametrize("kind", ["step", "prbs", "closed-loop"])
@pytest.mark.parametrize("model", list(TRUE))
def test_noise_free_records_give_back_the_true_parameters(model: str, kind: str) -> None:
    t, u, y = record(model, kind)
    fit = identify(t, u, y, model=model)
    assert _relative_error(fit.parameters, TRUE[model]) <= 1e-6
    assert abs(fit.parameters["y0"] - 3.0) <= 1e-6
    assert fit.fit_percent > 99.9999


@pytest.mark.parametrize("model, kind", [("fopdt", "prbs"), ("sopdt", "step"),
                                         ("sopdt-zero", "prbs"), ("integrating", "step")])
def test_auto_picks_the_true_model_and_says_why(model: str, kind: str) -> None:
    t, u, y = record(model, kind)
    fit = identify(t, u, y, model="auto")
    assert fit.model.name == model, fit.reason
    assert fit.model.name in fit.reason and len(fit.alternatives) == 4
    assert _relative_error(fit.parameters, TRUE[model]) <= 1e-6


def test_an_integrating_record_may_start_ramping() -> None:
    # The process sat at an input above its balance point: y ramps from the start.
    t = np.arange(SAMPLES) * DT
    u = np.where(t >= 20.0, -1.0, 0.0)
    plant = Plant((0.3,), (2.0, 1.0, 0.0), 1.55)
    y = 3.0 + 0.02 * t + exact_output(plant, t, u)
    fit = identify(t, u + 40.0, y, model="integrating")
    assert abs(fit.parameters["slope"] - 0.02) <= 1e-8
    assert _relative_error(fit.parameters, TRUE["integrating"]) <= 1e-6


def test_given_offsets_are_used_not_estimated() -> None:
    t, u, y = record("fopdt", "prbs")
    fit = identify(t, u, y, model="fopdt", y0=3.0)
    assert "y0" not in fit.parameters
    assert _relative_error(fit.parameters, TRUE["fopdt"]) <= 1e-6
    wrong = identify(t, u, y, model="fopdt", y0=2.5)  # a wrong y0 shows in the fit
    assert wrong.fit_percent < 99.0


def test_noisy_fit_reports_intervals_and_white_residuals() -> None:
    t, u, y = record("sopdt", "prbs", noise_db=20.0, seed=3)
    fit = identify(t, u, y, model="sopdt")
    for name, value in TRUE["sopdt"].items():
        lo, hi = fit.ci95[name]
        assert lo < fit.parameters[name] < hi and hi - lo < 0.2 * abs(value)
    assert fit.whiteness.white and 80.0 < fit.fit_percent < 99.5
    assert fit.holdout_fit_percent is not None and fit.holdout_fit_percent > 80.0
    # a model too simple for the data leaves structure in the residuals
    assert not identify(t, u, y, model="fopdt").whiteness.white


@pytest.mark.slow
@pytest.mark.parametrize("model", list(TRUE))
def test_95_percent_intervals_cover_the_truth_in_at_least_90_percent_of_100_records(
        model: str) -> None:
    """100 records rather than the 50 asked for: with a true coverage of 95 %, 50
    records fall below 45 one time in 25 (seeds 1000–1049 gave SOPDT's θ 44/50;
    1000–1099 give it 91/100, and the likelihood ratio at the true θ over seeds
    3000–3049 averages 0.77 with 4 % beyond the 95 % point: calibrated)."""
    inside = {name: 0 for name in TRUE[model]}
    for seed in range(100):
        t, u, y = record(model, "prbs", noise_db=20.0, seed=1000 + seed)
        fit = identify(t, u, y, model=model)
        for name, value in TRUE[model].items():
            lo, hi = fit.ci95[name]
            inside[name] += lo <= value <= hi
    assert min(inside.values()) >= 90, inside


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["step", "closed-loop"])
@pytest.mark.parametrize("model", list(TRUE))
def test_intervals_from_a_noisy_step_or_closed_loop_record_hold_their_level(
        model: str, kind: str) -> None:
    """A single step or a PI loop's record at 20 dB, 50 records (seeds 5000–5049): all
    of a model's 95 % intervals together contain the truth at least 90 % of the time,
    and none of them less than 80 % (over seeds 5000–5039 the pooled coverage was 95 %
    for steps and 93 % for closed-loop records, single parameters 35–40 of 40). A
    closed-loop record here has its noise added after the loop, so the input does not
    carry it: on real closed-loop data output error is biased (docs/identification.md)."""
    inside = {name: 0 for name in TRUE[model]}
    for seed in range(50):
        t, u, y = record(model, kind, noise_db=20.0, seed=5000 + seed)
        fit = identify(t, u, y, model=model)
        for name, value in TRUE[model].items():
            lo, hi = fit.ci95[name]
            inside[name] += lo <= value <= hi
    assert sum(inside.values()) >= 0.9 * 50 * len(inside), inside
    assert min(inside.values()) >= 40, inside


@pytest.mark.parametrize("change, fragment", [
    (lambda t, u, y: (t, u, np.r_[y[:10], np.nan, y[11:]]), "NaN or infinite"),
    (lambda t, u, y: (t, np.r_[u[:10], np.inf, u[11:]], y), "NaN or infinite"),
    (lambda t, u, y: (np.r_[t[:10], t[9], t[11:]], u, y), "repeated"),
    (lambda t, u, y: (np.r_[t[:10], t[12], t[11], t[12:]], u, y), "not increasing"),
    (lambda t, u, y: (np.r_[t[:10], t[10:] + 0.03], u, y), "not uniform"),
    (lambda t, u, y: (t, np.full_like(u, 2.0), y), "constant"),
    (lambda t, u, y: (t[:10], u[:10], y[:10]), "at least"),
    (lambda t, u, y: (t, np.where(t >= 140.0, 1.0, 0.0), y), "does not move"),
])
def test_bad_records_name_the_problem(change, fragment: str) -> None:
    t, u, y = record("fopdt", "step")
    with pytest.raises(DeadtimeError, match=fragment):
        identify(*change(t, u, y), model="fopdt")


def test_too_few_samples_after_the_delay_is_an_error() -> None:
    t = np.arange(120) * DT
    u = np.where(t >= 1.0, 1.0, 0.0)
    y = exact_output(Plant((1.0,), (1.0, 1.0), 10.6), t, u)  # 4 samples respond
    with pytest.raises(DeadtimeError, match="too few samples after the delay"):
        identify(t, u, y, model="fopdt", holdout=0.0, theta_max=11.0)


def _mid_transient(model: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A PRBS record that starts 25 s after a step, before the process has settled."""
    plant = true_plant(model)
    t_all = np.arange(-300, SAMPLES) * DT
    u_all = np.where(t_all >= -25.0, 1.0, 0.0)
    prbs = np.repeat(np.random.default_rng(1).choice([-1.0, 1.0], size=40), 40)[:SAMPLES]
    u_all[300:] = 1.0 + 0.5 * prbs
    u_all[300:320] = 1.0
    y_all = exact_output(plant, t_all - t_all[0], u_all)
    return t_all[300:] - t_all[300], u_all[300:], y_all[300:]


@pytest.mark.parametrize("model", list(TRUE))
def test_a_record_that_starts_in_a_transient_needs_its_initial_state_estimated(
        model: str) -> None:
    t, u, y = _mid_transient(model)
    fit = identify(t, u, y, model=model, initial="estimate")
    for name, value in TRUE[model].items():
        assert fit.parameters[name] == pytest.approx(value, rel=1e-6), name
    assert any(name.startswith("x0_") for name in fit.parameters)
    if model != "integrating":  # its transient is over before the record starts
        steady = identify(t, u, y, model=model)
        assert max(abs(steady.parameters[n] / v - 1) for n, v in TRUE[model].items()) > 1e-3


def test_a_fit_has_the_same_bits_whatever_blas_threads_its_caller_has() -> None:
    # OpenBLAS splits a product's sums by thread: fitted under the caller's threads, a
    # model's last bits depended on the machine's cores and on the executor (Dask's
    # workers run one thread, a process pool's as many as cores); deadtime.blas. Before
    # the fix, 4 threads moved K, T and θ here in their last digits (and took 35 s, not 1).
    from threadpoolctl import threadpool_limits

    plant = Plant((1.0,), (20.0, 1.0), 1.0)  # the AMIGO batch's P1, T = 20
    t = np.linspace(-1.0, 210.0, 12_001)  # long enough for OpenBLAS to use threads
    u = (t >= 0.0).astype(float)
    y = np.where(t >= 0.0, plant.step_response(np.maximum(t, 0.0)), 0.0)
    fits = []
    for threads in (1, 4):
        with threadpool_limits(limits=threads, user_api="blas"):
            fits.append(identify(t, u, y, "fopdt", holdout=0.0, y0=0.0, u0=0.0).parameters)
    assert fits[0] == fits[1]


def test_estimating_the_initial_state_of_a_record_at_rest_finds_none() -> None:
    t, u, y = record("sopdt", "prbs")
    fit = identify(t, u, y, model="sopdt", initial="estimate")
    assert fit.parameters["theta"] == pytest.approx(TRUE["sopdt"]["theta"], rel=1e-6)
    assert abs(fit.parameters["x0_1"]) < 1e-8 and abs(fit.parameters["x0_2"]) < 1e-8
    with pytest.raises(DeadtimeError, match="initial must be one of"):
        identify(t, u, y, model="sopdt", initial="guess")


def test_free_responses_are_the_solutions_of_the_homogeneous_equation() -> None:
    """(D + 1)(D + 2) w = 0: w(0) = 0, w'(0) = 1 gives e^{−t} − e^{−2t}; w(0) = 1,
    w'(0) = 0 gives 2e^{−t} − e^{−2t}; complex poles give a damped sine."""
    from deadtime.simulate.forced import free_responses

    t = np.arange(400) * 0.05
    basis = free_responses(np.array([1.0, 3.0, 2.0]), 0.05, t.size)
    assert np.max(np.abs(basis[:, 0] - (np.exp(-t) - np.exp(-2 * t)))) < 1e-12
    assert np.max(np.abs(basis[:, 1] - (2 * np.exp(-t) - np.exp(-2 * t)))) < 1e-12
    damped = free_responses(np.array([1.0, 0.4, 4.04]), 0.05, t.size)  # poles −0.2 ± 2j
    assert np.max(np.abs(damped[:, 0] - np.exp(-0.2 * t) * np.sin(2 * t) / 2)) < 1e-12
