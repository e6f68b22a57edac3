"""Margins from the exact frequency response: against python-control and the time domain."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G1, G2, G3, Scenario, make_structure, simulate, tune
from deadtime.analysis import loop_response, margins
from deadtime.cost import Objective
from deadtime.optimize import HBO
from deadtime.tuning import half_rule_fopdt, simc_pi

control = pytest.importorskip("control")


def _tuned_msp_on_g3() -> dict[str, float]:
    result = tune(G3, make_structure("msp-pipd"), HBO(pop_size=10), max_iter=8, seed=3,
                  objective=Objective.paper(10.0, 1.0), scenario=Scenario(t_final=60.0))
    return result.gains


def controllers():
    simc = simc_pi(half_rule_fopdt(G1))
    return [
        ("SIMC PI on G1", G1, make_structure("pid", fixed={"Kd": 0.0}),
         {"Kp": simc["Kp"], "Ki": simc["Ki"]}),
        ("paper HBO gains, SP + PI-PD on G2", G2, make_structure("sp-pipd", model_plant=G2),
         {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2}),
        ("HBO-tuned MSP + PI-PD on G3", G3, make_structure("msp-pipd", model_plant=G3),
         _tuned_msp_on_g3()),
    ]


@pytest.fixture(scope="module")
def cases():
    return controllers()


def test_gain_and_phase_margins_agree_with_python_control(cases) -> None:
    w = np.logspace(-4, 3, 20_001)  # python-control's FRD margins are slow on finer grids
    for name, plant, structure, gains in cases:
        ours = margins(plant, structure, gains)
        frd = control.frd(loop_response(plant, structure, gains, w), w)
        gm, pm, *_ = control.stability_margins(frd)
        assert ours.gain_margin == pytest.approx(gm, rel=1e-3), name
        assert ours.phase_margin == pytest.approx(pm, rel=1e-3, abs=1e-3), name


def test_delay_free_pi_loop_margins_match_python_control_transfer_functions() -> None:
    # Without delay python-control can compute the loop exactly from transfer functions.
    plant = G1.with_delay(0.0)
    structure = make_structure("pid", fixed={"Kd": 0.0})
    gains = {"Kp": 2.0, "Ki": 1.5}
    s = control.tf("s")
    loop = (2.0 + 1.5 / s) / (s**2 + 2 * s + 1)
    gm, pm, _, _, wgc, _ = control.stability_margins(loop)
    ours = margins(plant, structure, gains)
    assert ours.phase_margin == pytest.approx(pm, rel=1e-6)
    assert ours.gain_crossover == pytest.approx(wgc, rel=1e-6)
    assert np.isinf(ours.gain_margin) and np.isinf(gm)


def _growth(plant, structure, gains, extra: float) -> float:
    """max|e| over the last third / over the middle third of a long set-point run."""
    response = simulate(plant.with_delay(plant.delay + extra), structure, gains,
                        Scenario(t_final=300.0, disturbance=0.0))
    if response.diverged[0]:
        return float("inf")
    e = np.abs(response.e[0])
    n = e.size
    return float(e[2 * n // 3:].max() / e[n // 3: 2 * n // 3].max())


def test_delay_margin_agrees_with_simulation(cases) -> None:
    for name, plant, structure, gains in cases:
        dm = margins(plant, structure, gains).delay_margin
        assert 0.0 < dm < 50.0, name
        # the model keeps the nominal delay: only the true plant gets the extra delay
        assert _growth(plant, structure, gains, 0.9 * dm) < 1.0, f"{name}: stable below"
        assert _growth(plant, structure, gains, 1.1 * dm) > 1.0, f"{name}: unstable above"


def test_margins_cli_prints_one_json_object(capsys) -> None:
    import json

    from deadtime.cli import main

    code = main(["margins", "--plant", "G2", "--structure", "sp-pipd", "--gains",
                 "Kp1=6.8,Ki=0.54,Kd=19.4,Kp2=1.2"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("gain_margin", "phase_margin", "delay_margin", "ms", "gain_crossover",
                "phase_crossover"):
        assert key in data
    assert data["delay_margin"] == pytest.approx(
        margins(G2, make_structure("sp-pipd"), {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4,
                                               "Kp2": 1.2}).delay_margin)


def test_margins_are_floats_inside_and_inf_only_at_the_json_edge(capsys) -> None:
    import json
    import math

    from deadtime.cli import main
    from deadtime.plant import fopdt

    # PI on a delay-free first-order lag: the phase stays above −180°, so there is no
    # phase crossover and the gain margin is infinite.
    gains = {"Kp": 1.0, "Ki": 0.5}
    m = margins(fopdt(1.0, 1.0, 0.0), make_structure("pid", fixed={"Kd": 0.0}), gains)
    values = m.to_dict()
    assert all(isinstance(v, float) for k, v in values.items() if k != "gain_crossings")
    assert values["gain_crossings"] == 1
    assert values["gain_margin"] == math.inf and math.isnan(values["phase_crossover"])
    assert main(["margins", "--plant", "1/(s+1)", "--structure", "pid", "--gains",
                 "Kp=1,Ki=0.5,Kd=0"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["gain_margin"] == "inf" and data["phase_crossover"] is None
