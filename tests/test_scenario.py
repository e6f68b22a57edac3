"""Scenario validation and sample bookkeeping."""

from __future__ import annotations

import math

import pytest

from deadtime import Scenario


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"dt": 0.0}, "dt must be > 0"),
        ({"dt": -0.1}, "dt must be > 0"),
        ({"t_final": math.nan}, "t_final must be finite"),
        ({"t_final": math.inf}, "t_final must be finite"),
        ({"t_final": 10.0, "dt": 0.3}, "multiple of dt"),
        ({"t_final": 1e6, "dt": 1e-3}, "exceeds the limit"),
        ({"u_min": 1.0, "u_max": 1.0}, "u_min"),
        ({"noise_std": -1.0}, "noise_std"),
        ({"noise_seed": -3}, "noise_seed"),
        ({"divergence_bound": 0.0}, "divergence_bound"),
        ({"disturbance_time": -1.0}, "disturbance_time"),
        ({"reference": "one"}, "reference must be a number"),
    ],
)
def test_bad_scenarios_are_rejected(kwargs: dict[str, object], fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        Scenario(**kwargs)  # type: ignore[arg-type]


def test_defaults_are_the_paper_study() -> None:
    sc = Scenario()
    assert (sc.t_final, sc.dt, sc.reference, sc.disturbance, sc.disturbance_time) == (
        100.0, 0.01, 1.0, 0.1, 50.0)
    assert sc.steps == 10_000
    assert sc.index_of(50.0) == 5000
    assert sc.index_of(0.004) == 1
    assert not sc.saturated
