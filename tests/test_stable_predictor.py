"""The filtered Smith predictor's stable realization on an unstable model
(``deadtime.simulate.stable_predictor``, docs/structures.md §4b) against its
definition S = Gn·(1 − Fr·e^{−Ls}), evaluated here from the polynomials; its FIR
against the closed-form integral; which filters cancel a pole."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from deadtime import Plant
from deadtime.simulate.stable_predictor import stable_predictor
from deadtime.structures import lead_lag
from deadtime.structures.filters import PredictionFilter, cancelled_poles
from deadtime.tuning.rules import fsp_rule


def _cancelling(plant: Plant, p: float, tf: float):  # type: ignore[no-untyped-def]
    """(1 + βs)/(1 + Tf s)² with Fr(p)·e^{−Lp} = 1."""
    return lead_lag(((1 + tf * p) ** 2 * math.exp(plant.delay * p) - 1) / p, tf, 2)


FOPDT = Plant((0.8,), (5.0, -1.0), 1.2)
SECOND = Plant((2.0,), tuple(np.polymul([2.0, -1.0], [0.25, 1.0])), 0.537)
CASES = {"unstable FOPDT": (FOPDT, fsp_rule(FOPDT, t0=3.0, tf=1.0).structure.error_filter),
         "second order": (SECOND, _cancelling(SECOND, 0.5, 0.4))}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_realization_is_the_predictor_it_replaces(case: str) -> None:
    plant, fr = CASES[case]
    split = stable_predictor(plant, fr)
    assert split is not None
    assert np.all(np.linalg.eigvals(split.a).real < 0)  # every part stable
    for w in np.logspace(-3, 2, 40):
        s = 1j * w
        parts = np.linalg.solve(s * np.eye(split.order) - split.a, split.b)
        # Gs − Hs·e^{−Ls}, and the FIR in closed form: Cu(sI − Au)⁻¹(I − e^{−(sI − Au)L})Bu
        rest = split.c_now @ parts - split.c_delayed @ parts * np.exp(-s * plant.delay)
        shifted = s * np.eye(split.fir_a.shape[0]) - split.fir_a
        fir = split.fir_c @ np.linalg.solve(
            shifted, (np.eye(shifted.shape[0]) - expm(-shifted * plant.delay)) @ split.fir_b)
        gn = np.polyval(plant.num, s) / np.polyval(plant.den, s)
        exact = gn * (1.0 - np.polyval(fr.num, s) / np.polyval(fr.den, s)
                      * np.exp(-s * plant.delay))
        assert abs(rest + fir - exact) <= 1e-9 * abs(gn), w


def test_the_fir_taps_integrate_its_kernel() -> None:
    """K/(Ts − 1): the kernel is (K/T)·e^{t/T} on [0, L), its integral K(e^{L/T} − 1);
    L = 1.2 is 120 whole samples at dt = 0.01, 1.234 is 123 and a fraction."""
    for delay, taps in ((1.2, 120), (1.234, 124)):
        plant = FOPDT.with_delay(delay)
        split = stable_predictor(plant, _cancelling(plant, 0.2, 1.0))
        assert split is not None
        w = split.taps(0.01)
        assert w.size == taps
        assert w.sum() == pytest.approx(0.8 * (math.exp(delay / 5.0) - 1.0), rel=1e-12)
        # tap j: ∫ over [j·dt, (j+1)·dt] of (K/T)e^{t/T} = K(e^{(j+1)dt/T} − e^{j·dt/T})
        j = np.arange(120)
        np.testing.assert_allclose(w[:120], 0.16 * 5.0 * (np.exp((j + 1) * 0.01 / 5.0)
                                                          - np.exp(j * 0.01 / 5.0)),
                                   rtol=1e-11)


def test_which_filters_cancel_the_unstable_poles() -> None:
    fr = CASES["unstable FOPDT"][1]
    assert cancelled_poles(FOPDT, fr) == 1
    assert cancelled_poles(SECOND, CASES["second order"][1]) == 1
    assert cancelled_poles(FOPDT, lead_lag(4.0, 1.0, 2)) == 0  # misses it
    assert stable_predictor(FOPDT, lead_lag(4.0, 1.0, 2)) is None
    assert cancelled_poles(FOPDT, PredictionFilter()) == 0  # Fr = 1
    stable = Plant((1.0,), (5.0, 1.0), 1.2)
    assert cancelled_poles(stable, fr) == 0 and stable_predictor(stable, fr) is None
    double = Plant((1.0,), tuple(np.polymul([5.0, -1.0], [5.0, -1.0])), 1.2)
    assert cancelled_poles(double, _cancelling(double, 0.2, 1.0)) == 0  # repeated pole
