"""`deadtime tune` and the tune() API; python-control interop."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from deadtime import G2, ModifiedSmithPredictor, Scenario, tune
from deadtime.cli import main
from deadtime.cost import BatchCost, Objective
from deadtime.optimize import HBO


def test_tune_cli_writes_gains_history_and_figures(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code = main(["tune", "--plant", "G2", "--structure", "msp-pipd", "--optimizer", "hbo",
                 "--pop", "6", "--iterations", "3", "--seed", "4", "--fix", "Kc1=0,Kc2=0",
                 "--bounds", "Kp1=0:8", "--weights", "10,1", "--t-final", "60", "--out",
                 str(out)])
    stdout, stderr = capsys.readouterr()
    assert code == 0 and "F = " in stdout
    assert "iterations" not in stderr  # no progress bar when stderr is not a terminal
    result = json.loads((out / "result.json").read_text())
    assert result["gains"]["Kc1"] == 0.0 and result["gains"]["Kc2"] == 0.0
    assert 0.0 <= result["gains"]["Kp1"] <= 8.0
    assert result["nfev"] == 6 + 5 * 3
    with (out / "history.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert [int(r["nit"]) for r in rows] == [0, 1, 2, 3]
    assert float(rows[-1]["best_F"]) == pytest.approx(result["F"])
    # The stored F is what the stored gains cost when simulated again.
    cost = BatchCost(G2, ModifiedSmithPredictor(fixed={"Kc1": 0.0, "Kc2": 0.0}),
                     Scenario(t_final=60.0), Objective.paper(10.0, 1.0))
    g = result["gains"]
    again = cost(np.array([[g["Kp1"], g["Ki"], g["Kd"], g["Kp2"]]]))[0]
    assert again == pytest.approx(result["F"], rel=1e-12)
    for stem in ("response", "convergence"):
        assert (out / f"{stem}.png").stat().st_size > 1000
        assert (out / f"{stem}.svg").exists()


@pytest.mark.parametrize(
    ("extra", "fragment"),
    [
        (["--iterations", "3", "--budget", "100"], "not both"),
        (["--budget", "3"], "budget (3) is smaller"),
        (["--fix", "Kz=1"], "cannot fix unknown gain"),
        (["--bounds", "Kp1=5"], "NAME=LOW:HIGH"),
        (["--bounds", "Kp1=5:1"], "low < high"),
        (["--pop", "1"], "pop_size must be >= 2"),
        (["--preset", "mealpy"], "invalid choice"),
    ],
)
def test_tune_cli_rejects_bad_options(extra: list[str], fragment: str, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["tune", "--plant", "G2", "--structure", "pipd", "--optimizer", "hbo",
                 "--out", str(tmp_path / "x"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and fragment in err and err.count("\n") == 1


def test_tune_api_is_reproducible_and_respects_fixed_gains() -> None:
    structure = ModifiedSmithPredictor(fixed={"Kc2": 0.0})
    kwargs = {"scenario": Scenario(t_final=40.0), "max_iter": 3, "seed": 11}
    a = tune(G2, structure, HBO(pop_size=5), **kwargs)
    b = tune(G2, structure, HBO(pop_size=5), **kwargs)
    assert a.gains == b.gains and a.fun == b.fun
    assert a.gains["Kc2"] == 0.0
    # What tune reports is the tuned controller's own: its F and metrics re-simulated,
    # and the last point of the convergence history.
    cost = BatchCost(G2, structure, Scenario(t_final=40.0))
    free = structure.free_from_mapping(a.gains)
    assert cost(free)[0] == a.fun == a.optimization.history.best[-1]
    assert cost.metrics(free).at(0).to_dict() == a.metrics.to_dict()  # NaN → None


def test_plant_from_python_control_and_controller_export() -> None:
    control = pytest.importorskip("control")
    from deadtime.plant import from_control
    from deadtime.structures.export import controller_to_control
    from tests.fidelity.references import msp_setpoint_tf

    plant = from_control(control.tf([1.0], [1.0, 3.0, 3.0, 1.0]), 5.0)
    assert plant == G2
    gains = {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2, "Kc1": 0.5, "Kc2": 0.0}
    blocks = controller_to_control(ModifiedSmithPredictor(), gains)
    g = control.tf([1.0], [1.0, 3.0, 3.0, 1.0])
    # Delay-free set-point loop from the exported blocks vs the docs/structures.md formula.
    loop = blocks["reference"] * g / (1 + (blocks["feedback"] + blocks["Kc1"]) * g)
    num, den = msp_setpoint_tf(np.array([1.0]), np.array([1.0, 3.0, 3.0, 1.0]),
                               6.8, 0.54, 19.4, 1.2, 0.5)
    for w in (0.05, 0.3, 1.0, 4.0):
        expected = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        assert abs(complex(loop(1j * w)) - expected) <= 1e-9 * abs(expected)
    with pytest.raises(TypeError):
        from_control("not a system", 1.0)
