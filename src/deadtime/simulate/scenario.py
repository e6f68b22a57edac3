"""The scenario: what happens to the loop (reference, disturbance, horizon, limits, noise)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from deadtime.delay.profiles import DelayProfile
from deadtime.errors import DeadtimeError

# A run longer than this is refused up front: 5e7 steps is ~1 min per candidate
# and 0.4 GB per traced signal.
MAX_STEPS = 50_000_000


@dataclass(frozen=True)
class Scenario:
    """A closed-loop experiment, sampled every ``dt`` seconds over [0, t_final].

    Defaults are the paper study's (``docs/paper.md``): unit step reference at 0 s and an
    input-disturbance step of 0.1 at 50 s over 100 s, dt = 0.01 s.

    Attributes:
        t_final: horizon in seconds (a multiple of dt).
        dt: sample time; the controller output is held between samples (ZOH).
        reference: amplitude of the reference step.
        reference_time: time of the reference step (applied at the first sample ≥ it).
        disturbance: amplitude of the step load disturbance at the plant input.
        disturbance_time: time of the disturbance step (first sample ≥ it).
        u_min, u_max: actuator limits; saturation uses clamping anti-windup.
        noise_std: standard deviation of white measurement noise on y.
        noise_seed: seed of that noise (the same sequence for every candidate).
        divergence_bound: |y| or |u| above this (scaled, see ``signal_bound``) stops a
            candidate as diverged.
        plant_delay: a delay profile θ(t) for the true plant, replacing its
            constant delay (the predictor's model keeps its own); None = the
            plant's delay.
    """

    t_final: float = 100.0
    dt: float = 0.01
    reference: float = 1.0
    reference_time: float = 0.0
    disturbance: float = 0.1
    disturbance_time: float = 50.0
    u_min: float = -math.inf
    u_max: float = math.inf
    noise_std: float = 0.0
    noise_seed: int = 0
    divergence_bound: float = 1e6
    plant_delay: DelayProfile | None = None

    def __post_init__(self) -> None:
        if self.plant_delay is not None and not isinstance(self.plant_delay, DelayProfile):
            raise DeadtimeError(f"plant_delay must be a DelayProfile, got {self.plant_delay!r}")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "plant_delay":
                continue
            if f.name == "noise_seed":
                if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                    raise DeadtimeError(f"noise_seed must be a non-negative int, got {value!r}")
                continue
            try:
                number = float(value)
            except (TypeError, ValueError):
                raise DeadtimeError(f"{f.name} must be a number, got {value!r}") from None
            if math.isnan(number) or (math.isinf(number) and f.name not in ("u_min", "u_max")):
                raise DeadtimeError(f"{f.name} must be finite, got {value!r}")
            object.__setattr__(self, f.name, number)
        if self.dt <= 0.0:
            raise DeadtimeError(f"dt must be > 0, got {self.dt!r}")
        if self.t_final <= 0.0:
            raise DeadtimeError(f"t_final must be > 0, got {self.t_final!r}")
        ratio = self.t_final / self.dt
        if not ratio <= MAX_STEPS:
            raise DeadtimeError(
                f"t_final/dt = {ratio:.3g} steps exceeds the limit of {MAX_STEPS:.0e} "
                f"(about {min(ratio, 1e30) * 8 / 1e9:.3g} GB per traced signal); raise dt or "
                "shorten the horizon"
            )
        if abs(ratio - round(ratio)) > 1e-6 * max(1.0, ratio):
            raise DeadtimeError(f"t_final ({self.t_final:g}) must be a multiple of dt "
                                f"({self.dt:g})")
        if self.reference_time < 0.0 or self.disturbance_time < 0.0:
            raise DeadtimeError("reference_time and disturbance_time must be >= 0")
        if not self.u_min < self.u_max:
            raise DeadtimeError(f"u_min ({self.u_min}) must be < u_max ({self.u_max})")
        if self.noise_std < 0.0:
            raise DeadtimeError(f"noise_std must be >= 0, got {self.noise_std!r}")
        if self.divergence_bound <= 0.0:
            raise DeadtimeError(f"divergence_bound must be > 0, got {self.divergence_bound!r}")

    @property
    def steps(self) -> int:
        """Number of sample intervals K; samples are t_k = k·dt, k = 0..K."""
        return round(self.t_final / self.dt)

    def index_of(self, time: float) -> int:
        """First sample index k with t_k ≥ time (tolerant to rounding)."""
        return max(0, math.ceil(time / self.dt - 1e-9))

    @property
    def signal_bound(self) -> float:
        """|y| or |u| above this is divergence: the bound scaled by the largest input step.

        The one definition: the kernel stops candidates at it and the cost's
        penalty ranks diverged candidates above every one that stayed under it.
        """
        return self.divergence_bound * max(1.0, abs(self.reference), abs(self.disturbance))

    @property
    def saturated(self) -> bool:
        return math.isfinite(self.u_min) or math.isfinite(self.u_max)
