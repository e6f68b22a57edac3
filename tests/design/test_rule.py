"""The design's pieces without tuning: the confidence region's draws and the rule."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from deadtime.benchmark.criteria import Criteria
from deadtime.design.candidates import Tuned
from deadtime.design.choice import explanation, judge, ranked, recommended
from deadtime.design.region import _cholesky, confidence_region
from deadtime.design.spread import Spread
from deadtime.identify import identify
from deadtime.plant.model import Plant
from deadtime.structures import PID, PIPD, ModifiedSmithPredictor
from tests.identify.records import exact_output

TRUE = Plant((1.5,), (6.0, 5.5, 1.0), 3.43)


def _noisy_fit() -> object:
    rng = np.random.default_rng(11)
    t = np.arange(1500) * 0.1
    u = np.repeat(rng.choice([-1.0, 1.0], size=40), 40)[:t.size]
    u[:20] = 0.0
    y = exact_output(TRUE, t, u)
    return identify(t, u, y + rng.normal(0.0, np.std(y) / 10.0, y.size), "sopdt")


def test_the_cholesky_factor_reproduces_the_covariance() -> None:
    a = np.random.default_rng(3).normal(size=(4, 4))
    cov = a @ a.T + 1e-3 * np.eye(4)
    low = np.array(_cholesky(cov.tolist()))
    assert np.allclose(low, np.linalg.cholesky(cov), rtol=1e-12, atol=1e-14)


def test_draws_lie_in_the_95_percent_region_are_physical_and_seeded() -> None:
    fit = _noisy_fit()
    region = confidence_region(fit, 40, seed=5)
    names = list(fit.model.parameters)
    rows = [list(fit.parameters).index(n) for n in names]
    cov = fit.covariance[np.ix_(rows, rows)]
    mean = np.array([fit.parameters[n] for n in names])
    inverse = np.linalg.inv(cov)
    radius = stats.chi2.ppf(0.95, len(names))
    assert len(region.draws) == 40
    spread = []
    for values, plant in zip(region.parameters, region.draws, strict=True):
        d = np.array([values[n] for n in names]) - mean
        assert d @ inverse @ d <= radius * (1 + 1e-9)
        assert values["T"] > 0 and values["zeta"] > 0 and values["theta"] >= 0
        assert plant.delay == values["theta"]
        spread.append(d)
    # the draws fill the region, not a point: their spread in θ is of the order of its se
    assert np.std([d[-1] for d in spread]) > 0.3 * fit.stderr["theta"]
    again = confidence_region(fit, 40, seed=5)
    assert again.parameters == region.parameters
    assert confidence_region(fit, 40, seed=6).parameters != region.parameters


def _criteria(iae: float, ms: float, works: bool = True) -> Criteria:
    return Criteria(iae, 2 * iae, 1.0, 0.1, ms, 3.0, 60.0, -30.0, 30.0, True, True, 1.0,
                    works, True, True)


def _candidate(label: str, structure: object, nominal: float, worst: float, ms: float,
               interval: tuple[float, float], failures: int = 0) -> object:
    tuned = Tuned(label, 1.6, structure, {}, _criteria(nominal, 1.6), interval, None)
    return judge(tuned, Spread(nominal, worst, 1.6, ms, failures, 30), 1.6, (9.0, 11.0))


def test_the_rule_excludes_with_reasons_and_prefers_the_simpler_within_two_percent() -> None:
    msp = _candidate("MSP-PI-PD", ModifiedSmithPredictor(), 5.0, 6.0, 1.65, (8.0, 12.0))
    pipd = _candidate("PI-PD", PIPD(), 6.0, 6.1, 1.62, (7.0, 14.0))  # +1.7 %: simpler
    pid = _candidate("PID", PID(), 6.5, 6.6, 1.62, (7.0, 14.0))
    narrow = _candidate("SP-PI-PD", ModifiedSmithPredictor(), 4.0, 4.1, 1.62, (9.5, 11.0))
    wild = _candidate("FSP-PI", ModifiedSmithPredictor(), 4.0, math.inf, math.inf,
                      (8.0, 12.0), failures=3)
    high = _candidate("PI", PID(fixed={"Kd": 0.0}), 4.5, 4.6, 1.75, (8.0, 12.0))
    assert narrow.reasons and "does not cover [9, 11] s" in narrow.reasons[0]
    assert wild.reasons == ("unstable or not settling on 3 of 30 draws of the model's "
                            "uncertainty",)
    assert high.reasons == ("worst-case Ms 1.75 > 1.7",)
    order = ranked([pid, narrow, msp, high, wild, pipd])
    assert [c.label for c in order[:3]] == ["MSP-PI-PD", "PI-PD", "PID"]
    assert all(not c.qualifies for c in order[3:])
    pick = recommended(order)
    assert pick is pipd  # within 2 % of the MSP, no predictor, 4 gains
    words = explanation(order, pick, 10.0, 1.6, "load IAE")
    assert words[0].startswith("PI-PD: +1.7 % against the best (MSP-PI-PD)")
    assert any(w.startswith("SP-PI-PD is 33.3 % better at the nominal model but its delay "
                            "interval") for w in words)
    beyond = _candidate("PI-PD", PIPD(), 6.0, 6.2, 1.62, (7.0, 14.0))  # +3.3 %: not simpler
    assert recommended(ranked([msp, beyond])) is msp


def test_no_qualifying_candidate_means_no_recommendation_and_says_what_would_change_it() -> None:
    narrow = _candidate("PI-PD", PIPD(), 4.0, 4.1, 1.62, (9.5, 11.0))
    order = ranked([narrow])
    assert recommended(order) is None
    words = explanation(order, None, 10.0, 1.6, "load IAE")
    assert words[0].startswith("No structure meets the rule")
    assert "narrower delay range" in words[-1]


@pytest.mark.parametrize("draws", [-1])
def test_a_negative_number_of_draws_is_refused(draws: int) -> None:
    from deadtime.errors import DeadtimeError

    with pytest.raises(DeadtimeError, match="--draws"):
        confidence_region(_noisy_fit(), draws, 0)


def test_a_containing_structure_at_the_picks_loop_is_named_so_and_not_the_runner_up() -> None:
    sp = _candidate("SP-PI-PD", ModifiedSmithPredictor(fixed={"Kc1": 0.0, "Kc2": 0.0}), 5.0,
                    6.0, 1.62, (8.0, 12.0))
    msp = _candidate("MSP-PI-PD", ModifiedSmithPredictor(), 5.0, 6.0 * (1 - 4e-6), 1.62,
                     (8.0, 12.0))
    pipd = _candidate("PI-PD", PIPD(), 6.5, 6.5, 1.62, (7.0, 14.0))
    order = ranked([pipd, sp, msp])
    pick = recommended(order)
    assert pick is sp
    words = explanation(order, pick, 10.0, 1.6, "load IAE")
    assert words[1].startswith("MSP-PI-PD reduces to it here")
    assert words[2].startswith("Runner-up: PI-PD")
