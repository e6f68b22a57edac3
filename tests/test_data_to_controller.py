"""The whole path of docs/cli.md: a bump test → ``deadtime identify`` → robust
``deadtime tune`` over the identified delay's range → ``deadtime export`` → the
exported Python controller in closed loop with a plant that is not the model.

The closed loop here is simulated independently of the project: scipy's ZOH
discretization of the true plant and a delay line of whole samples, the exported
controller called once per sample as it would be on hardware.
"""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from scipy import signal

from deadtime import Plant
from deadtime.cli import main
from tests.identify.records import exact_output

# The process: second order (lags 4 s and 1.5 s), gain 1.5, delay 3.43 s; the
# model fitted to it is first order, so the model is wrong by construction.
TRUE = Plant((1.5,), tuple(np.polymul([4.0, 1.0], [1.5, 1.0]).tolist()), 3.43)
U0, Y0 = 40.0, 3.0
DT = 0.05


def _bump_test(path: Path) -> None:
    """A PRBS test around (U0, Y0), sampled at 0.1 s, with output noise at 20 dB."""
    rng = np.random.default_rng(7)
    t = np.arange(1500) * 0.1
    u = np.repeat(rng.choice([-1.0, 1.0], size=40), 40)[:t.size]
    u[:20] = 0.0
    y = exact_output(TRUE, t, u)
    y = y + rng.normal(0.0, np.std(y) / 10.0, y.size)
    rows = (f"{float(a)!r},{float(b) + U0!r},{float(c) + Y0!r}" for a, b, c in zip(t, u, y,
                                                                                  strict=True))
    path.write_text("time,valve,level\n" + "\n".join(rows) + "\n")


def _closed_loop(controller: ModuleType, delay: float, gain: float) -> tuple[np.ndarray, ...]:
    """Set point Y0 → Y0 + 1 at 1 s, a load step −0.3 at the plant input at 100 s."""
    plant = Plant(tuple(gain * c for c in TRUE.num), TRUE.den)
    a, b, c, d = signal.tf2ss(plant.num, plant.den)
    ad, bd, cd, _, _ = signal.cont2discrete((a, b, c, d), DT, method="zoh")
    line = [0.0] * round(delay / DT)
    x = np.zeros(a.shape[0])
    law = controller.Controller()
    law.reset(U0, Y0)
    t = np.arange(round(200.0 / DT)) * DT
    y = np.empty(t.size)
    u = np.empty(t.size)
    for k, tk in enumerate(t):
        y[k] = float((cd @ x)[0]) + Y0
        u[k] = law.step(Y0 + (1.0 if tk >= 1.0 else 0.0), y[k])
        line.append(u[k] - U0 - (0.3 if tk >= 100.0 else 0.0))
        x = ad @ x + bd[:, 0] * line.pop(0)
    return t, y, u


@pytest.mark.parametrize(("delay", "gain"), [(3.43, 1.5), (3.2, 1.35), (3.7, 1.65)])
def test_from_a_bump_test_to_a_controller_that_holds_on_the_real_process(
        tmp_path: Path, delay: float, gain: float, capsys: pytest.CaptureFixture[str],
        exported: ModuleType) -> None:
    t, y, u = _closed_loop(exported, delay, gain)
    assert np.all(np.isfinite(y)) and np.max(np.abs(y - Y0)) < 2.0
    before, after = t < 100.0, t >= 100.0
    assert abs(y[before][-1] - (Y0 + 1.0)) < 0.01  # settled on the set point
    assert np.max(np.abs(y[t >= 190.0] - (Y0 + 1.0))) < 0.01  # load rejected
    assert np.max(np.abs(y[after] - (Y0 + 1.0))) < 0.5
    assert np.allclose(u[:10], U0)  # bumpless: at rest until the set point moves


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> ModuleType:
    work = tmp_path_factory.mktemp("path")
    _bump_test(work / "bump.csv")
    assert main(["identify", str(work / "bump.csv"), "--time", "time", "--input", "valve",
                 "--output", "level", "--model", "fopdt", "--out", str(work / "id")]) == 0
    ident = json.loads((work / "id" / "identification.json").read_text())
    theta = ident["parameters"]["theta"]
    lo, hi = ident["theta_interval"]
    assert lo < theta < hi
    # the range the identify command proposes: the interval, at least ±10 %
    lo, hi = min(lo, 0.9 * theta), max(hi, 1.1 * theta)
    assert main(["tune", "--plant", ident["plant"], "--structure", "msp-pipd",
                 "--optimizer", "hbo", "--iterations", "8", "--pop", "12",
                 "--derivative", "filtered", "--dt", str(DT), "--delay-range", f"{lo}:{hi}",
                 "--out", str(work / "tuned")]) == 0
    result = json.loads((work / "tuned" / "result.json").read_text())
    stable_lo, stable_hi = result["robustness"]["delay_interval"]
    assert stable_lo < lo and hi < stable_hi  # the tuned loop covers the range
    assert main(["export", str(work / "tuned" / "result.json"), "--format", "python",
                 "--out", str(work / "ctl")]) == 0
    module = ModuleType("controller")
    exec(compile((work / "ctl" / "controller.py").read_text(), "controller.py", "exec"),
         module.__dict__)
    assert module.DT == DT
    return module
