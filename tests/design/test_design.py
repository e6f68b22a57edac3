"""``deadtime design`` end to end: from a synthetic step test of a plant the model
families do not contain to a recommended controller, judged on the *true* plant
against the best controller the certified benchmark finds there."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deadtime.analysis.delay_stability import stability_interval
from deadtime.analysis.sensitivity import max_sensitivity
from deadtime.benchmark.criteria import measure
from deadtime.benchmark.optimal import STRUCTURES, OptimalSettings
from deadtime.cli import main
from deadtime.design import DesignSettings, design_fit
from deadtime.design.candidates import model_case, tune_structures
from deadtime.identify import identify
from deadtime.plant.model import Plant
from tests.identify.records import exact_output

MS = 1.6


def _prbs_record(plant: Plant, dt: float, samples: int, period: int, seed: int,
                 noise: float = 0.1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A PRBS test from rest, output noise at ``noise`` × the output's spread (20 dB)."""
    rng = np.random.default_rng(seed)
    t = np.arange(samples) * dt
    u = np.repeat(rng.choice([-1.0, 1.0], size=samples // period + 1), period)[:samples]
    u[:20] = 0.0
    y = exact_output(plant, t, u)
    return t, u, y + rng.normal(0.0, noise * np.std(y), y.size)


# The README's process (a second-order one, lags 4 s and 1.5 s); an integrating one
# with a lag; a third-order one, which no model family contains.
CASES = {
    "readme": (Plant((1.5,), tuple(np.polymul([4.0, 1.0], [1.5, 1.0])), 3.43), 0.1, 1500, 40),
    "integrating": (Plant((0.2,), (3.0, 1.0, 0.0), 2.0), 0.05, 2400, 50),
    "third-order": (Plant((1.0,), tuple(np.polymul(np.polymul([2.0, 1.0], [1.0, 1.0]),
                                                   [0.5, 1.0])), 2.0), 0.05, 2400, 60),
}


def _best_on(plant: Plant) -> tuple[float, str, object]:
    """The certified benchmark's best controller on ``plant`` at Ms ≤ MS: its load IAE."""
    case = model_case(plant)
    tuned = tune_structures(case, tuple(STRUCTURES), (MS,), "load", OptimalSettings())
    working = [t for t in tuned if t.criteria is not None and t.criteria.works]
    best = min(working, key=lambda t: t.criteria.load_iae)
    return best.criteria.load_iae, best.label, case


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param("readme", marks=pytest.mark.ci_sample),
                                  "integrating", "third-order"])
def test_the_recommended_controller_holds_on_the_true_plant(name: str) -> None:
    true, dt, samples, period = CASES[name]
    fit = identify(*_prbs_record(true, dt, samples, period, seed=3), "auto")
    result = design_fit(fit, DesignSettings(ms=MS, draws=20, price_ms=()))
    pick = result.pick
    assert pick is not None, result.words
    s, gains = pick.tuned.structure, pick.tuned.gains
    lo, hi = result.delay_range
    interval = stability_interval(true, s, gains)
    ms = float(max_sensitivity(true, s, s.gains_from_mapping(gains)).ms[0])
    best, best_label, case = _best_on(true)
    ours = measure(true, s, gains, case.experiments)
    ratio = ours.load_iae / best
    print(f"{name}: model {fit.model.name}, pick {pick.label}, Ms on the true plant {ms:.3f}, "
          f"stable for [{interval.lo:.3f}, {interval.hi:.3f}] s ⊇ [{lo:.3f}, {hi:.3f}], "
          f"load IAE {ours.load_iae:.4g} vs the benchmark's best {best:.4g} ({best_label}) "
          f"= {ratio:.3f}")
    assert interval.nominal_stable and ours.works
    assert ms <= MS + 0.1
    assert interval.covers(lo, hi)
    assert ratio <= 1.10, f"{pick.label} is {100 * (ratio - 1):.1f} % above {best_label}"


def _write(path: Path, t: np.ndarray, u: np.ndarray, y: np.ndarray) -> None:
    rows = (f"{a!r},{b!r},{c!r}" for a, b, c in zip(t.tolist(), u.tolist(), y.tolist(),
                                                   strict=True))
    path.write_text("t,u,y\n" + "\n".join(rows) + "\n")


def test_a_fit_that_fails_its_diagnostics_stops_the_design_with_its_reason(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    true = CASES["readme"][0]
    t = np.arange(1500) * 0.1
    u = (t >= 2.0).astype(float)
    _write(tmp_path / "step.csv", t, u, exact_output(true, t, u))  # no noise: lag missed
    out = tmp_path / "out"
    code = main(["design", str(tmp_path / "step.csv"), "--model", "fopdt", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err[-1].startswith("deadtime: error: ") and "no design from this fopdt model" in err[-1]
    assert "the residuals are not white" in err[-1]
    assert not out.exists()  # nothing written


@pytest.mark.parametrize(("argv", "message"), [
    (["--plant", "exp(-s)/(s+1)", "DATA.csv"], "give DATA.csv or --plant EXPR"),
    (["--plant", "exp(-s)/(s+1)", "--ms", "0.9"], "must be a number > 1"),
    (["--plant", "exp(-s)/(s+1)", "--structures", "PI,PIX"], "unknown PIX"),
    (["--plant", "exp(-s)/(s+1)", "--delay-range", "2:1"], "delay range"),
    (["--plant", "exp(-s)/(s+", ], "--plant"),
    (["missing.csv"], "missing.csv: no such file"),
])
def test_bad_input_is_one_line_and_exit_status_2(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
        message: str) -> None:
    out = tmp_path / "out"
    assert main(["design", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not out.exists()


def test_design_from_a_model_writes_the_report_and_a_controller_that_exports(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "d"
    code = main(["design", "--plant", "exp(-2s)/(3s+1)", "--structures", "PI,PI-PD",
                 "--price-ms", "1.4", "--seeds", "1", "--pop", "10", "--iterations", "10",
                 "--executor", "serial", "--out", str(out)])
    assert code == 0
    data = json.loads((out / "design.json").read_text())
    assert data["recommended"] in ("PI", "PI-PD")
    assert data["delay_range"] == pytest.approx([1.8, 2.2])
    assert data["region"]["draws"] == 0
    top = data["candidates"][0]
    assert top["qualifies"] and top["Ms nominal"] <= 1.6 + 1e-6
    assert top["delay lo [s]"] <= 1.8 and top["delay hi [s]"] >= 2.2
    assert {p["ms"] for p in data["price"][top["structure"]]} == {1.4, 1.6}
    html = (out / "report.html").read_text()
    assert "data:image/png;base64" in html and data["recommended"] in html
    capsys.readouterr()
    assert main(["export", str(out / "controller.json"), "--format", "python", "--out",
                 str(tmp_path / "code")]) == 0
    assert "covered" in capsys.readouterr().out
