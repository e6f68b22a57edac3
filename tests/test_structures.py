"""Structures: gain names, bounds, fixed gains, and the law they map to."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime import G2, PID, PIPD, ModifiedSmithPredictor, SmithPredictor, make_structure
from deadtime.structures import LAW_COLUMNS, STRUCTURE_NAMES


def test_gain_names_follow_the_paper_order() -> None:
    assert ModifiedSmithPredictor().gain_names == ("Kp1", "Ki", "Kd", "Kp2", "Kc1", "Kc2")
    assert PIPD().gain_names == ("Kp1", "Ki", "Kd", "Kp2")
    assert SmithPredictor(controller="pi").gain_names == ("Kp", "Ki")
    assert PID().gain_names == ("Kp", "Ki", "Kd")


def test_fixing_gains_removes_them_from_the_search() -> None:
    msp = ModifiedSmithPredictor(fixed={"Kc1": 0.5, "Kc2": 0.0})
    assert msp.free_names == ("Kp1", "Ki", "Kd", "Kp2")
    assert len(msp.bounds) == 4
    full = msp.expand(np.array([[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]]))
    np.testing.assert_array_equal(full, [[1, 2, 3, 4, 0.5, 0.0], [5, 6, 7, 8, 0.5, 0.0]])


def test_pipd_law_is_a_two_dof_pid() -> None:
    law = PIPD().law(np.array([[5.3, 0.43, 12.8, 1.3]]))[0]
    coeffs = dict(zip(LAW_COLUMNS, law, strict=True))
    assert coeffs["kpr"] == 5.3  # Kp1 on the reference
    assert coeffs["kpy"] == pytest.approx(6.6)  # Kp1 + Kp2 on the output
    assert (coeffs["ki"], coeffs["kd"], coeffs["kc1"], coeffs["kc2"]) == (0.43, 12.8, 0.0, 0.0)


def test_pid_set_point_weights() -> None:
    law = PID(b=0.5, c=0.25).law(np.array([[2.0, 1.0, 3.0]]))[0]
    coeffs = dict(zip(LAW_COLUMNS, law, strict=True))
    assert (coeffs["kpr"], coeffs["kpy"], coeffs["cw"]) == (1.0, 2.0, 0.25)
    with pytest.raises(ValueError, match="filtered"):
        PID(c=0.5, derivative="ideal")


def test_bounds_override_and_validation() -> None:
    s = PIPD(bounds_override={"Kd": (0.0, 3.0)})
    assert s.bounds[2] == (0.0, 3.0)
    with pytest.raises(ValueError, match="low < high"):
        PIPD(bounds_override={"Kd": (3.0, 1.0)})
    with pytest.raises(ValueError, match="unknown gain 'Kz'"):
        PIPD(bounds_override={"Kz": (0.0, 1.0)})
    with pytest.raises(ValueError, match="cannot fix unknown gain"):
        PIPD(fixed={"Kc1": 0.0})
    with pytest.raises(ValueError, match="nothing is left"):
        SmithPredictor(controller="pi", fixed={"Kp": 1.0, "Ki": 1.0})
    with pytest.raises(ValueError, match="derivative"):
        PIPD(derivative="magic")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="controller"):
        SmithPredictor(controller="lqr")  # type: ignore[arg-type]


def test_gains_from_mapping_names_what_is_missing() -> None:
    msp = ModifiedSmithPredictor()
    with pytest.raises(ValueError, match=r"missing gains \['Kc1', 'Kc2'\]"):
        msp.gains_from_mapping({"Kp1": 1, "Ki": 1, "Kd": 1, "Kp2": 1})
    with pytest.raises(ValueError, match="unknown gains"):
        msp.gains_from_mapping({"Kp": 1})
    fixed = ModifiedSmithPredictor(fixed={"Kc1": 0.0, "Kc2": 0.0})
    row = fixed.gains_from_mapping({"Kp1": 1, "Ki": 2, "Kd": 3, "Kp2": 4})
    np.testing.assert_array_equal(row, [[1, 2, 3, 4, 0, 0]])


def test_registry_builds_every_structure() -> None:
    for name in STRUCTURE_NAMES:
        assert make_structure(name).key == name
    assert make_structure("sp-pipd", model_plant=G2).model == G2
    with pytest.raises(ValueError, match="no predictor"):
        make_structure("pipd", model_plant=G2)
    with pytest.raises(ValueError, match="unknown structure"):
        make_structure("smith")
