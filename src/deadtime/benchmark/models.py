"""Each plant's model as a user would have it, and the scenario scaled to it.

The rules and the predictors of the benchmark see a model, not the plant: an
FOPDT K·e^{−Ls}/(1 + Ts) (an integrating plant: K·e^{−θs}/(s(1 + Ts)), read as
K·e^{−Ls}/s with L = θ + T) fitted by the project's own ``identify`` to the true
plant's noise-free unit-step response; the true plant is what is simulated and
what Ms and the delay interval are computed on (docs/benchmark.md, "Models").

The scenario is scaled to the model: the time scale is τs = L + min(T, 10L)
(lag-dominant loops settle in tens of L, delay-dominant ones in a few L + T),
the sample time dt = min(τs/500, L/20) and each experiment lasts 10·τs, with L
there at least half the true plant's delay and 10⁻⁴·(L + T) (a fit may put a
lag-dominant plant's delay near 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deadtime.errors import DeadtimeError
from deadtime.identify import identify
from deadtime.identify.fit import Identification
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.tuning.rules import FOPDTFit

SAMPLES = 4001  # of the identification record, at least
MAX_SAMPLES = 100_001  # ... and at most: refitted with dt <= L/50 of the first fit
PER_DELAY = 50  # samples per model delay the record needs (the fit's L is off by ~dt)
DELAY_FLOOR = 1e-4  # the experiments' L is at least this × (L + T) of the model


@dataclass(frozen=True)
class PlantModel:
    """A plant's identified model.

    Attributes:
        kind: "stable" (FOPDT) or "integrating".
        gain, tau, delay: K, T and L of the FOPDT, or K, 0 and L = θ + T of the
            integrating model read as K·e^{−Ls}/s.
        model: the identified model as a plant (what predictors use).
        expression: the same as text (a campaign spec's ``model``).
        fit_percent: how well it fits the step response (100: exactly).
    """

    kind: str
    gain: float
    tau: float
    delay: float
    model: Plant
    expression: str
    fit_percent: float

    @property
    def fopdt(self) -> FOPDTFit:
        return FOPDTFit(self.gain, self.tau, self.delay)

    @property
    def normalized_delay(self) -> float:
        """τ = L/(L + T) (1 for an integrating model)."""
        return 1.0 if self.kind == "integrating" else self.delay / (self.delay + self.tau)

    def scale_delay(self, plant_delay: float = 0.0) -> float:
        """L for the experiments' time scales, at least half the true plant's delay and
        ``DELAY_FLOOR``·(L + T): a fit that puts a lag-dominant plant's delay near 0
        cannot shrink the experiments to nothing."""
        return max(self.delay, 0.5 * plant_delay, DELAY_FLOOR * (self.delay + self.tau))

    def time_scale(self, plant_delay: float = 0.0) -> float:
        """τs = L + min(T, 10L) (11·L for an integrating model), L = ``scale_delay``."""
        delay = self.scale_delay(plant_delay)
        tau = 10.0 * delay if self.kind == "integrating" else self.tau
        return delay + min(tau, 10.0 * delay)


def _is_integrating(plant: Plant) -> bool:
    return bool(np.any(np.abs(plant.poles) < 1e-9))


def _fit(plant: Plant, kind: str, horizon: float, samples: int) -> Identification:
    t = np.linspace(-horizon / 20.0, horizon, samples)
    u = (t >= 0.0).astype(float)
    y = np.where(t >= 0.0, plant.step_response(np.maximum(t, 0.0)), 0.0)
    return identify(t, u, y, kind, holdout=0.0, y0=0.0, u0=0.0)


def identify_model(plant: Plant) -> PlantModel:
    """The FOPDT (or integrating model) of ``plant`` from its noise-free step response."""
    poles = plant.poles
    if np.any(np.real(poles) > 1e-9):
        raise DeadtimeError(f"{plant}: the benchmark identifies stable or integrating plants "
                            "from a step response; this one is unstable")
    integrating = _is_integrating(plant)
    lags = sum(1.0 / abs(p.real) for p in poles if abs(p) > 1e-9)
    horizon = 10.0 * (plant.delay + lags) + (1.0 if integrating else 0.0)
    kind = "integrating" if integrating else "fopdt"
    fit = _fit(plant, kind, horizon, SAMPLES)
    delay = fit.parameters["theta"] + (fit.parameters["T"] if integrating else 0.0)
    needed = math.ceil(horizon * 1.05 * PER_DELAY / max(delay, 1e-300)) + 1
    if needed > SAMPLES:  # a lag-dominant plant: the first record is too coarse for L
        fit = _fit(plant, kind, horizon, min(needed, MAX_SAMPLES))
    p = fit.parameters
    if integrating:
        gain, tau, delay = p["K"], 0.0, p["theta"] + p["T"]
    else:
        gain, tau, delay = p["K"], p["T"], p["theta"]
    if not (delay > 0.0 and math.isfinite(delay)):
        delay = max(delay, 1e-3 * max(tau, 1e-3))  # (a model the rules can use)
    return PlantModel("integrating" if integrating else "stable", gain, tau, delay, fit.plant,
                      fit.model.expression(p), fit.fit_percent)


@dataclass(frozen=True)
class Experiments:
    """The benchmark's two experiments on one plant, each 10·τs long.

    Attributes:
        setpoint: a unit set-point step at t = 0, no load.
        load: a unit load step at the plant input at t = 0, reference 0.
    """

    setpoint: Scenario
    load: Scenario


def experiments(model: PlantModel, plant_delay: float = 0.0) -> Experiments:
    """The two experiments on a plant (its true delay ``plant_delay``) with this model."""
    scale = model.time_scale(plant_delay)
    dt = min(scale / 500.0, model.scale_delay(plant_delay) / 20.0)
    steps = math.ceil(10.0 * scale / dt - 1e-9)
    t_final = steps * dt
    return Experiments(
        Scenario(t_final=t_final, dt=dt, reference=1.0, reference_time=0.0, disturbance=0.0),
        Scenario(t_final=t_final, dt=dt, reference=0.0, disturbance=1.0,
                 disturbance_time=0.0))
