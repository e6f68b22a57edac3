"""Shifted test functions (batch form) for optimizer fidelity tests."""

from __future__ import annotations

import numpy as np

SHIFT4 = np.array([1.3, -0.7, 2.1, -1.9])


def sphere(x):
    z = np.atleast_2d(x) - SHIFT4[: np.atleast_2d(x).shape[1]]
    return np.sum(z**2, axis=1)


def rastrigin(x):
    z = np.atleast_2d(x) - SHIFT4[: np.atleast_2d(x).shape[1]]
    return 10.0 * z.shape[1] + np.sum(z**2 - 10.0 * np.cos(2 * np.pi * z), axis=1)


def rosenbrock(x):
    z = np.atleast_2d(x) - SHIFT4[: np.atleast_2d(x).shape[1]] + 1.0
    return np.sum(100.0 * (z[:, 1:] - z[:, :-1] ** 2) ** 2 + (1.0 - z[:, :-1]) ** 2, axis=1)


def ackley(x):
    z = np.atleast_2d(x) - SHIFT4[: np.atleast_2d(x).shape[1]]
    d = z.shape[1]
    return (-20.0 * np.exp(-0.2 * np.sqrt(np.sum(z**2, axis=1) / d))
            - np.exp(np.sum(np.cos(2 * np.pi * z), axis=1) / d) + 20.0 + np.e)


def rastrigin_unshifted(x):
    z = np.atleast_2d(x)
    return 10.0 * z.shape[1] + np.sum(z**2 - 10.0 * np.cos(2 * np.pi * z), axis=1)


PROBLEMS = {
    "sphere": (sphere, 5.0),
    "rastrigin": (rastrigin, 5.12),
    "rosenbrock": (rosenbrock, 5.0),
    "ackley": (ackley, 32.0),
}


def scalar(f):
    return lambda x: float(f(np.asarray(x)[None, :])[0])
