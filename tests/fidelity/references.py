"""Exact continuous-time references, computed with scipy.signal only (not deadtime code)."""

from __future__ import annotations

import numpy as np
from scipy import signal


def rational_step(num: np.ndarray, den: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """Step response of num/den at times tau (0 where tau < 0); tau must be a uniform grid."""
    out = np.zeros_like(tau)
    mask = tau >= -1e-12
    grid = np.clip(tau[mask], 0.0, None)
    _, y = signal.step(signal.lti(num, den), T=grid)
    out[mask] = y
    return out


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
