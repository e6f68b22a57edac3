"""Plants: construction, validation, the expression parser and the catalog."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deadtime.plant import (
    G1,
    G2,
    G3,
    Plant,
    PlantSyntaxError,
    fopdt,
    get_plant,
    integrating,
    parse_plant,
    sopdt,
    unstable_fopdt,
)


@pytest.mark.parametrize(
    ("text", "num", "den", "delay"),
    [
        ("exp(-5s)/(s+1)^3", [1.0], [1.0, 3.0, 3.0, 1.0], 5.0),
        ("exp(-4*s)/(s^2+2*s+1)", [1.0], [1.0, 2.0, 1.0], 4.0),
        ("2.5*exp(-0.73s)/(10s+1)", [0.25], [1.0, 0.1], 0.73),
        ("(s+1)(s+2)/(s+3)**3", [1.0, 3.0, 2.0], [1.0, 9.0, 27.0, 27.0], 0.0),
        ("1/(s (s + 1))", [1.0], [1.0, 1.0, 0.0], 0.0),
        ("-3 e-1", None, None, None),
        ("exp(-2s)*exp(-0.5s)/(s-1)", [1.0], [1.0, -1.0], 2.5),
        ("(2s+1)^-1", [0.5], [1.0, 0.5], 0.0),
        ("1e-1/(s+1)", [0.1], [1.0, 1.0], 0.0),
        ("exp(0.1 - 2s)/(s + 1)", [math.exp(0.1)], [1.0, 1.0], 2.0),
        ("1/(s+1) + 1/(s+2)", [2.0, 3.0], [1.0, 3.0, 2.0], 0.0),
    ],
)
def test_parser_reads_the_grammar(text, num, den, delay) -> None:
    if num is None:
        with pytest.raises(PlantSyntaxError):
            parse_plant(text)
        return
    plant = parse_plant(text)
    np.testing.assert_allclose(plant.num, num, rtol=1e-13)
    np.testing.assert_allclose(plant.den, den, rtol=1e-13)
    assert plant.delay == pytest.approx(delay, rel=1e-14)


@pytest.mark.parametrize(
    ("text", "position", "fragment"),
    [
        ("__import__('os')", 11, "unexpected character"),
        ("s**s", 3, "integer literal"),
        ("(s+1", 4, "expected ')'"),
        ("((s+1)/(s+2)", 12, "expected ')'"),
        ("s+1)", 3, "unexpected ')'"),
        ("", 0, "empty"),
        ("   ", 3, "empty"),
        ("exp(-s^2)/(s+1)", 0, "a + b*s"),
        ("exp(1/s)", 0, "a + b*s"),
        ("sin(s)/(s+1)", 0, "unknown name 'sin'"),
        ("1/0", 1, "division by zero"),
        ("1/(s+1) + exp(-s)/(s+2)", 8, "different delays"),
        ("s^99/(s+1)^99", 2, "exponent 99"),
        ("1/(s+1)^2.5", 8, "integer literal"),
        ("5 $ s", 2, "unexpected character '$'"),
    ],
)
def test_parser_rejects_with_position(text: str, position: int, fragment: str) -> None:
    with pytest.raises(PlantSyntaxError) as info:
        parse_plant(text)
    assert info.value.position == position
    assert fragment in str(info.value)


def test_parser_never_evaluates_python() -> None:
    for text in ["__import__('os').system('true')", "eval('1')", "().__class__", "s.real"]:
        with pytest.raises(PlantSyntaxError):
            parse_plant(text)


def test_parser_refuses_oversized_input() -> None:
    with pytest.raises(PlantSyntaxError, match="longer than"):
        parse_plant("(" * 600 + "s" + ")" * 600)


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("s^2/(s+1)", "improper"),
        ("exp(5s)/(s+1)", "negative delay"),
        ("0*s/(s+1)", "identically zero"),
    ],
)
def test_parser_rejects_non_plants(text: str, fragment: str) -> None:
    with pytest.raises(ValueError, match=fragment):
        parse_plant(text)


@pytest.mark.parametrize(
    "plant", [G1, G2, G3, fopdt(2.5, 10.0, 0.73), Plant((-1.5, 2e-3), (1.0, 0.3, 7.0), 1e-7)]
)
def test_str_round_trips_exactly(plant: Plant) -> None:
    assert parse_plant(str(plant)) == plant


def test_plant_validation() -> None:
    with pytest.raises(ValueError, match="improper"):
        Plant((1.0, 0.0, 0.0), (1.0, 1.0))
    with pytest.raises(ValueError, match="identically zero"):
        Plant((1.0,), (0.0, 0.0))
    for bad in (-1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="delay"):
            Plant((1.0,), (1.0, 1.0), bad)
    with pytest.raises(ValueError, match="non-finite"):
        Plant((math.nan,), (1.0, 1.0))
    with pytest.raises(ValueError, match="non-empty"):
        Plant((), (1.0,))


def test_denominator_is_normalized_to_monic() -> None:
    plant = Plant((2.0,), (4.0, 2.0), 1.0)
    assert plant.den == (1.0, 0.5)
    assert plant.num == (0.5,)
    assert plant.dc_gain == pytest.approx(1.0)


def test_from_ss_equals_from_tf() -> None:
    a = [[0.0, 1.0], [-2.0, -3.0]]
    plant = Plant.from_ss(a, [0.0, 1.0], [1.0, 0.0], 0.0, delay=1.5)
    expected = Plant((1.0,), (1.0, 3.0, 2.0), 1.5)
    np.testing.assert_allclose(plant.num, expected.num, atol=1e-14)
    np.testing.assert_allclose(plant.den, expected.den, atol=1e-14)
    assert plant.delay == 1.5


def test_to_ss_realizes_the_transfer_function() -> None:
    plant = parse_plant("(3s^2 + 2s + 1)/(s^3 + 4s^2 + 5s + 6)")
    a, b, c, d = plant.to_ss()
    for s in (0.3j, 1.7 + 2j, -0.2 + 5j):
        direct = np.polyval(plant.num, s) / np.polyval(plant.den, s)
        realized = c @ np.linalg.solve(s * np.eye(3) - a, b) + d
        assert abs(direct - realized) <= 1e-12 * abs(direct)


def test_step_response_of_fopdt_is_analytic() -> None:
    plant = fopdt(2.0, 4.0, 1.3)
    t = np.linspace(0.0, 20.0, 401)
    expected = np.where(t >= 1.3, 2.0 * (1.0 - np.exp(-(t - 1.3) / 4.0)), 0.0)
    np.testing.assert_allclose(plant.step_response(t), expected, atol=1e-12)


def test_frequency_response_uses_the_exact_delay() -> None:
    w = np.array([0.1, 1.0, 3.0])
    expected = np.exp(-5j * w) / (1j * w + 1.0) ** 3
    np.testing.assert_allclose(G2.frequency_response(w), expected, rtol=1e-13)


def test_catalog() -> None:
    assert get_plant("g2") == G2
    assert get_plant("exp(-5s)/(s+1)^3") == G2
    assert G3.den == pytest.approx(tuple(np.poly([-1.0, -4.0, -8.0])))
    assert sopdt(1.0, 2.0, 3.0, 1.0).den == pytest.approx((1.0, 5 / 6, 1 / 6))
    assert integrating(1.0, 2.0).den == (1.0, 0.0)
    assert not unstable_fopdt(1.0, 2.0, 1.0).is_stable
    assert G1.is_stable and G1.order == 2
    with pytest.raises(ValueError, match="time_constant"):
        fopdt(1.0, -2.0, 1.0)
