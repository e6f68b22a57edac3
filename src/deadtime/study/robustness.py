"""Robustness sweeps: one controller's cost and stability over a grid of plant mismatches."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any

from deadtime.cost.objective import BatchCost, Objective
from deadtime.delay.profiles import DelayProfile
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import Structure, make_structure


def mismatched(plant: Plant, delay_error: float = 0.0, gain_factor: float = 1.0) -> Plant:
    """The true plant θ(1 + δ), K·k: the nominal plant with a wrong delay and gain."""
    return Plant(tuple(c * gain_factor for c in plant.num), plant.den,
                 plant.delay * (1.0 + delay_error))


def sweep(
    plant: Plant,
    structure: Structure,
    gains: Mapping[str, float],
    *,
    scenario: Scenario | None = None,
    objective: Objective | None = None,
    deltas: Sequence[float] = (-0.2, -0.1, 0.0, 0.1, 0.2),
    gain_factors: Sequence[float] = (1.0,),
    profiles: Sequence[DelayProfile] = (),
) -> list[dict[str, Any]]:
    """F, divergence and overshoot over true delays θ(1 + δ) × gain factors, and profiles.

    The predictor's model is the nominal plant throughout; the controller is fixed.
    """
    scenario = scenario or Scenario()
    objective = objective or Objective()
    if structure.uses_predictor and structure.model is None:
        structure = replace(structure, model_plant=plant)  # type: ignore[call-arg]
    full = structure.gains_from_mapping(gains)
    free = full[:, [structure.gain_names.index(n) for n in structure.free_names]]
    rows: list[dict[str, Any]] = []
    cases: list[tuple[str, float | None, float, Plant, Scenario]] = [
        ("constant", d, k, mismatched(plant, d, k), scenario)
        for d, k in itertools.product(deltas, gain_factors)
    ]
    cases += [(p.describe(), None, 1.0, plant, replace(scenario, plant_delay=p))
              for p in profiles]
    for label, delta, factor, true_plant, sc in cases:
        cost = BatchCost(true_plant, structure, sc, objective)
        metrics = cost.metrics(free)
        rows.append({"profile": label, "delta": delta, "gain_factor": factor,
                     "true_delay": true_plant.delay if delta is not None else None,
                     "F": float(objective.combine(metrics, sc)[0]),
                     "diverged": bool(metrics.diverged[0]),
                     "overshoot": float(metrics.overshoot[0])})
    return rows


def structure_with_nominal_model(key: str, plant: Plant, **options: Any) -> Structure:
    """A structure whose predictor model (if any) is the nominal plant."""
    if key.startswith(("sp-", "msp-")):
        options["model_plant"] = plant
    return make_structure(key, **options)
