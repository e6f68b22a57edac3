"""The exported law is the simulator's law: fed the simulated measurement, the
generated Python controller returns the simulator's u bit for bit and the compiled
C controller to 1e-12, for every structure (docs/export.md)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from deadtime import make_structure, simulate
from deadtime.codegen import discrete_law
from deadtime.errors import DeadtimeError
from tests.codegen.loops import (
    GAINS,
    PLANT,
    SCENARIO,
    CController,
    compiler,
    law,
    python_controller,
    reference,
    structure,
)

KEYS = sorted(GAINS)


def _simulated(key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    response = simulate(PLANT, structure(key), GAINS[key], SCENARIO)
    return reference(response.t), response.y[0], response.u[0]


def test_every_structure_with_a_controller_is_exercised() -> None:
    from deadtime.structures import STRUCTURE_NAMES

    assert set(KEYS) == set(STRUCTURE_NAMES) - {"open-loop"}


@pytest.mark.parametrize("key", KEYS)
def test_the_loop_binds_both_limits(key: str) -> None:
    """Otherwise the equivalence below would not cover saturation and the clamp."""
    _, y, u = _simulated(key)
    assert (u == SCENARIO.u_min).sum() > 10 and (u == SCENARIO.u_max).sum() > 10
    assert np.all(np.isfinite(y))


@pytest.mark.parametrize("key", KEYS)
def test_python_controller_reproduces_the_simulator_bit_for_bit(key: str) -> None:
    r, y, u = _simulated(key)
    controller = python_controller(law(key)).Controller()
    exported = np.array([controller.step(float(a), float(b)) for a, b in zip(r, y, strict=True)])
    assert np.array_equal(exported, u)


@pytest.mark.skipif(not compiler(), reason="no C compiler on this machine")
@pytest.mark.parametrize("key", KEYS)
def test_c_controller_reproduces_the_simulator(key: str, tmp_path: Path) -> None:
    r, y, u = _simulated(key)
    controller = CController(law(key), tmp_path)
    exported = np.array([controller.step(float(a), float(b)) for a, b in zip(r, y, strict=True)])
    assert np.max(np.abs(exported - u)) <= 1e-12


def test_a_fractional_model_delay_is_what_the_law_carries() -> None:
    z = law("msp-pipd")
    assert z.predictor and z.model_fractional and z.model_m == 421
    assert z.delay_line == z.model_m + 2 and z.model_order == 3


@pytest.mark.parametrize("key", ["pipd", "msp-pipd"])
def test_reset_starts_bumpless_at_an_operating_point(key: str) -> None:
    """At the steady state (u0, y0) with r = y0 the command is u0, sample after sample;
    without limits, any move from there is u0 plus the same move from rest."""
    limited = python_controller(law(key)).Controller()
    u0, y0 = 0.8, 3.0
    limited.reset(u0, y0)
    assert [limited.step(y0, y0) for _ in range(50)] == [u0] * 50
    free = python_controller(discrete_law(PLANT, structure(key), GAINS[key], dt=SCENARIO.dt))
    at_rest, shifted = free.Controller(), free.Controller()
    shifted.reset(u0, y0)
    rng = np.random.default_rng(3)
    moves = [(float(a), float(b)) for a, b in rng.normal(size=(300, 2))]
    for r, y in moves:
        a = at_rest.step(r, y)
        b = shifted.step(r + y0, y + y0)
        assert math.isclose(b, u0 + a, rel_tol=0.0, abs_tol=1e-9 * (1.0 + abs(a)))


def test_a_controller_refuses_another_sample_time() -> None:
    module = python_controller(law("pid"))
    with pytest.raises(ValueError, match=r"dt = 0\.01"):
        module.Controller(0.02)


def test_export_refuses_what_cannot_run_on_measured_data() -> None:
    with pytest.raises(DeadtimeError, match="filtered"):
        discrete_law(PLANT, make_structure("pipd"), GAINS["pipd"], dt=0.01)
    with pytest.raises(DeadtimeError, match="no controller"):
        discrete_law(PLANT, make_structure("open-loop"), {"K": 1.0}, dt=0.01)
    with pytest.raises(DeadtimeError, match="dt"):
        discrete_law(PLANT, structure("pid"), GAINS["pid"], dt=0.0)


def test_a_split_predictor_exports_bit_for_bit(tmp_path: Path) -> None:
    """The unstable rule's FSP on 0.8·e^{−1.23s}/(5s − 1) (a fractional delay) runs split
    (an FIR, Gs and Hs, Fr on y): the generated Python returns the simulator's u bit for
    bit, the C to 1e-12, through a load and both limits."""
    from deadtime import Plant, Scenario
    from deadtime.tuning.rules import fsp_rule

    plant = Plant((0.8,), (5.0, -1.0), 1.234)
    design = fsp_rule(plant, t0=3.0, tf=1.0)
    scenario = Scenario(t_final=60.0, dt=0.01, reference=1.0, reference_time=1.0,
                        disturbance=-0.3, disturbance_time=30.0, u_min=-0.9, u_max=2.2)
    response = simulate(plant, design.structure, design.gains, scenario)
    u, y = response.u[0], response.y[0]
    assert (u == scenario.u_max).sum() > 10 and (u == scenario.u_min).sum() > 10
    r = np.where(np.arange(y.size) >= scenario.index_of(1.0), 1.0, 0.0)
    exported_law = discrete_law(plant, design.structure, design.gains, dt=scenario.dt,
                                u_min=scenario.u_min, u_max=scenario.u_max)
    assert exported_law.split and len(exported_law.taps) == 124  # 1.234 s = 123.4 samples
    controller = python_controller(exported_law).Controller()
    exported = np.array([controller.step(float(a), float(b)) for a, b in zip(r, y, strict=True)])
    assert np.array_equal(exported, u)
    if compiler():
        c_controller = CController(exported_law, tmp_path)
        exported_c = np.array([c_controller.step(float(a), float(b))
                               for a, b in zip(r, y, strict=True)])
        assert np.max(np.abs(exported_c - u)) <= 1e-12
