"""One closed loop: a plant, a structure with its gains, a scenario and an objective.

``Loop.evaluate`` is the one place that simulates a controller and computes its F
and metrics for a person to look at (the CLI, the report, the app, export and the
study all call it); tuning evaluates whole populations through ``BatchCost``,
whose values for the same gains are these to the last bit (both sum the same
integrals in the same order). ``Loop.cases`` is the loop at the other true
delays it was tuned for (a delay range's ends, a set of delay errors, profiles).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from deadtime.cost.delay_range import Aggregate, delay_cases
from deadtime.cost.metrics import ControllerMetrics, Metrics
from deadtime.cost.objective import Objective
from deadtime.delay.profiles import DelayProfile
from deadtime.plant.model import Plant
from deadtime.simulate.response import Response
from deadtime.simulate.scenario import Scenario
from deadtime.simulate.simulator import Simulator
from deadtime.structures.base import Structure

if TYPE_CHECKING:
    from deadtime.analysis.robustness import LoopRobustness


@dataclass(frozen=True)
class Evaluation:
    """A loop simulated once: its response, its metrics and its F.

    Attributes:
        label: which scenario it is (the structure's title, or a delay).
        response: the traced response (one candidate).
        all_metrics: every metric of it, as a batch of one (``metrics``: as one row).
        F: the objective's F in this scenario (its weights; a delay range is not
            aggregated here: each case is one scenario).
        scenario: the scenario it ran in (its true delay, for a case).
    """

    label: str
    response: Response
    all_metrics: Metrics
    F: float
    scenario: Scenario

    @property
    def metrics(self) -> ControllerMetrics:
        return self.all_metrics.at(0)

    @property
    def diverged(self) -> bool:
        return bool(self.all_metrics.diverged[0])

    def cost(self, objective: Objective) -> float:
        """F of the same response under another objective's weights."""
        return float(Objective(objective.weights).combine(self.all_metrics, self.scenario)[0])

    def note(self) -> str:
        """What a legend or a printout says of it: its F, or that it diverged."""
        return "diverged" if self.diverged else f"F = {self.F:.5g}"

    def to_dict(self) -> dict[str, object]:
        return {"label": self.label, "F": self.F, "diverged": self.diverged}


@dataclass(frozen=True)
class DelaySet:
    """The true delays a tuning covered besides a delay range (``--robust``): relative
    delay errors θ(1 + δ) and delay profiles, aggregated by their worst case or mean."""

    deltas: tuple[float, ...] = ()
    profiles: tuple[DelayProfile, ...] = ()
    aggregate: Aggregate = "max"

    def __bool__(self) -> bool:
        return bool(self.deltas or self.profiles)


@dataclass(frozen=True)
class Loop:
    """A plant, a structure with every gain, a scenario and an objective.

    Attributes:
        plant: the true plant (nominal delay θ0).
        structure: the wiring, with its predictor's model and fixed gains.
        gains: every gain by name (fixed ones may be left out: they are filled in).
        scenario: what happens to the loop.
        objective: F's weights, and the delay range it is robust over, if any.
        delay_set: other true delays it was tuned over (``--robust``), if any.
    """

    plant: Plant
    structure: Structure
    gains: Mapping[str, float]
    scenario: Scenario = field(default_factory=Scenario)
    objective: Objective = field(default_factory=Objective)
    delay_set: DelaySet = field(default_factory=DelaySet)

    def __post_init__(self) -> None:
        row = self.structure.gains_from_mapping(self.gains)  # names what is wrong
        object.__setattr__(self, "gains", dict(zip(self.structure.gain_names,
                                                   map(float, row[0]), strict=True)))

    def at(self, scenario: Scenario) -> Loop:
        """The same loop in another scenario."""
        return replace(self, scenario=scenario)

    def evaluate(self, label: str | None = None) -> Evaluation:
        """Simulate the loop in its scenario: response, metrics and F."""
        sim = Simulator(self.plant, self.structure, self.scenario)
        g = sim.gains_array(self.gains)
        out = sim.run(g, trace=True)
        metrics = Metrics.from_kernel(out, sim)
        cost = float(Objective(self.objective.weights).combine(metrics, self.scenario)[0])
        return Evaluation(self.structure.title if label is None else label,
                          Response.from_kernel(sim, g, out), metrics, cost, self.scenario)

    def cases(self) -> list[Evaluation]:
        """The loop in its scenario, then at each other true delay it is tuned for: the
        ends of the objective's delay range (or of its ``delay_set``) as constant delays,
        and each delay profile. Without any, the scenario alone, labelled by the
        structure."""
        others = delay_cases(self.plant, self.scenario, self.objective.delay_range,
                             self.delay_set.deltas, self.delay_set.profiles)
        if not others:
            return [self.evaluate()]
        if self.scenario.plant_delay is None:
            tuned = f"nominal θ = {self.plant.delay:g} s"
        else:
            tuned = self.scenario.plant_delay.describe()
        return [self.evaluate(tuned), *(self.at(sc).evaluate(label) for label, sc in others)]

    def margins(self, points: int = 200_001) -> LoopRobustness:
        """Margins at the plant input and the exact delay-stability interval."""
        from deadtime.analysis.robustness import loop_robustness

        return loop_robustness(self.plant, self.structure, self.gains, points=points)

    def asked_delays(self) -> tuple[float, float] | None:
        """The true delays (seconds) the loop was asked to cope with, if any: the delay
        range, the delay set and the profiles' spans, and the scenario's own profile."""
        theta = self.plant.delay
        spans: list[float] = []
        profiles: Sequence[DelayProfile] = self.delay_set.profiles
        span = self.objective.delay_range
        if span is not None:
            spans += list(span.bounds(theta))
            profiles = span.delay_profiles(theta)
        spans += [theta * (1.0 + d) for d in self.delay_set.deltas]
        own = () if self.scenario.plant_delay is None else (self.scenario.plant_delay,)
        sc = self.scenario
        time = np.arange(0.0, sc.t_final + sc.dt / 2, sc.dt)
        for p in (*profiles, *own):
            values = p.values(time)
            spans += [float(values.min()), float(values.max())]
        return (min(spans), max(spans)) if spans else None
