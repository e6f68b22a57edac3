"""The compiled polynomial root finder against numpy.roots (LAPACK)."""

from __future__ import annotations

import numpy as np
import pytest

from deadtime.analysis.polynomial_roots import real_polynomial_roots


def _distance(ours: np.ndarray, reference: np.ndarray) -> float:
    """The largest distance from a reference root to the nearest of ours, relative."""
    return max((float(np.min(np.abs(ours - r))) / max(1.0, abs(r)) for r in reference),
               default=0.0)


def test_random_polynomials_have_numpy_s_roots() -> None:
    rng = np.random.default_rng(0)
    for degree in range(1, 16):
        for _ in range(200):
            # coefficients over eight decades, as a loop's characteristic terms have
            p = rng.normal(size=degree + 1) * 10.0 ** rng.uniform(-4, 4, degree + 1)
            ours = real_polynomial_roots(p)
            reference = np.roots(p[::-1])
            assert ours.size == degree
            assert _distance(ours, reference) < 1e-8, p
            assert _distance(reference, ours) < 1e-8, p


@pytest.mark.parametrize("roots, tolerance", [
    ([-1.0, -2.0, -3.0], 1e-12), ([2 + 1j, 2 - 1j, -5.0, 1e-3, 1e3], 1e-12),
    ([3j, -3j, -2.0, -2.0], 1e-7),  # a double root: accurate to √ε
    ([1.0, 1.0, 1.0], 1e-4),  # a triple one: ε^(1/3)
    ([0.0, 0.0, -1.0], 1e-7),
])
def test_known_roots_are_found(roots: list[complex], tolerance: float) -> None:
    p = np.real(np.poly(roots))[::-1].copy()
    ours = real_polynomial_roots(p)
    assert ours.size == len(roots)
    assert _distance(ours, np.array(roots)) < tolerance


def test_trailing_zeros_lower_the_degree_and_constants_have_no_roots() -> None:
    assert real_polynomial_roots(np.array([2.0, 1.0, 0.0, 0.0])).tolist() == [-2.0]
    assert real_polynomial_roots(np.array([3.0])).size == 0
    assert real_polynomial_roots(np.array([0.0, 0.0])).size == 0
