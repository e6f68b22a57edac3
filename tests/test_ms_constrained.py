"""Ms-constrained tuning: Ms against an independent reference, the cost's values, and
tuned controllers that keep the bound (and sit on it where the unconstrained optimum
is above it).

The reference: with a load d at the plant input, y = G e^{-θs}·(u + d), so the
sensitivity at the plant input is S = (Y/D)/(G e^{-θs}), and Y/D is the exact
closed loop of each structure (docs/structures.md): with a perfect model

    PI-PD, PID:  S = 1/(1 + (C + F)·G e^{-θs})
    MSP + PI-PD: S = [1 + G(C+F+Kc1) − (C+F)·G e^{-θs}] / {[1 + G(C+F+Kc1)]·[1 + Kc2·G e^{-θs}]}
    FSP:         S = 1 − C·G·Fr·e^{-θs}/(1 + C·G)

evaluated here on a 2·10⁶-point log grid with numpy alone.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deadtime import G1, G2, G3, Plant, Scenario, get_plant, make_structure, tune
from deadtime.analysis.sensitivity import max_sensitivity
from deadtime.cli import main
from deadtime.cost import BatchCost, Objective
from deadtime.cost.sensitivity import SensitivityConstrainedCost
from deadtime.errors import Infeasible
from deadtime.optimize import HBO
from deadtime.structures import Structure, lead_lag

W = np.logspace(-4, 3, 2_000_001)
FOPDT_LAG = get_plant("exp(-1s)/(1+4s)")  # lag-dominant
FOPDT_DELAY = get_plant("exp(-3s)/(1+s)")  # delay-dominant


def _reference_ms(plant: Plant, structure: Structure, gains: dict[str, float]) -> float:
    s = 1j * W
    g = np.polyval(plant.num, s) / np.polyval(plant.den, s)
    gd = g * np.exp(-s * plant.delay)
    filtered = structure.derivative == "filtered"
    deriv = s / (1 + s / structure.filter_n) if filtered else s
    key = structure.key
    if key == "pid":
        sens = 1 / (1 + (gains["Kp"] + gains["Ki"] / s + gains["Kd"] * deriv) * gd)
    elif key == "pipd":
        cf = gains["Kp1"] + gains["Ki"] / s + gains["Kp2"] + gains["Kd"] * deriv
        sens = 1 / (1 + cf * gd)
    elif key == "msp-pipd":
        cf = gains["Kp1"] + gains["Ki"] / s + gains["Kp2"] + gains["Kd"] * deriv
        inner = 1 + g * (cf + gains["Kc1"])
        sens = (inner - cf * gd) / (inner * (1 + gains["Kc2"] * gd))
    elif key == "fsp-pipd":  # the feedback C_y = Kp1 + Kp2 + Ki/s + Kd·D acts on ŷ
        c = gains["Kp1"] + gains["Kp2"] + gains["Ki"] / s + gains["Kd"] * deriv
        fr = structure.error_filter
        f = np.polyval(fr.num, s) / np.polyval(fr.den, s)
        sens = 1 - c * gd * f / (1 + c * g)
    elif key.startswith("fsp-pi"):
        c = gains["Kp"] + gains["Ki"] / s
        fr = structure.error_filter
        f = np.polyval(fr.num, s) / np.polyval(fr.den, s)
        sens = 1 - c * gd * f / (1 + c * g)
    else:
        raise AssertionError(key)
    return float(np.max(np.abs(sens)))


CASES = [
    ("PID on G1", G1, make_structure("pid"), {"Kp": 0.6, "Ki": 0.25, "Kd": 0.5}),
    ("PI-PD on the lag-dominant FOPDT", FOPDT_LAG, make_structure("pipd"),
     {"Kp1": 1.5, "Ki": 0.6, "Kd": 0.4, "Kp2": 0.3}),
    ("MSP + PI-PD on G3", G3, make_structure("msp-pipd"),
     {"Kp1": 1.2, "Ki": 0.35, "Kd": 0.5, "Kp2": 0.1, "Kc1": 0.2, "Kc2": 0.3}),
    ("MSP + PI-PD on G2 (paper gains)", G2, make_structure("msp-pipd"),
     {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2, "Kc1": 0.0, "Kc2": 0.0}),
    ("FSP-PI on the delay-dominant FOPDT", FOPDT_DELAY,
     make_structure("fsp-pi", fr=lead_lag(0.8, 0.4)), {"Kp": 0.7, "Ki": 0.6}),
]


@pytest.mark.parametrize(("name", "plant", "structure", "gains"), CASES,
                         ids=[c[0] for c in CASES])
def test_ms_agrees_with_the_exact_closed_loop_on_a_finer_grid(
        name: str, plant: Plant, structure: Structure, gains: dict[str, float]) -> None:
    reference = _reference_ms(plant, structure, gains)
    ours = max_sensitivity(plant, structure, structure.gains_from_mapping(gains)).ms[0]
    assert ours == pytest.approx(reference, abs=1e-3), name
    assert reference > 1.05  # a loop with a real peak, not the trivial |S| = 1


def test_a_batch_gives_each_candidates_own_ms() -> None:
    _, plant, structure, gains = CASES[2]
    one = structure.gains_from_mapping(gains)
    batch = np.vstack([one, one * 0.5, one * 1.5])
    ms = max_sensitivity(plant, structure, batch).ms
    for row, value in zip(batch, ms, strict=True):
        single = max_sensitivity(plant, structure, row[None, :]).ms[0]
        assert value == pytest.approx(single, rel=1e-12)
    assert ms[1] < ms[0] < ms[2]  # the gentler the gains, the smaller the peak


def test_the_constrained_cost_keeps_feasible_values_and_grades_the_rest() -> None:
    structure = make_structure("pid")
    scenario = Scenario(t_final=60.0)
    inner = BatchCost(G1, structure, scenario, Objective())
    base = Objective().penalty_base(scenario)
    cost = SensitivityConstrainedCost(inner, G1, structure, 1.6, base)
    gentle = {"Kp": 0.3, "Ki": 0.1, "Kd": 0.2}
    sharp = {"Kp": 0.6, "Ki": 0.25, "Kd": 0.5}
    sharper = {"Kp": 0.65, "Ki": 0.3, "Kd": 0.5}
    unstable = {"Kp": 2.5, "Ki": 1.0, "Kd": 0.0}  # grows, but stays bounded over 60 s
    wild = {"Kp": 10.0, "Ki": 2.0, "Kd": 25.0}  # diverges
    x = np.array([[g["Kp"], g["Ki"], g["Kd"]]
                  for g in (gentle, sharp, sharper, unstable, wild)])
    ms = [_reference_ms(G1, structure, g) for g in (gentle, sharp, sharper)]
    assert ms[0] < 1.6 < ms[1] < ms[2]
    values = cost(x)
    plain = inner(x)
    assert values[0] == plain[0]  # a feasible controller keeps its F, to the last bit
    for i in (1, 2):  # above the bound: base·(1 + 1 − bound/Ms), graded by Ms
        assert values[i] == pytest.approx(base * (2.0 - 1.6 / ms[i]), rel=1e-6)
    assert base <= values[1] < values[2] < 2 * base
    # unstable at θ0 (the exact check) though bounded: as if Ms were infinite
    assert plain[3] < base and values[3] == pytest.approx(1.999 * base, rel=1e-12)
    assert values[4] >= 2 * base  # diverged in the inner cost: its penalty, shifted
    assert values[4] == pytest.approx(plain[4] + base, rel=1e-12)
    # thresholds: what can win is exact, what cannot is above its threshold
    thresholds = np.array([values[0] + 1.0, values[0], 1.5 * base, 10 * base, 1.2 * base])
    below = cost.below(x, thresholds)
    assert below[0] == values[0] and below[1] > thresholds[1]
    assert below[2] == values[2] and below[3] == values[3] and below[4] > thresholds[4]
    assert cost.feasible(x).tolist() == [True, False, False, False, False]


def test_under_a_feasible_threshold_only_what_is_within_the_bound_is_checked_for_stability(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """With ``ms_first``, a candidate that can win only if feasible (its threshold below
    base) and whose Ms is above the bound is penalized without the exact stability
    check; the rest keep their values; without thresholds, or without ``ms_first``,
    every bounded candidate is checked."""
    from deadtime.cost import joint

    structure = make_structure("pid")
    scenario = Scenario(t_final=60.0)
    inner = BatchCost(G1, structure, scenario, Objective())
    base = Objective().penalty_base(scenario)
    cost = SensitivityConstrainedCost(inner, G1, structure, 1.6, base, ms_first=True)
    x = np.array([[0.3, 0.1, 0.2], [0.6, 0.25, 0.5], [0.65, 0.3, 0.5]])  # Ms < 1.6 < Ms < Ms
    checked: list[int] = []
    original = joint.delay_coverage

    def counting(plant, structure, gains, low, high):  # type: ignore[no-untyped-def]
        checked.append(len(gains))
        return original(plant, structure, gains, low, high)

    monkeypatch.setattr(joint, "delay_coverage", counting)
    exact = cost(x)
    assert sum(checked) == 3 and exact[0] < base <= exact[1] < exact[2]
    thresholds = np.full(3, exact[0] * 1.5)
    assert (inner.below(x, thresholds) <= thresholds).all()  # none abandoned by the IAE
    checked.clear()
    below = cost.below(x, thresholds)
    assert sum(checked) == 1  # the first only: the others' Ms is above the bound
    assert below[0] == exact[0] and (below[1:] > thresholds[1:]).all()
    assert below[1:].tolist() == exact[1:].tolist()  # stable loops: the same grading
    checked.clear()  # without ms_first (a global search's cost): every one checked
    SensitivityConstrainedCost(inner, G1, structure, 1.6, base).below(x, thresholds)
    assert sum(checked) == 3


def _tuned(plant: Plant, structure: Structure, ms_max: float | None, seed: int = 1):
    objective = Objective.paper(10.0, 1.0, ms_max=ms_max)
    return tune(plant, structure, HBO(pop_size=16), max_iter=15, seed=seed,
                objective=objective, scenario=Scenario(t_final=80.0))


PLANTS = [("G1", G1), ("G2", G2), ("G3", G3), ("FOPDT lag-dominant", FOPDT_LAG),
          ("FOPDT delay-dominant", FOPDT_DELAY)]


@pytest.mark.parametrize(("name", "plant"), PLANTS, ids=[p[0] for p in PLANTS])
def test_tuned_controllers_keep_the_bound_and_sit_on_it_when_it_binds(
        name: str, plant: Plant) -> None:
    bound = 1.4
    structure = make_structure("msp-pipd") if plant in (G1, G2, G3) else make_structure("fsp-pi")
    free = _tuned(plant, structure, None)
    held = _tuned(plant, structure, bound)
    free_ms = _reference_ms(plant, structure, free.gains)
    held_ms = _reference_ms(plant, structure, held.gains)
    assert held_ms <= bound + 1e-3, name
    if free_ms > bound + 0.05:  # the unconstrained optimum is above the bound: it binds
        assert held_ms > bound - 0.05, f"{name}: Ms {held_ms:.4f} well inside the bound"
        assert held.fun > free.fun  # and it costs F


def test_the_cli_prints_ms_and_result_json_keeps_the_bound(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from deadtime.tuning.record import load_tuned

    out = tmp_path / "run"
    assert main(["tune", "--plant", "G1", "--structure", "pid", "--optimizer", "hbo",
                 "--bounds", "Kp=0:1,Ki=0:0.5,Kd=0:1", "--iterations", "8", "--pop", "10",
                 "--weights", "10,1", "--ms-max", "1.5", "--delay-range", "-10%:10%",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "<= 1.5, the bound it was tuned for" in printed
    data = json.loads((out / "result.json").read_text())
    assert data["ms_max"] == 1.5 and data["robustness"]["ms"] <= 1.5 + 1e-9
    assert load_tuned(out / "result.json").loop.objective.ms_max == 1.5
    assert main(["tune", "--plant", "G1", "--structure", "pid", "--optimizer", "hbo",
                 "--ms-max", "1", "--out", str(tmp_path / "never")]) == 2
    assert "--ms-max: must be > 1" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()


def test_no_controller_under_the_bound_is_one_clear_error() -> None:
    structure = make_structure("pid", bounds_override={"Kp": (3.0, 4.0)})  # all far too aggressive
    with pytest.raises(Infeasible, match=r"no pid controller found with Ms <= 1.4"):
        tune(G1, structure, HBO(pop_size=6), max_iter=2, seed=0,
             objective=Objective(ms_max=1.4), scenario=Scenario(t_final=40.0))


def test_a_bound_is_campaign_content_only_when_set() -> None:
    from deadtime.campaign import campaign_from_mapping

    def ids(objective: dict[str, object]) -> set[str]:
        spec = {"campaign": {"plants": ["G1"], "structures": ["pid"], "seeds": 1,
                             "optimizers": [{"name": "random"}],
                             "objectives": {"o": objective}}}
        return {r.run_id for r in campaign_from_mapping(spec).runs()}

    assert ids({"w1": 1, "w2": 1}) == ids({"w1": 1, "w2": 1, "ms_max": ""})
    assert ids({"w1": 1, "w2": 1}).isdisjoint(ids({"w1": 1, "w2": 1, "ms_max": 1.6}))


def test_the_app_page_carries_the_bound_and_names_a_bad_one() -> None:
    from deadtime.app.loop import FieldError, page_loop

    page = {"plant": "G1", "structure": "pid", "gains": {"Kp": 0.3, "Ki": 0.1, "Kd": 0.2},
            "fixed": {}, "scenario": {}, "w1": "1", "w2": "1", "delay_range": "",
            "ms_max": "1.6"}
    assert page_loop(page).objective.ms_max == 1.6
    assert page_loop(page | {"ms_max": ""}).objective.ms_max is None
    with pytest.raises(FieldError) as caught:
        page_loop(page | {"ms_max": "0.8"})
    assert caught.value.field == "ms_max" and "> 1" in str(caught.value)
