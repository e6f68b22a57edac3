"""Delay profiles, robust tuning, and plants the classical Smith predictor cannot handle."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G2, Scenario, get_plant, make_structure, simulate
from deadtime.cli import main
from deadtime.cost import BatchCost, Objective, delay_set_cost
from deadtime.delay import RandomWalkDelay, SineDelay, StepsDelay, parse_profile
from deadtime.optimize import PSO, minimize
from deadtime.simulate.simulator import InternalStabilityWarning


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("sine:mean=5,amplitude=6,period=30", "amplitude (6) > mean (5)"),
        ("sine:mean=-1,amplitude=0,period=30", "mean must be >= 0"),
        ("sine:mean=inf,amplitude=0,period=30", "finite"),
        ("sine:mean=5,amplitude=1,period=0", "period must be > 0"),
        ("sine:mean=5,amplitude=1", "missing parameters"),
        ("sine:mean=5,amplitude=1,period=3,wobble=2", "unknown parameter"),
        ("cosine:mean=5", "unknown delay profile 'cosine'"),
        ("steps:times=0;10,values=5", "as many values as times"),
        ("steps:times=0;10;5,values=1;2;3", "times must increase"),
        ("steps:times=1;2,values=1;2", "first time must be 0"),
        ("steps:times=0,values=-1", "value must be >= 0"),
        ("walk:start=5,step=0.1,low=6,high=7", "low <= start <= high"),
        ("walk:start=5,step=0.1,low=4,high=6,seed=-1", "seed"),
        ("walk:start=5,step=0.1,low=4,high=6,interval=0", "interval must be > 0"),
    ],
)
def test_bad_delay_profiles_are_rejected(text: str, fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment.replace("(", r"\(").replace(")", r"\)")):
        parse_profile(text)


def test_profiles_stay_non_negative_and_within_their_bounds() -> None:
    t = np.arange(0.0, 500.0, 0.01)
    walk = RandomWalkDelay(start=1.0, step=0.8, low=0.0, high=2.0, seed=4).values(t)
    assert walk.min() >= 0.0 and walk.max() <= 2.0 and np.unique(walk).size > 50
    sine = SineDelay(mean=0.5, amplitude=0.5, period=7.0).values(t)
    assert sine.min() >= 0.0 and sine.max() == pytest.approx(1.0, abs=1e-6)
    steps = StepsDelay(times=(0.0, 3.0), values_=(1.0, 2.0)).values(np.array([0, 2.99, 3.0]))
    assert steps.tolist() == [1.0, 1.0, 2.0]
    same = RandomWalkDelay(start=1.0, step=0.8, low=0.0, high=2.0, seed=4).values(t)
    np.testing.assert_array_equal(walk, same)  # seeded


def test_cli_rejects_bad_profiles_with_status_2(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["simulate", "--plant", "G2", "--structure", "msp-pipd", "--gains",
                 "Kp1=1,Ki=0.2,Kd=1,Kp2=0.2,Kc1=0.1,Kc2=0.3", "--plant-delay-profile",
                 "sine:mean=5,amplitude=6,period=30"])
    err = capsys.readouterr().err
    assert code == 2 and "amplitude (6) > mean (5)" in err and err.count("\n") == 1
    code = main(["tune", "--plant", "G2", "--structure", "pipd", "--optimizer", "pso",
                 "--out", "/nonexistent/never", "--robust", "delays=-20%,abc"])
    assert code == 2 and "not a delay error" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.ci_sample
def test_robust_tuning_lowers_the_worst_case_cost() -> None:
    structure = make_structure("msp-pipd")
    objective = Objective.paper(10.0, 1.0)
    deltas = (-0.2, -0.1, 0.0, 0.1, 0.2)
    robust = delay_set_cost(G2, structure, Scenario(), objective, deltas=deltas)
    nominal = BatchCost(G2, structure, Scenario(), objective)
    worst_nominal, worst_robust = [], []
    for seed in range(10):  # same optimizer, budget and seeds for both
        xn = minimize(nominal, PSO(pop_size=10), bounds=structure.bounds, max_iter=10,
                      seed=seed).x
        xr = minimize(robust, PSO(pop_size=10), bounds=structure.bounds, max_iter=10,
                      seed=seed).x
        worst_nominal.append(robust(xn[None, :])[0])
        worst_robust.append(robust(xr[None, :])[0])
    assert np.median(worst_robust) < np.median(worst_nominal)
    # the robust cost really is the worst member
    x = np.array([[1.0, 0.2, 1.0, 0.2, 0.1, 0.3]])
    assert robust(x)[0] == robust.each(x)[:, 0].max()


def test_modified_predictor_stabilizes_an_unstable_plant_where_the_classical_one_cannot() -> None:
    plant = get_plant("exp(-0.5s)/(s-1)")
    scenario = Scenario(t_final=60.0, disturbance=0.1, disturbance_time=30.0)
    msp = simulate(plant, make_structure("msp-pipd"),
                   {"Kp1": 2.0, "Ki": 0.5, "Kd": 0.5, "Kp2": 0.0, "Kc1": 3.0, "Kc2": 1.3},
                   scenario)
    assert not msp.diverged[0] and abs(msp.y[0, -1] - 1.0) < 0.01
    with pytest.warns(InternalStabilityWarning, match="cannot be internally stable"):
        sp = simulate(plant, make_structure("sp-pipd"),
                      {"Kp1": 2.0, "Ki": 0.5, "Kd": 0.5, "Kp2": 3.0}, scenario)
    # The same set-point loop tracks, then the load disturbance runs away.
    before = sp.t < 30.0
    assert np.all(np.isfinite(sp.y[0, before])) and abs(sp.y[0, 2999] - 1.0) < 0.02
    assert sp.diverged[0]


def test_integrating_plant_is_simulated_exactly_and_warned_about() -> None:
    plant = get_plant("exp(-2s)/s")
    response = simulate(plant, make_structure("open-loop"), {"K": 0.5},
                        Scenario(t_final=10.0, disturbance=0.0))
    expected = 0.5 * np.clip(response.t - 2.0, 0.0, None)  # a delayed ramp
    np.testing.assert_allclose(response.y[0], expected, atol=1e-12)
    with pytest.warns(InternalStabilityWarning, match="integrating"):
        BatchCost(plant, make_structure("sp-pi"))


def test_sweep_over_delay_and_gain_mismatch() -> None:
    from deadtime.study.robustness import sweep

    structure = make_structure("msp-pipd")
    gains = {"Kp1": 1.0, "Ki": 0.2, "Kd": 1.0, "Kp2": 0.2, "Kc1": 0.1, "Kc2": 0.3}
    points = sweep(G2, structure, gains, deltas=(-0.1, 0.0, 0.1),
                   gain_factors=(0.8, 1.0, 1.25),
                   profiles=(SineDelay(mean=5.0, amplitude=0.5, period=30.0),))
    assert len(points) == 3 * 3 + 1
    nominal = next(p for p in points if p.delta == 0.0 and p.gain_factor == 1.0)
    expected = BatchCost(G2, make_structure("msp-pipd", model_plant=G2))(
        np.array([[1.0, 0.2, 1.0, 0.2, 0.1, 0.3]]))[0]
    assert nominal.F == expected
    assert len({round(p.F, 9) for p in points}) == len(points)  # every case differs
    assert points[-1].profile.startswith("sine") and points[-1].varying


def test_msp_can_be_tuned_on_an_unstable_plant() -> None:
    from deadtime import tune
    from deadtime.optimize import HBO

    plant = get_plant("exp(-0.5s)/(s-1)")
    structure = make_structure("msp-pipd", bounds_override={"Kc2": (0.0, 2.0)})
    result = tune(plant, structure, HBO(pop_size=12), max_iter=8, seed=0,
                  objective=Objective.paper(10.0, 1.0),
                  scenario=Scenario(t_final=60.0, disturbance_time=30.0))
    assert result.metrics.diverged is False
    assert result.gains["Kc2"] > 1.0  # the disturbance loop needs Kc2·K > 1 to be stable
    assert result.metrics.iae < 2.0
