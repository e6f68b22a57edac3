"""The ``deadtime simulate`` contract: outputs, JSON, and one-line errors with status 2."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from deadtime import G2, ModifiedSmithPredictor, simulate
from deadtime.cli import main

G2_HBO = "Kp1=6.8,Ki=0.54,Kd=19.4,Kp2=1.2,Kc1=0.5,Kc2=0"


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def test_simulate_writes_the_trajectory_and_prints_every_cost(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "g2.csv"
    code, out, _ = run(capsys, "simulate", "--plant", "G2", "--structure", "msp-pipd",
                       "--gains", G2_HBO, "--out", str(target), "--json")
    assert code == 0
    summary = json.loads(out)
    for key in ("iae", "ise", "itae", "itse", "iau", "isu", "overshoot", "rise_time",
                "settling_time", "F", "diverged"):
        assert key in summary
    assert summary["F"] == pytest.approx(summary["iae"] + summary["iau"], rel=1e-12)
    with target.open() as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "r", "y", "u"]
    assert len(rows) == 10_002
    y = np.array([float(r[2]) for r in rows[1:]])
    gains = {"Kp1": 6.8, "Ki": 0.54, "Kd": 19.4, "Kp2": 1.2, "Kc1": 0.5, "Kc2": 0.0}
    np.testing.assert_array_equal(y, simulate(G2, ModifiedSmithPredictor(), gains).y[0])
    assert not list(tmp_path.glob(".*.tmp"))  # the temporary file was renamed away


def test_model_delay_mismatch_changes_the_response(capsys: pytest.CaptureFixture[str]) -> None:
    base = ["simulate", "--plant", "G2", "--structure", "msp-pipd", "--gains", G2_HBO, "--json"]
    _, matched, _ = run(capsys, *base)
    _, mismatched, _ = run(capsys, *base, "--model-delay", "4.5")
    assert json.loads(matched)["iae"] != json.loads(mismatched)["iae"]


def test_standalone_paper_gains_are_flagged(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "simulate", "--plant", "G2", "--structure", "pipd",
                       "--gains", "Kp1=6.8,Ki=0.54,Kd=19.4,Kp2=1.2", "--json")
    summary = json.loads(out)
    assert code == 0 and summary["diverged"] is True and summary["diverged_at"] > 0


@pytest.mark.parametrize(
    ("args", "fragment"),
    [
        (["--plant", "exp(-5s)/(s+1", "--structure", "pipd", "--gains", "Kp1=1"], "position 13"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=1"], "missing gains"),
        (["--plant", "G2", "--structure", "nope", "--gains", "Kp1=1"], "invalid choice"),
        (["--plant", "G2", "--structure", "pipd"], "--gains"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=x,Ki=1,Kd=1,Kp2=1"],
         "not a number"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=nan,Ki=1,Kd=1,Kp2=1"],
         "finite"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=1,Kp1=2"], "given twice"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=1,Ki=1,Kd=1,Kp2=1",
          "--dt", "0"], "--dt"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=1,Ki=1,Kd=1,Kp2=1",
          "--dt", "0.3"], "multiple of dt"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=1,Ki=1,Kd=1,Kp2=1",
          "--disturbance", "0.1@abc"], "AMPLITUDE@TIME"),
        (["--plant", "G2", "--structure", "msp-pipd", "--gains", G2_HBO,
          "--model-delay", "-1"], "model-delay"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=1,Ki=1,Kd=1,Kp2=1",
          "--model-delay", "4"], "no predictor"),
        (["--plant", "s/(s+1)", "--structure", "pipd", "--gains", "Kp1=1,Ki=1,Kd=1,Kp2=1"],
         "strictly proper"),
        (["--plant", "G2", "--structure", "pipd", "--gains", "Kp1=1,Ki=1,Kd=1,Kp2=1",
          "--weights", "1"], "--weights"),
    ],
)
def test_bad_input_exits_2_with_one_line(
    args: list[str], fragment: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run(capsys, "simulate", *args)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("deadtime: error:")
    assert fragment in lines[0]


def test_unwritable_output_is_an_error_not_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = run(capsys, "simulate", "--plant", "G2", "--structure", "msp-pipd",
                       "--gains", G2_HBO, "--out", str(blocker / "sub" / "out.csv"))
    assert code == 2 and "Traceback" not in err and err.count("\n") == 1


def test_console_script_runs_in_a_fresh_process() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "deadtime.cli", "simulate", "--plant", "G2", "--structure",
         "pipd", "--gains", "Kp1=1"],
        capture_output=True, text=True, check=False,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    assert result.stderr.strip().startswith("deadtime: error: --gains: pipd: missing gains")


def test_an_internal_bug_keeps_its_traceback(monkeypatch: pytest.MonkeyPatch) -> None:
    # User mistakes are DeadtimeError (exit 2, one line); anything else is a bug and
    # must not be disguised as a usage error.
    from deadtime.simulate import Simulator

    def broken(*args: object, **kwargs: object) -> None:
        raise ValueError("an internal bug")

    monkeypatch.setattr(Simulator, "run", broken)
    with pytest.raises(ValueError, match="an internal bug"):
        main(["simulate", "--plant", "G2", "--structure", "pipd", "--gains",
              "Kp1=1,Ki=0.1,Kd=1,Kp2=0.5"])


def test_importing_deadtime_leaves_the_matplotlib_backend_alone() -> None:
    code = ("import matplotlib; matplotlib.use('pdf'); import deadtime, deadtime.study, "
            "deadtime.report, deadtime.report.tune, deadtime.cli; "
            "print(matplotlib.get_backend())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "pdf"


def test_a_reader_that_goes_away_ends_the_command_quietly() -> None:
    # `deadtime ... | head -1`: the pipe closes before the command has printed all it
    # has; it stops without an error message (before: "deadtime: error: Broken pipe").
    proc = subprocess.Popen(
        [sys.executable, "-m", "deadtime.cli", "simulate", "--plant", "G2", "--structure",
         "msp-pipd", "--gains", G2_HBO, "--t-final", "5"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert proc.stdout is not None and proc.stderr is not None
    proc.stdout.close()  # the reader is gone before the first line
    with proc.stderr:
        err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 1
    assert err == ""


@pytest.mark.filterwarnings("default")
def test_a_deadtime_warning_is_one_line_and_shown_once(capsys: pytest.CaptureFixture[str]) -> None:
    """An FSP whose Fr misses an unstable model's pole warns; the command shows it as one
    "deadtime: warning:" line, once, though the loop is built twice (Python's own
    format named a generated __init__ as "<string>:6" and printed it per build)."""
    from deadtime.cli import main

    code = main(["simulate", "--plant", "0.8*exp(-1.2s)/(5s-1)", "--structure", "fsp-pi",
                 "--fr", "(1+2.846s)/(1+0.5553s)^2", "--gains", "Kp=5.4,Ki=0.7",
                 "--t-final", "5", "--json"])
    err = capsys.readouterr().err
    assert code == 0
    lines = [line for line in err.splitlines() if "not internally stable" in line]
    assert len(lines) == 1 and lines[0].startswith("deadtime: warning: fsp-pi: ")
    assert "<string>" not in err and "InternalStabilityWarning" not in err


def test_every_command_prints_its_help(capsys: pytest.CaptureFixture[str]) -> None:
    """--help formats every option's text (a stray % in one used to raise a TypeError)."""
    from deadtime.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")  # argparse's subparsers
    for name in sub.choices:
        with pytest.raises(SystemExit) as done:
            main([name, "--help"])
        assert done.value.code == 0, name
        assert f"usage: deadtime {name}" in capsys.readouterr().out
