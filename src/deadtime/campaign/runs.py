"""The runs a spec expands to: what each computes, how the spec names it, its id and generator."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from deadtime.campaign import keys
from deadtime.campaign.spec import Campaign
from deadtime.cost.objective import Objective
from deadtime.errors import DeadtimeError
from deadtime.optimize import Optimizer
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import Structure

Cell = tuple[str, str, str, str]  # a study's cell: (objective, plant, structure, optimizer)


@dataclass(frozen=True, order=True)
class RunLabels:
    """How a spec names a run: the labels of its axes and its seed index.

    Labels are names, not content: renaming them changes no run.
    """

    objective: str
    scenario: str
    plant: str
    structure: str
    optimizer: str
    seed_index: int

    @property
    def group(self) -> str:
        """The runs that differ only in their seed."""
        return " | ".join((self.plant, self.structure, self.optimizer, self.scenario,
                           self.objective))

    @property
    def cell(self) -> Cell:
        return (self.objective, self.plant, self.structure, self.optimizer)


@dataclass(frozen=True)
class Run:
    """One tuning run: everything a worker needs (picklable), its id and its generator.

    Attributes:
        run_id: hash of the run's canonical content (``deadtime.campaign.keys``).
        labels: how the spec that planned it names it.
        content: the canonical JSON the id is hashed from, seed included.
        root_seed, spawn_key: the run's ``np.random.SeedSequence``.
        family: hash of the content without the seed and the objective: runs that
            share it are tuned in lockstep, their simulations in shared kernel calls.
    """

    run_id: str
    labels: RunLabels
    plant: Plant
    structure: Structure
    optimizer: Optimizer
    iterations: int
    scenario: Scenario
    objective: Objective
    root_seed: int
    spawn_key: tuple[int, ...]
    content: str
    family: str

    def seed(self) -> np.random.SeedSequence:
        return np.random.SeedSequence(self.root_seed, spawn_key=self.spawn_key)


def expand(campaign: Campaign) -> tuple[Run, ...]:
    """Every run of a campaign, in spec order: objective, scenario, plant, structure,
    optimizer, seed."""
    runs: list[Run] = []
    seen: dict[str, RunLabels] = {}
    axes = itertools.product(campaign.objectives, campaign.scenarios, campaign.plants,
                             campaign.structures, campaign.optimizers)
    for objective, scenario, plant, structure, optimizer in axes:
        content = keys.run_content(plant.value, structure.value, optimizer.value,
                                   campaign.iterations, scenario.value, objective.value)
        family = keys.content_digest({k: v for k, v in content.items() if k != "objective"})
        for s in range(campaign.seeds):
            labels = RunLabels(objective.label, scenario.label, plant.label, structure.label,
                               optimizer.label, s)
            run_id = keys.run_id(content, campaign.root_seed, s)
            if run_id in seen:  # the per-axis checks of the spec make this unreachable
                raise DeadtimeError(f"{labels.group} and {seen[run_id].group} are the same run")
            seen[run_id] = labels
            whole = content | {"seed": {"root": campaign.root_seed, "index": s}}
            runs.append(Run(
                run_id=run_id, labels=labels, plant=plant.value, structure=structure.value,
                optimizer=optimizer.value, iterations=campaign.iterations,
                scenario=scenario.value, objective=objective.value,
                root_seed=campaign.root_seed, spawn_key=keys.spawn_key(content, s),
                content=keys.canonical_json(whole), family=family,
            ))
    return tuple(runs)
