"""Synthetic test records from known plants, built independently of the fit's simulator.

Piecewise-constant inputs make the exact output a sum of shifted continuous-time
step responses (``Plant.step_response``, a matrix exponential per time point),
so records are exact at every sample whatever the delay.
"""

from __future__ import annotations

import numpy as np

from deadtime import Plant, Scenario, make_structure, simulate
from deadtime.identify import MODELS

DT = 0.1
SAMPLES = 1500

# True plants: every model family, delays that are not multiples of dt, both signs
# of gain, complex poles, an inverse-response zero.
TRUE = {
    "fopdt": {"K": 2.0, "T": 8.0, "theta": 3.37},
    "sopdt": {"K": 1.5, "T": 4.0, "zeta": 0.3, "theta": 4.23},  # complex poles
    "sopdt-zero": {"K": -0.8, "T": 3.0, "zeta": 0.6, "Tz": -1.7, "theta": 2.71},
    "integrating": {"K": 0.3, "T": 2.0, "theta": 1.55},
}


def true_plant(model: str) -> Plant:
    return MODELS[model].plant(TRUE[model])


def exact_output(plant: Plant, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The exact y(t_k) of a plant at rest driven by u held between samples."""
    du = np.diff(np.r_[0.0, u])
    y = np.zeros_like(t)
    for j in np.flatnonzero(du):
        y += du[j] * plant.step_response(t - t[j])
    return y


def input_signal(kind: str, rng: np.random.Generator) -> np.ndarray:
    t = np.arange(SAMPLES) * DT
    if kind == "step":
        return np.where(t >= 5.0, 1.0, 0.0)
    if kind == "prbs":
        u = np.repeat(rng.choice([-1.0, 1.0], size=SAMPLES // 40 + 1), 40)[:SAMPLES]
        u[:20] = 0.0
        return u
    raise ValueError(kind)


def record(model: str, kind: str, *, noise_db: float | None = None, seed: int = 0,
           u0: float = 40.0, y0: float = 3.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, u, y) of the model's true plant around the operating point (u0, y0); with
    ``noise_db``, white output noise at that signal-to-noise ratio."""
    rng = np.random.default_rng(seed)
    t = np.arange(SAMPLES) * DT
    plant = true_plant(model)
    if kind == "closed-loop":
        u, y = closed_loop(plant)
    else:
        u = input_signal(kind, rng)
        y = exact_output(plant, t, u)
    if noise_db is not None:
        y = y + rng.normal(0.0, np.std(y) / 10.0 ** (noise_db / 20.0), y.size)
    return t, u + u0, y + y0


def closed_loop(plant: Plant) -> tuple[np.ndarray, np.ndarray]:
    """The process input and output of a PI loop (the kernel's simulation): a set-point
    step, then an input disturbance, which the record's input includes."""
    scenario = Scenario(t_final=(SAMPLES - 1) * DT, dt=DT, reference=1.0, reference_time=5.0,
                        disturbance=0.5, disturbance_time=80.0)
    gain = 0.25 / abs(plant.dc_gain) if np.isfinite(plant.dc_gain) else 0.3
    sign = np.sign(plant.num[-1] / plant.den[-1]) if plant.den[-1] else 1.0
    gains = {"Kp1": sign * gain, "Ki": sign * gain / 10.0, "Kd": 0.0, "Kp2": 0.0}
    response = simulate(plant, make_structure("pipd", bounds_override={
        "Kp1": (-10.0, 10.0), "Ki": (-2.0, 2.0)}), gains, scenario)
    assert not response.diverged[0]
    d = np.where(response.t >= 80.0, 0.5, 0.0)
    return response.u[0] + d, response.y[0]
