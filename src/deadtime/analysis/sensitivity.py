"""The maximum sensitivity Ms = max_ω |1/(1 + L(jω))| of a batch of candidates.

L is the loop broken at the plant input with the true delay, exact
(``deadtime.analysis.loop_frequency``). Ms is found in two steps, for every
candidate at once (docs/robustness.md, "Maximum sensitivity"):

1. |S| on one frequency grid: 400 points per decade over [ω_min, ω_max], and
   wherever that is coarser, points 0.05/θ apart up to ω = 200/θ (θ the largest
   delay in the loop: the plant's or the model's). A delay turns e^{-jωθ} by 0.05
   rad between neighbours there, so a ripple of |S| (a predictor loop's |S|
   oscillates with period 2π/θ in ω) is sampled within (0.05)²/8 ≈ 3·10⁻⁴ of
   its amplitude; a log step of 10^{1/400} resolves a resonance of damping
   ζ ≥ 0.05 to the same order.
2. a zoom on the bracket between the grid neighbours of the grid's maximum: 33
   samples, then 33 of the bracket around the best, four times (a bracket of
   2/400 decade ends ~10⁻⁷ decade wide; at a smooth maximum |S| is off by the
   order of that squared).

The result is exact to ~10⁻³ or better (tests compare it with a 2·10⁶-point grid)
for the loops tuning meets; a peak narrower than the grid (a resonance with
ζ < 0.01, or ripple beyond ω = 200/θ with a non-vanishing loop gain) is sampled
only. ``deadtime.analysis.margins`` computes the same Ms on its own, finer grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime import portable
from deadtime.analysis.loop_frequency import LoopFrequency
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]

#: The grid (see the module docstring).
PER_DECADE = 400
PHASE_STEP = 0.05  # rad of the largest delay between neighbours, in the dense band
DENSE_TO = 200.0  # the dense band ends at ω·θ = DENSE_TO
OMEGA_MIN, OMEGA_MAX = 1e-4, 1e3  # rad/s, as margins'
ZOOM_POINTS, ZOOM_LEVELS = 33, 4  # the refinement: brackets 16⁴ ≈ 6.6·10⁴ times narrower


@dataclass(frozen=True)
class SensitivityPeak:
    """Ms and where it is, per candidate.

    Attributes:
        ms: (n,) max |1/(1 + L(jω))|.
        omega: (n,) its frequency [rad/s].
    """

    ms: FloatArray
    omega: FloatArray


def sensitivity_grid(delay: float, omega_min: float = OMEGA_MIN,
                     omega_max: float = OMEGA_MAX) -> FloatArray:
    """The frequencies of step 1 for a loop whose largest delay is ``delay`` [s]."""
    decades = math.log10(omega_max / omega_min)
    grid = portable.logspace(math.log10(omega_min), math.log10(omega_max),
                             max(round(decades * PER_DECADE), 1) + 1)
    if delay > 0.0:
        step = PHASE_STEP / delay
        start = step / (10.0 ** (1.0 / PER_DECADE) - 1.0)  # where the log grid gets coarser
        stop = min(omega_max, DENSE_TO / delay)
        if start < stop:
            grid = np.union1d(grid, np.arange(start, stop, step))
    return grid


def loop_delay(plant: Plant, structure: Structure) -> float:
    """The largest delay in the loop: the plant's, or its predictor model's."""
    model = structure.model_for(plant) if structure.uses_predictor else None
    return max(plant.delay, model.delay if model is not None else 0.0)


class Sensitivity:
    """Ms of any candidates of one loop: the grid's loop parts are computed once."""

    def __init__(self, plant: Plant, structure: Structure, *, omega_min: float = OMEGA_MIN,
                 omega_max: float = OMEGA_MAX) -> None:
        self.plant, self.structure = plant, structure
        grid = sensitivity_grid(loop_delay(plant, structure), omega_min, omega_max)
        self._log_grid = portable.log10(grid)
        self._parts = LoopFrequency(plant, structure, grid)

    def peak(self, gains: ArrayLike) -> SensitivityPeak:
        """Ms of every candidate (gains (n, d), every gain of the structure)."""
        x = np.atleast_2d(np.asarray(gains, dtype=float))
        law = self._parts.law(x)
        peak, k = self._parts.sensitivity_peak(x, law=law)  # nan counts as inf
        log_grid = self._log_grid
        lw = log_grid[k]
        inner = (k > 0) & (k < log_grid.size - 1) & np.isfinite(peak)
        if inner.any():
            rows = np.flatnonzero(inner)
            best, where = self._parts.zoom_peak(x[rows], log_grid[k[rows] - 1],
                                                log_grid[k[rows] + 1], ZOOM_POINTS, ZOOM_LEVELS,
                                                law=tuple(v[rows] for v in law))
            refined = best > peak[rows]
            peak[rows[refined]] = best[refined]
            lw[rows[refined]] = where[refined]
        return SensitivityPeak(peak, portable.exp10(lw))


def max_sensitivity(plant: Plant, structure: Structure, gains: ArrayLike, *,
                    omega_min: float = OMEGA_MIN,
                    omega_max: float = OMEGA_MAX) -> SensitivityPeak:
    """Ms of every candidate (gains (n, d), every gain of the structure)."""
    return Sensitivity(plant, structure, omega_min=omega_min,
                       omega_max=omega_max).peak(gains)
