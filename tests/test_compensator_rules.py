"""The dead-time compensators' rules, each checked by its defining property
(docs/structures.md, "Filtered Smith predictor: the rules"): the gains against their
formulas by hand; the stable rule's Fr cancels the slow pole in the load response;
the integrating rule's leaves no offset after a load step; the unstable rule's makes
the predictor S = Gn·(1 − Fr·e^{−Ls}) free of the unstable pole; the filter chosen for
±ΔL meets the robust-stability condition, fails it below, and the loop's exact
delay interval contains [L − ΔL, L + ΔL]; Hägglund's PPI is its Smith-predictor form.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from deadtime import Plant, Scenario, simulate
from deadtime.analysis import loop_response, stability_interval
from deadtime.tuning.rules import FOPDTFit, fsp_rule, ppi_rule, robustness_index

STABLE = [Plant((1.5,), (4.0, 1.0), 2.37), Plant((0.8,), (10.0, 1.0), 1.0),
          Plant((2.0,), (1.0, 1.0), 3.5)]


def _closed(design: object, plant: Plant, s: complex) -> complex:
    """C·Gn·Fr·e^{−Ls}/(1 + C·Gn) at s (the part of Y/D after Pn)."""
    g = design.gains  # type: ignore[attr-defined]
    c = g["Kp"] + g["Ki"] / s
    gn = np.polyval(plant.num, s) / np.polyval(plant.den, s)
    fr = design.structure.error_filter  # type: ignore[attr-defined]
    f = np.polyval(fr.num, s) / np.polyval(fr.den, s)
    return complex(c * gn * f * np.exp(-plant.delay * s) / (1.0 + c * gn))


@pytest.mark.parametrize("plant", STABLE, ids=str)
def test_stable_rule_gains_and_the_cancelled_slow_pole(plant: Plant) -> None:
    k, t, L = plant.num[0] / plant.den[1], plant.den[0] / plant.den[1], plant.delay
    t0, tf = 0.8 * L, 0.4 * L
    design = fsp_rule(plant, t0=t0, tf=tf)
    assert design.gains["Kp"] == pytest.approx(t / (k * t0), rel=1e-12)
    assert design.gains["Ki"] == pytest.approx(1.0 / (k * t0), rel=1e-12)
    beta = t * (1.0 - (1.0 - tf / t) * (1.0 - t0 / t) * math.exp(-L / t))
    fr = design.structure.error_filter
    assert fr.num == pytest.approx((beta, 1.0)) and fr.den == pytest.approx((tf, 1.0))
    # Y/D = Pn·[1 − C Gn Fr e^{−Ls}/(1 + C Gn)]: the bracket vanishes at Pn's pole −1/T
    # (C's zero sits there too, so look at it from beside the pole: it falls as ε)
    near = [abs(1.0 - _closed(design, plant, -1.0 / t + eps)) for eps in (1e-5, 1e-6)]
    assert near[1] < 1e-3 and near[0] / near[1] == pytest.approx(10.0, rel=1e-2)  # a zero
    # (and only thanks to β: the same filter with another β leaves the slow pole in)
    from dataclasses import replace

    from deadtime.structures import lead_lag

    other = replace(design, structure=replace(design.structure,
                                              fr=lead_lag(1.2 * beta, tf, 1)))
    assert abs(1.0 - _closed(other, plant, -1.0 / t + 1e-6)) > 1e-2


def test_integrating_rule_leaves_no_offset_after_a_load_step() -> None:
    plant = Plant((0.4,), (1.0, 0.0), 1.53)  # 0.4·e^{−1.53 s}/s
    t0, tf = 3.0, 0.8
    design = fsp_rule(plant, t0=t0, tf=tf)
    assert design.gains == {"Kp": pytest.approx(1.0 / (0.4 * t0)), "Ki": 0.0}
    assert design.beta == pytest.approx(t0 + 2 * tf + 1.53)
    offsets = []
    for dt in (0.02, 0.01):  # the sampled law's half sample of delay leaves O(dt)
        scenario = Scenario(t_final=200.0, dt=dt, disturbance=0.5, disturbance_time=20.0)
        offsets.append(simulate(plant, design.structure, design.gains, scenario).y[0, -1] - 1)
    assert abs(offsets[1]) < 1.5e-3 and offsets[0] / offsets[1] == pytest.approx(2, rel=0.05)
    scenario = Scenario(t_final=200.0, dt=0.01, disturbance=0.5, disturbance_time=20.0)
    # the classical Smith predictor with the same P controller keeps Y/Q(0)·d =
    # K·(T0 + L)·d (the bracket's s-coefficient with Fr = 1: β = Tf = 0)
    from deadtime.simulate.simulator import InternalStabilityWarning
    from deadtime.structures import FilteredSmithPredictor

    plain = FilteredSmithPredictor(controller="pi", model_plant=plant, fixed={"Ki": 0.0})
    with pytest.warns(InternalStabilityWarning, match="offset"):
        y_sp = simulate(plant, plain, design.gains, scenario).y[0]
    assert y_sp[-1] - 1.0 == pytest.approx(0.4 * (t0 + 1.53) * 0.5, rel=1e-3)


def test_unstable_rule_makes_the_predictor_free_of_the_unstable_pole() -> None:
    plant = Plant((1.0,), (2.0, -1.0), 1.0)  # e^{−s}/(2s − 1)
    design = fsp_rule(plant, t0=1.5, tf=0.6)
    tau, L = 2.0, 1.0
    fr = design.structure.error_filter
    p = 1.0 / tau  # the unstable pole: S = Gn(1 − Fr e^{−Ls}) needs a zero there
    value = 1.0 - np.polyval(fr.num, p) / np.polyval(fr.den, p) * math.exp(-L * p)
    assert abs(value) < 1e-12
    assert design.beta == pytest.approx(tau * ((1 + 0.6 / tau) ** 2 * math.exp(L / tau) - 1))
    # its primary PI puts both poles of 1 + C·Gn at −1/T0
    kc, ti = design.gains["Kp"], design.gains["Kp"] / design.gains["Ki"]
    poles = np.roots(np.polyadd(np.polymul([tau, -1.0], [ti, 0.0]), [kc * ti, kc]))
    np.testing.assert_allclose(poles, [-1.0 / 1.5, -1.0 / 1.5], rtol=1e-6)


@pytest.mark.parametrize("plant", [STABLE[0], Plant((0.4,), (1.0, 0.0), 1.53),
                                   Plant((0.8,), (5.0, -1.0), 1.2)], ids=str)
def test_the_filter_for_a_delay_uncertainty_is_the_smallest_that_is_robust(
        plant: Plant) -> None:
    """Stable, integrating and unstable (whose predictor runs as one stable system, so
    the interval does not count the model's cancelled pole: observed [0.727, 1.697] ⊇
    [0.84, 1.56], and the loop diverges at 0.97× and 1.03× its ends)."""
    delta = 0.3 * plant.delay
    design = fsp_rule(plant, t0=plant.delay, delay_uncertainty=delta)
    assert design.tf is not None
    index = robustness_index(design.structure, design.gains, plant, delta)
    assert index < 1.0
    below = fsp_rule(plant, t0=plant.delay, tf=0.99 * design.tf)
    assert robustness_index(below.structure, below.gains, plant, delta) >= 1.0
    # the condition is sufficient: the exact interval contains the whole ±ΔL
    iv = stability_interval(plant, design.structure, design.gains)
    assert iv.nominal_stable and iv.lo <= plant.delay - delta and iv.hi >= plant.delay + delta
    # and at the interval's ends the loop changes from decaying to growing
    ends = []
    if math.isfinite(iv.hi) and iv.hi < 4 * plant.delay:
        ends += [(0.98 * iv.hi, True), (1.03 * iv.hi, False)]
    if iv.lo > 0.0:
        ends += [(1.02 * iv.lo, True), (0.97 * iv.lo, False)]
    assert ends
    for theta, settles in ends:
        response = simulate(plant.with_delay(theta), design.structure, design.gains,
                            Scenario(t_final=600.0, dt=0.01, disturbance=0.0))
        e = np.abs(response.y[0] - 1.0)
        assert (bool(e[-5000:].max() < e[-25000:-20000].max())
                and not response.diverged[0]) is settles, theta


def test_the_ppi_is_its_smith_predictor_form() -> None:
    fit = FOPDTFit(1.7, 6.0, 2.2)
    design = ppi_rule(fit)
    assert design.gains == {"Kp": pytest.approx(1 / 1.7), "Ki": pytest.approx(1 / (1.7 * 6.0))}
    plant = Plant((1.7,), (6.0, 1.0), 2.2)
    # Hägglund's law, u = K(1 + 1/(sTi))e − (1/(sTi))(1 − e^{−sL})u, broken at the plant
    # input: L = C·G·e^{−θs}/(1 + (1 − e^{−sL})/(sTi)), written out here
    w = np.logspace(-3, 1, 60)
    s = 1j * w
    c = (1 / 1.7) * (1 + 1 / (6.0 * s))
    expected = c * (1.7 / (6.0 * s + 1)) * np.exp(-2.2 * s) / (1 + (1 - np.exp(-2.2 * s))
                                                                / (6.0 * s))
    np.testing.assert_allclose(loop_response(plant, design.structure, design.gains, w),
                               expected, rtol=1e-12)
    # its set-point response: the model's, delayed (C·Gm = 1/(s·Ti): 1/(1 + T s))
    response = simulate(plant, design.structure, design.gains, Scenario(disturbance=0.0))
    t = response.t
    reference = np.where(t >= 2.2, 1.0 - np.exp(-(t - 2.2) / 6.0), 0.0)
    assert np.max(np.abs(response.y[0] - reference)) < 2e-3
