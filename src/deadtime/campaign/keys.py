"""Runs keyed by content: a run's id and its generator come from what it computes.

A run is fully described by its plant, structure (fixed gains, bounds, model
included), optimizer and all its hyperparameters, iterations, scenario,
objective and seed (root seed and seed index). Those values, in canonical
JSON (sorted keys, shortest round-trip floats), give

* the run id: the first 20 hex digits of the SHA-256 of the whole content;
* the run's generator: ``SeedSequence(root_seed, spawn_key=(w0, w1, w2, w3,
  seed_index))``, w0..w3 the first four 32-bit words of the SHA-256 of the
  content without its seed.

Names (a plant's label, a scenario's or objective's name) and list positions
are not content: reordering a spec, renaming a group, or adding a seed, plant,
optimizer or scenario changes no existing run's id, generator or result.
Changing what a run computes (a bound, a hyperparameter, dt) makes a new run.
Never change this module's output for existing content: stores and golden
values rely on it (``tests/golden``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from deadtime.cost.objective import Objective
from deadtime.delay.profiles import DelayProfile
from deadtime.optimize.base import Optimizer
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures.base import Structure
from deadtime.structures.filters import PredictionFilter

JSONValue = Any  # what json.dumps takes: the canonical content is plain JSON


def plain(value: object) -> JSONValue:
    """Floats stay floats (inf as a string, JSON has none), tuples become lists."""
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float | np.floating):
        v = float(value)
        if math.isnan(v):
            raise ValueError("NaN cannot be part of a run's content")
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    raise TypeError(f"cannot put {type(value).__name__} into a run's content")


def plant_content(plant: Plant) -> JSONValue:
    return plain({"num": plant.num, "den": plant.den, "delay": plant.delay})


def profile_content(profile: DelayProfile | None) -> JSONValue:
    if profile is None:
        return None
    out: dict[str, object] = {"kind": profile.kind}
    for f in dataclasses.fields(profile):
        out[f.metadata.get("name", f.name)] = getattr(profile, f.name)
    return plain(out)


def structure_content(structure: Structure) -> JSONValue:
    """Every field of the structure; bounds as the effective box of the free gains."""
    out: dict[str, object] = {"key": structure.key}
    for f in dataclasses.fields(structure):
        value = getattr(structure, f.name)
        if f.name == "bounds_override" or (f.name == "model_delay" and value is None):
            continue  # (a model without its own delay: the content it had before the field)
        if isinstance(value, PredictionFilter):
            value = {"num": value.num, "den": value.den}
        out[f.name] = plant_content(value) if isinstance(value, Plant) else value
    out["bounds"] = dict(zip(structure.free_names, structure.bounds, strict=True))
    return plain(out)


def scenario_content(scenario: Scenario) -> JSONValue:
    out: dict[str, object] = {}
    for f in dataclasses.fields(scenario):
        value = getattr(scenario, f.name)
        out[f.name] = profile_content(value) if f.name == "plant_delay" else value
    return plain(out)


def objective_content(objective: Objective) -> JSONValue:
    """The weights, and the delay robustness and Ms bound only when there are (so that
    the content of a plain objective is what it was before either existed)."""
    out: dict[str, object] = {"weights": dict(sorted(objective.weights.items()))}
    if objective.delay_range is not None:
        r = objective.delay_range
        out["robustness"] = {"low": r.low, "high": r.high, "relative": r.relative,
                             "grid": r.grid, "profiles": list(r.profiles),
                             "aggregate": r.aggregate}
    if objective.ms_max is not None:
        out["ms_max"] = objective.ms_max
    return plain(out)


def run_content(plant: Plant, structure: Structure, optimizer: Optimizer, iterations: int,
                scenario: Scenario, objective: Objective) -> dict[str, JSONValue]:
    """The canonical content of a run, without its seed."""
    return {
        "plant": plant_content(plant),
        "structure": structure_content(structure),
        "optimizer": plain(optimizer.describe()),
        "iterations": int(iterations),
        "scenario": scenario_content(scenario),
        "objective": objective_content(objective),
    }


def canonical_json(content: Mapping[str, JSONValue]) -> str:
    return json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False,
                      ensure_ascii=True)


def run_id(content: Mapping[str, JSONValue], root_seed: int, seed_index: int) -> str:
    whole = dict(content) | {"seed": {"root": int(root_seed), "index": int(seed_index)}}
    return hashlib.sha256(canonical_json(whole).encode()).hexdigest()[:20]


def content_digest(content: Mapping[str, JSONValue]) -> str:
    """SHA-256 (hex) of a run's content without its seed: the same for all its seeds."""
    return hashlib.sha256(canonical_json(content).encode()).hexdigest()


def spawn_key(content: Mapping[str, JSONValue], seed_index: int) -> tuple[int, ...]:
    digest = hashlib.sha256(canonical_json(content).encode()).digest()
    words = tuple(int.from_bytes(digest[4 * i:4 * i + 4], "little") for i in range(4))
    return (*words, int(seed_index))


def seed_sequence(content: Mapping[str, JSONValue], root_seed: int,
                  seed_index: int) -> np.random.SeedSequence:
    """The run's generator seed: its root seed, spawned by its content and seed index."""
    return np.random.SeedSequence(int(root_seed), spawn_key=spawn_key(content, seed_index))
