"""A controller known to meet a tuning cost's constraints, to start a search from.

An Ms-constrained search that starts from random points of a wide box may meet no
controller within the bound at all (most of a PI-PD's box is unstable on a
delay-dominant plant), and then ends with nothing. A start that is feasible by
construction removes the luck: SIMC's PI on a first-order model of the plant, its
closed-loop time constant τc walked from aggressive to gentle until the cost's own
check (stable at θ0, Ms within the bound, the cost's other constraints) accepts it.
``tune`` runs a search that met no feasible controller again from it, with the same
random stream; the optimizers keep their best, so the second search ends within the
bound (docs/robustness.md, "Ms-constrained tuning"). Searches that found one are
left as they were.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from deadtime.cost.protocol import TuningCost
from deadtime.plant.model import Plant
from deadtime.structures.base import Structure

FloatArray = NDArray[np.float64]

#: τc as multiples of the model's delay, aggressive first (SIMC's default is τc = θ)
TAU_C = tuple(2.0**k for k in range(-3, 17))
PROPORTIONAL = ("Kp", "Kp1")  # the PI's gains in a structure, by name
INTEGRAL = "Ki"


def first_order(plant: Plant) -> tuple[str, float, float, float] | None:
    """(kind, K, T, L) of a crude first-order model: the slowest lag T and the other
    lags added to the delay (stable), or the integrator's K with every lag in L; None
    for a plant with an unstable pole, several integrators or a negative gain."""
    poles = np.asarray(plant.poles, dtype=complex)
    if np.any(poles.real > 1e-9):
        return None
    at_zero = np.abs(poles) < 1e-9
    lags = sorted((1.0 / abs(p) for p in poles[~at_zero]), reverse=True)
    if at_zero.sum() > 1:
        return None
    if at_zero.any():
        den = np.trim_zeros(np.asarray(plant.den, dtype=float), "b")
        gain = float(plant.num[-1]) / float(den[-1])  # lim s·G(s), s → 0
        kind, tau, delay = "integrating", 0.0, plant.delay + sum(lags)
    else:
        gain = float(plant.dc_gain)
        kind, tau, delay = "stable", (lags[0] if lags else 0.0), plant.delay + sum(lags[1:])
    if not (math.isfinite(gain) and gain > 0.0):
        return None
    return kind, gain, tau, delay


def pi_settings(plant: Plant) -> list[tuple[float, float]]:
    """SIMC's PI (Kp, Ki) along ``TAU_C``, aggressive first (empty: no model)."""
    model = first_order(plant)
    if model is None:
        return []
    kind, k, t, delay = model
    base = delay if delay > 0.0 else max(0.1 * t, 1e-3)
    out = []
    for ratio in TAU_C:
        tc = ratio * base
        if kind == "integrating":  # Kc = 1/(K(τc + θ)), τI = 4(τc + θ)
            kc = 1.0 / (k * (tc + delay))
            out.append((kc, kc / (4.0 * (tc + delay))))
        elif t == 0.0:  # a pure delay: integral action only, Ki = 1/(K(τc + θ))
            out.append((0.0, 1.0 / (k * (tc + delay))))
        else:  # Kc = T/(K(τc + θ)), τI = min(T, 4(τc + θ))
            kc = t / (k * (tc + delay))
            out.append((kc, kc / min(t, 4.0 * (tc + delay))))
    return out


def feasible_start(cost: TuningCost, plant: Plant, structure: Structure) -> FloatArray | None:
    """The most aggressive of SIMC's PI settings (``pi_settings``; the structure's other
    free gains at 0, or their lower bound) that ``cost`` finds feasible, as free gains
    (1, d) inside the box; None when none is (or the structure has no PI gains)."""
    names = structure.free_names
    kp = next((names.index(n) for n in PROPORTIONAL if n in names), None)
    if INTEGRAL not in names:
        return None
    settings = pi_settings(plant)
    if not settings:
        return None
    lower, upper = np.array(structure.bounds, dtype=float).T
    x = np.zeros((len(settings), len(names)))
    for row, (p, i) in enumerate(settings):
        if kp is not None:
            x[row, kp] = p
        x[row, names.index(INTEGRAL)] = i
    x = np.minimum(np.maximum(x, lower), upper)
    ok = np.flatnonzero(cost.feasible(x))
    return x[ok[:1]] if ok.size else None
