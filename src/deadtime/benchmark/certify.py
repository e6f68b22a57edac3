"""Certified optima: every structure's global-search result refined to a local optimum,
the structures that contain others started from those others' optima
(docs/benchmark.md, "Certified optima").

Per plant and objective (one Ms target, one experiment) the structures are refined
in an order in which a structure comes after the ones it contains (``CONTAINS``):
PI before PID and PI-PD, SP-PI before SP-PI-PD before MSP-PI-PD, FSP-PI before
FSP-PI-PD. Each is refined (``deadtime.tuning.local.refine``, the box's upper bounds
dropped: only a gain's structural lower bound 0 is kept) from every seed's result
and from the contained structure's refined optimum as gains of its own (the extra
gains at 0) — a start no worse than the contained optimum, so the refined one is
never worse: nesting holds by construction, and ``violations`` checks it anyway.

A plant is one task (its cells are few and the nesting makes them sequential), run
on the benchmark's executor while the campaigns of later plants are still tuning.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from deadtime.cost.objective import Objective
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures.base import Structure
from deadtime.tuning.local import Certificate, embedded, refine
from deadtime.tuning.tune import tuning_cost

#: structure → the structure it contains (its gains, the extra ones at 0)
CONTAINS: dict[str, str] = {"PID": "PI", "PI-PD": "PI", "SP-PI-PD": "SP-PI",
                            "MSP-PI-PD": "SP-PI-PD", "FSP-PI-PD": "FSP-PI"}
NESTING_TOLERANCE = 1e-9  # relative: a containing structure may not cost more than this


@dataclass(frozen=True)
class Cell:
    """One structure to refine at one objective: what it is tuned for and its seeds'
    results (each seed's gains, all of them; empty: no seed met the constraints)."""

    label: str
    structure: Structure
    scenario_label: str
    scenario: Scenario
    objective_label: str
    objective: Objective
    seeds: tuple[Mapping[str, float], ...]


@dataclass(frozen=True)
class Certified:
    """A cell's refined optimum: every gain, its cost, the certificate, the starts
    (as ``"seed 1"``, ``"PI's optimum"``), and the gains that ended above the global
    search's box (the box did not decide them)."""

    label: str
    gains: Mapping[str, float]
    fun: float
    certificate: Certificate
    starts: tuple[str, ...]
    beyond_box: tuple[str, ...]


def _order(labels: Sequence[str]) -> list[str]:
    """``labels`` with every contained structure before the one containing it."""
    out: list[str] = []

    def visit(label: str) -> None:
        inner = CONTAINS.get(label)
        if inner is not None and inner in labels:
            visit(inner)
        if label not in out:
            out.append(label)

    for label in labels:
        visit(label)
    return out


def _seed(plant: Plant, label: str, objective: Objective) -> int:
    """The local stage's random directions: from what the cell is, nothing else."""
    return zlib.crc32(f"{plant}|{label}|{objective.ms_max}|{objective.weights}".encode())


def certify_cells(plant: Plant, cells: Sequence[Cell]) -> list[Certified | None]:
    """Each cell's certified optimum (None: no start, so no controller), in the order
    given, the cells sharing an objective refined in nesting order (module docstring)."""
    by_label = {(c.label, c.scenario_label, c.objective_label): c for c in cells}
    done: dict[tuple[str, str, str], Certified] = {}
    for cell in sorted(cells, key=lambda c: _order([x.label for x in cells]).index(c.label)):
        structure = cell.structure
        names = structure.free_names
        starts = [np.array([g[n] for n in names]) for g in cell.seeds]
        what = [f"seed {k + 1}" for k in range(len(starts))]
        inner = CONTAINS.get(cell.label)
        key = (inner, cell.scenario_label, cell.objective_label) if inner else None
        if key in done and key in by_label:
            starts.append(embedded(dict(done[key].gains), names))
            what.append(f"{inner}'s optimum")
        if not starts:
            continue
        cost = tuning_cost(plant, structure, cell.scenario, cell.objective)
        result = refine(cost, np.array(starts), seed=_seed(plant, cell.label, cell.objective),
                        keep_upper=False)
        full = structure.expand(result.x[None, :])[0]
        gains = dict(zip(structure.gain_names, map(float, full), strict=True))
        beyond = tuple(n for n, (_, hi) in zip(names, structure.bounds, strict=True)
                       if gains[n] > hi)
        done[(cell.label, cell.scenario_label, cell.objective_label)] = Certified(
            cell.label, gains, result.fun, result.certificate, tuple(what), beyond)
    return [done.get((c.label, c.scenario_label, c.objective_label)) for c in cells]


def violations(costs: Mapping[str, float]) -> list[tuple[str, str, float]]:
    """(structure, contained one, ratio > 1) for every pair of ``costs`` (label → load
    IAE at one objective; inf: no working controller) where the containing structure
    costs more than the one it contains."""
    out = []
    for outer, inner in CONTAINS.items():
        a, b = costs.get(outer), costs.get(inner)
        if a is None or b is None or not math.isfinite(b):
            continue
        if a > b * (1.0 + NESTING_TOLERANCE):
            out.append((outer, inner, a / b))
    return out


__all__ = ["CONTAINS", "Cell", "Certified", "certify_cells", "violations"]
