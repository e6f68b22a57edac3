"""Many roots at once: each in its own bracket, found by one vectorized iteration."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def illinois(f: Any, left: FloatArray, right: FloatArray, f_left: FloatArray,
              f_right: FloatArray) -> FloatArray:
    """Roots of f in brackets [left, right] (f changes sign), all at once: regula falsi
    with the Illinois modification (an end kept twice in a row has its value halved),
    which converges superlinearly: 7 steps reach machine precision on grid cells.

    Each bracket stops on its own (|f| ≤ 1e-12), so its root does not depend on the
    other brackets of the call.
    """
    x = 0.5 * (left + right)
    done = np.zeros(left.shape, dtype=bool)
    kept_left_last = np.zeros(left.shape, dtype=bool)
    kept_right_last = np.zeros(left.shape, dtype=bool)
    for _ in range(30):
        step = (left * f_right - right * f_left) / (f_right - f_left)
        x = np.where(done, x, step)
        fx = f(x)
        done |= np.abs(fx) <= 1e-12
        if done.all():
            break
        moves_left = (np.sign(fx) == np.sign(f_left)) & ~done  # x replaces the left end
        moves_right = ~moves_left & ~done
        f_right = np.where(moves_left & kept_right_last, 0.5 * f_right, f_right)
        f_left = np.where(moves_right & kept_left_last, 0.5 * f_left, f_left)
        left, f_left = np.where(moves_left, x, left), np.where(moves_left, fx, f_left)
        right, f_right = np.where(moves_right, x, right), np.where(moves_right, fx, f_right)
        kept_right_last, kept_left_last = moves_left, moves_right
    return np.asarray(x)
