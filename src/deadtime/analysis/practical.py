"""Palmor's practical stability of a predictor loop: does it survive an arbitrarily
small delay mismatch?

A true delay θ0 + δθ multiplies the plant by 1 + Δ, Δ = e^{-jω·δθ} − 1, and the
loop broken at the plant input stays stable while |Δ(jω)·T(jω)| < 1 for all ω,
T = L/(1 + L) its complementary sensitivity. However small δθ is, |Δ| sweeps
[0, 2] as ω grows, so a loop whose |T| does not fall below 1/2 at high frequency
is destabilized by some arbitrarily small mismatch: it is not *practically*
stable (Z. J. Palmor, "Stability properties of Smith dead-time compensator
controllers", Int. J. Control 32 (1980) 937–949; for the Smith predictor
lim |C·Gm/(1 + C·Gm)| < 1/2, with the filtered Smith predictor's Fr
lim |C·Gm·Fr/(1 + C·Gm)| < 1/2, Normey-Rico & Camacho 2007 §5.3).

It matters for the predictor structures with the paper's ideal derivative on a
model of relative degree 1, where C·Gm does not vanish as ω → ∞; a filtered
derivative or a model of relative degree ≥ 2 makes T → 0. The limit is taken
with the rational parts at ω = 10⁸/τ (τ the plant's slowest time constant, ≥ 1 s)
and the delay factors e^{-jωθ}, e^{-jωθm} over the unit circle (one circle when
the model's delay is the plant's, the torus otherwise): the lim sup of |T|.
docs/robustness.md, "Practical stability".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from deadtime import portable
from deadtime.analysis.loop_frequency import LoopFrequency
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure

#: Below this lim sup |T(j∞)| a loop is practically stable (|Δ| ≤ 2).
PRACTICAL_BOUND = 0.5
PHASES = 720  # samples of the unit circle (per delay)


@dataclass(frozen=True)
class PracticalStability:
    """lim sup_{ω→∞} |T(jω)| and whether it is below 1/2.

    Attributes:
        limit: the lim sup of |L/(1 + L)| at high frequency.
        stable: limit < 1/2: an arbitrarily small delay mismatch cannot
            destabilize the loop.
    """

    limit: float
    stable: bool

    def describe(self) -> str:
        if self.stable:
            return f"practically stable (|T(j∞)| = {self.limit:.3g} < 1/2)"
        return (f"NOT practically stable: |T(j∞)| = {self.limit:.3g} >= 1/2, so an arbitrarily "
                "small delay mismatch destabilizes it (Palmor); filter the derivative "
                "(--derivative filtered)")


def practical_stability(plant: Plant, structure: Structure,
                        gains: ArrayLike) -> PracticalStability | None:
    """The high-frequency limit for a predictor loop (one candidate, every gain); None
    for a stand-alone loop (its delay stays in the characteristic equation, where the
    exact delay-stability interval speaks for it)."""
    if not structure.uses_predictor:
        return None
    x = np.atleast_2d(np.asarray(gains, dtype=float))
    model = structure.model_for(plant) or plant
    poles = np.roots(plant.den) if len(plant.den) > 1 else np.zeros(0)
    slowest = max([1.0] + [1.0 / abs(p) for p in poles if abs(p) > 0.0])
    omega = 1e8 / slowest
    circle = portable.delay_factor(2.0 * math.pi * np.arange(PHASES) / PHASES)
    if model.delay == plant.delay:
        z_plant, z_model = circle, circle
    else:
        z_plant, z_model = (a.ravel() for a in np.meshgrid(circle, circle))
    parts = LoopFrequency(plant, structure, np.full(z_plant.shape, omega), (z_plant, z_model))
    loop = parts.loop(x)[0]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = portable.absolute(portable.divide(loop, 1.0 + loop))
    limit = float(np.max(np.where(np.isnan(t), np.inf, t)))
    return PracticalStability(limit, limit < PRACTICAL_BOUND)
