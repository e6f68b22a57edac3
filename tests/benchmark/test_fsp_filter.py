"""The tuned FSP's filter (``optimal.tuned_fsp_filter``): with a primary controller that
integrates, a load step on an integrating plant leaves no offset — the rule's filter,
made for its proportional controller, leaves −K·T0 (docs/benchmark.md, "The FSP's
filter", the expansion at s = 0)."""

from __future__ import annotations

import pytest

from deadtime.benchmark.models import PlantModel
from deadtime.benchmark.optimal import tuned_fsp_filter
from deadtime.cost.loop import Loop
from deadtime.cost.objective import Objective
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import make_structure
from deadtime.tuning.rules import fsp_filter_integrating

K, L = 0.8, 0.5
PLANT = Plant((K,), (1.0, 0.0), L)  # the model is exact: K·e^{−Ls}/s
MODEL = PlantModel("integrating", K, 0.0, L, PLANT, str(PLANT), 100.0)


def _final_output(fr, controller: str, gains: dict[str, float], dt: float = 0.01) -> float:
    structure = make_structure(f"fsp-{controller}", model_plant=PLANT, fr=fr)
    load = Scenario(t_final=150.0, dt=dt, reference=0.0, disturbance=1.0,
                    disturbance_time=0.0)
    run = Loop(PLANT, structure, gains, load, Objective({"iae": 1.0})).evaluate()
    return float(run.response.y[0][-1])


@pytest.mark.parametrize(("controller", "gains"), [
    ("pi", {"Kp": 1.0, "Ki": 0.2}),
    ("pi", {"Kp": 0.4, "Ki": 0.05}),
    ("pipd", {"Kp1": 0.8, "Ki": 0.2, "Kd": 0.1, "Kp2": 0.3}),
])
def test_no_load_offset_with_integral_action(controller, gains):
    """What is left is the sampling's: about K·dt/2 (the hold delays the load's effect
    on the model by half a sample), halved with dt, against K·T0 = 0.4 of the rule's."""
    coarse = _final_output(tuned_fsp_filter(MODEL), controller, gains, dt=0.01)
    fine = _final_output(tuned_fsp_filter(MODEL), controller, gains, dt=0.005)
    assert abs(coarse) <= K * 0.01
    assert fine == pytest.approx(coarse / 2, rel=0.05)


def test_the_rule_s_filter_leaves_an_offset_with_a_tuned_pi():
    t0 = L  # the rule's T0, and Tf = T0/2 as the tuned filter's
    offset = _final_output(fsp_filter_integrating(K, L, t0, t0 / 2.0), "pi",
                           {"Kp": 1.0, "Ki": 0.2})
    assert abs(offset) == pytest.approx(K * t0, rel=0.02)
