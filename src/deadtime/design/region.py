"""The model's uncertainty as plants: a seeded sample of the fit's 95 % confidence
region (docs/design.md, "Uncertainty").

The region is the Jacobian one of ``identify``: the parameters (K, the dynamic ones,
θ) ~ N(p̂, Σ) with Σ the fit's covariance restricted to them, and the 95 % region the
ellipsoid (p − p̂)ᵀ Σ⁻¹ (p − p̂) ≤ χ²(0.95; k). Draws are p̂ + L·z with L the Cholesky
factor of Σ and z standard normal, kept when |z|² is within that radius and the
model is physical (T > 0, ζ > 0, θ ≥ 0, K of the nominal sign). The factor and the
products are written out in Python, not handed to LAPACK, so the draws are the same
on every machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deadtime.errors import DeadtimeError
from deadtime.identify import Identification
from deadtime.plant.model import Plant

LEVEL = 0.95
ATTEMPTS = 100  # draws tried per draw kept, at most


@dataclass(frozen=True)
class Region:
    """The nominal model and draws from its confidence region.

    Attributes:
        nominal: the fitted model as a plant.
        draws: the sampled plants (empty: no data, so no parameter uncertainty).
        parameters: each draw's K, dynamic parameters and θ.
        seed: the generator's seed.
        requested: the number of draws asked for.
    """

    nominal: Plant
    draws: tuple[Plant, ...]
    parameters: tuple[dict[str, float], ...]
    seed: int
    requested: int

    def describe(self) -> str:
        if not self.requested:
            return "the nominal model only (no data: no parameter uncertainty)"
        return (f"{len(self.draws)} draws (seed {self.seed}) from the fit's "
                f"{100 * LEVEL:g} % confidence region, and the nominal model")


def _cholesky(cov: list[list[float]]) -> list[list[float]]:
    """Lower factor L with L·Lᵀ = cov; a direction of zero (or rounding-negative)
    variance gets a zero column (the parameter is not varied along it)."""
    n = len(cov)
    low = [[0.0] * n for _ in range(n)]
    for j in range(n):
        pivot = cov[j][j] - math.fsum(low[j][k] ** 2 for k in range(j))
        if pivot <= 1e-300:
            continue
        low[j][j] = math.sqrt(pivot)
        for i in range(j + 1, n):
            low[i][j] = (cov[i][j] - math.fsum(low[i][k] * low[j][k] for k in range(j))) \
                / low[j][j]
    return low


def _physical(values: dict[str, float], nominal_gain: float) -> bool:
    return (values["theta"] >= 0.0 and values.get("T", 1.0) > 0.0
            and values.get("zeta", 1.0) > 0.0 and values["K"] * nominal_gain > 0.0)


def confidence_region(fit: Identification, draws: int, seed: int) -> Region:
    """``draws`` plants from ``fit``'s 95 % confidence region (module docstring)."""
    from scipy import stats

    if draws < 0:
        raise DeadtimeError(f"--draws must be >= 0, got {draws}")
    model = fit.model
    names = list(model.parameters)
    nominal = {n: fit.parameters[n] for n in names}
    if fit.covariance is None or draws == 0:
        return Region(fit.plant, (), (), seed, draws)
    order = list(fit.parameters)
    rows = [order.index(n) for n in names]
    cov = [[float(fit.covariance[i, j]) for j in rows] for i in rows]
    low = _cholesky(cov)
    radius2 = float(stats.chi2.ppf(LEVEL, len(names)))
    rng = np.random.default_rng(seed)
    kept: list[dict[str, float]] = []
    for _ in range(ATTEMPTS * draws):
        if len(kept) == draws:
            break
        z = rng.standard_normal(len(names)).tolist()
        if math.fsum(v * v for v in z) > radius2:
            continue
        values = {n: nominal[n] + math.fsum(low[i][k] * z[k] for k in range(i + 1))
                  for i, n in enumerate(names)}
        if _physical(values, nominal["K"]):
            kept.append(values)
    return Region(fit.plant, tuple(model.plant(v) for v in kept), tuple(kept), seed, draws)


def nominal_region(plant: Plant) -> Region:
    """A model given without data: no parameter uncertainty."""
    return Region(plant, (), (), 0, 0)


__all__ = ["LEVEL", "Region", "confidence_region", "nominal_region"]
