"""Exact continuous-time references, computed with scipy only (not deadtime code)."""

from __future__ import annotations

import numpy as np
from scipy import signal
from scipy.linalg import expm


def _step_on_grid(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                  tau: np.ndarray) -> np.ndarray:
    """Step response of (A, B, C, D) at times tau (0 where tau < 0; a uniform grid): the
    first point from the matrix exponential of [[A, B], [0, 0]]·τ0, then the exact
    one-step recursion. (scipy's step and lsim start the system at rest at the grid's
    first time, which is off by the fraction of a sample a fractional delay leaves.)"""
    out = np.zeros_like(tau)
    mask = tau >= -1e-12
    grid = np.clip(tau[mask], 0.0, None)
    if not grid.size:
        return out
    n = a.shape[0]
    aug = np.zeros((n + 1, n + 1))
    aug[:n, :n] = a
    aug[:n, n] = np.ravel(b)
    x = expm(aug * grid[0])[:n, n]
    step = expm(aug * (grid[1] - grid[0] if grid.size > 1 else 0.0))
    phi, gamma = step[:n, :n], step[:n, n]
    c_row, direct = np.ravel(c), float(np.ravel(d)[0])
    values = np.empty(grid.size)
    for i in range(grid.size):
        values[i] = c_row @ x + direct
        x = phi @ x + gamma
    out[mask] = values
    return out


def rational_step(num: np.ndarray, den: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Step response of num/den at times tau (0 where tau < 0); tau must be a uniform grid."""
    return _step_on_grid(*signal.tf2ss(num, den), tau)


def series_step(blocks: list[tuple[np.ndarray, np.ndarray]], tau: np.ndarray) -> np.ndarray:
    """Step response of the product of the blocks (num, den) at times tau (as
    ``rational_step``): the blocks in series as one state space, which keeps the
    conditioning of each (a product polynomial of order 7 with a double root loses
    digits)."""
    a, b, c, d = signal.tf2ss(*blocks[0])
    for num, den in blocks[1:]:
        a2, b2, c2, d2 = signal.tf2ss(num, den)
        n1, n2 = a.shape[0], a2.shape[0]
        big = np.zeros((n1 + n2, n1 + n2))
        big[:n1, :n1], big[n1:, :n1], big[n1:, n1:] = a, b2 @ c, a2
        b = np.vstack([b, b2 @ d])
        c = np.hstack([d2 @ c, c2])
        d = d2 @ d
        a = big
    return _step_on_grid(a, b, c, d, tau)


def msp_setpoint_tf(n, d, kp1, ki, kd, kp2, kc1):
    """Y/R without the delay: C G / (1 + G (C + F + Kc1)), C = Kp1 + Ki/s, F = Kp2 + Kd s."""
    num = np.polymul([kp1, ki], n)
    den = np.polyadd(np.polymul([1.0, 0.0], d), np.polymul(n, [kd, kp1 + kp2 + kc1, ki]))
    return num, den


def msp_disturbance_second_tf(n, d, kp1, ki, kd, kp2, kc1):
    """H = (C+F) G² / (1 + G (C+F+Kc1)), the part of Y/D delayed by 2θ (Kc2 = 0)."""
    q = np.array([kd, kp1 + kp2, ki])
    num = np.polymul(q, np.polymul(n, n))
    inner = np.polyadd(np.polymul([1.0, 0.0], d), np.polymul(n, [kd, kp1 + kp2 + kc1, ki]))
    return num, np.polymul(d, inner)
