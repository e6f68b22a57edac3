"""Campaign specs (TOML): the runs they expand to, each with a stable id and seed."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from deadtime.cost.objective import Objective
from deadtime.delay import parse_profile
from deadtime.optimize import make_optimizer, optimizer_names
from deadtime.plant.catalog import get_plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import STRUCTURE_NAMES, make_structure
from deadtime.study.run import RunSpec

TOP_KEYS = {"name", "root_seed", "seeds", "pop_size", "iterations", "plants", "structures",
            "optimizers", "scenarios", "objective", "derivative"}
SCENARIO_KEYS = {f.name for f in fields(Scenario)} | {"name"}
MAX_RUNS = 1_000_000
SAFE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}")  # usable as a file name, no path


def _require(cond: bool, where: str, message: str) -> None:
    if not cond:
        raise ValueError(f"{where}: {message}")


def _scenario(entry: dict[str, Any], where: str) -> tuple[str, Scenario, dict[str, Any]]:
    unknown = sorted(set(entry) - SCENARIO_KEYS)
    _require(not unknown, where, f"unknown key(s) {unknown}; known: {sorted(SCENARIO_KEYS)}")
    name = entry.get("name", "nominal")
    _require(isinstance(name, str) and name.isidentifier(), where,
             f"name must be an identifier, got {name!r}")
    values = {k: v for k, v in entry.items() if k != "name"}
    canonical = dict(values)
    if "plant_delay" in values:
        _require(isinstance(values["plant_delay"], str), where,
                 "plant_delay must be a profile string such as 'sine:mean=5,...'")
        values["plant_delay"] = parse_profile(values["plant_delay"])
    try:
        scenario = Scenario(**values)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: {exc}") from None
    return name, scenario, canonical


@dataclass(frozen=True)
class CampaignRun:
    """One run of a campaign: its stable id, its group and what the worker needs."""

    run_id: str
    index: int
    group: str
    canonical: str  # the canonical JSON spec the id is hashed from
    spec: RunSpec


@dataclass(frozen=True)
class Campaign:
    name: str
    runs: tuple[CampaignRun, ...]

    def groups(self) -> list[str]:
        return list(dict.fromkeys(r.group for r in self.runs))


def campaign_from_mapping(data: dict[str, Any], where: str = "spec") -> Campaign:
    """Expand a parsed TOML spec ([campaign] table) into runs; every mistake names its key."""
    _require(set(data) == {"campaign"}, where,
             f"expected exactly one [campaign] table, got {sorted(data)}")
    c = data["campaign"]
    unknown = sorted(set(c) - TOP_KEYS)
    _require(not unknown, where,
             f"unknown key(s) in [campaign]: {unknown}; known: {sorted(TOP_KEYS)}")
    name = c.get("name", "campaign")
    _require(isinstance(name, str) and bool(SAFE_NAME.fullmatch(name)),
             f"{where}: campaign.name",
             f"must be a plain name (letters, digits, _ . -; no path), got {name!r}")
    ints = {"root_seed": (0, 2**63 - 1), "seeds": (1, 10_000), "pop_size": (2, 100_000),
            "iterations": (1, 1_000_000)}
    values: dict[str, int] = {}
    for key, (low, high) in ints.items():
        v = c.get(key, {"root_seed": 0, "seeds": 1, "pop_size": 25, "iterations": 30}[key])
        _require(isinstance(v, int) and not isinstance(v, bool) and low <= v <= high,
                 f"{where}: campaign.{key}", f"must be an int in [{low}, {high}], got {v!r}")
        values[key] = v
    plants = c.get("plants")
    _require(isinstance(plants, list) and bool(plants)
             and all(isinstance(p, str) for p in plants),
             f"{where}: campaign.plants", "must be a non-empty list of names or expressions")
    for i, p in enumerate(plants):
        try:
            get_plant(p)
        except ValueError as exc:
            raise ValueError(f"{where}: campaign.plants[{i}]: {exc}") from None
    structures = c.get("structures")
    _require(isinstance(structures, list) and bool(structures), f"{where}: campaign.structures",
             "must be a non-empty list")
    for s in structures:
        _require(s in STRUCTURE_NAMES, f"{where}: campaign.structures",
                 f"unknown {s!r}; choose from {STRUCTURE_NAMES}")
    derivative = c.get("derivative", "ideal")
    _require(derivative in ("ideal", "filtered"), f"{where}: campaign.derivative",
             f"must be 'ideal' or 'filtered', got {derivative!r}")
    optimizers = c.get("optimizers")
    _require(isinstance(optimizers, list) and bool(optimizers), f"{where}: campaign.optimizers",
             "must be a non-empty list of tables with a name")
    opt_entries = []
    for i, entry in enumerate(optimizers):
        at = f"{where}: campaign.optimizers[{i}]"
        _require(isinstance(entry, dict) and isinstance(entry.get("name"), str), at,
                 "needs name = 'hbo' | 'fpa' | 'pso' | 'de' | 'random'")
        _require(entry["name"] in optimizer_names(), at, f"unknown optimizer {entry['name']!r}")
        options = {k: tuple(v) if isinstance(v, list) else v
                   for k, v in entry.items() if k != "name"}
        try:
            make_optimizer(entry["name"], pop_size=values["pop_size"], **options)
        except TypeError as exc:
            raise ValueError(f"{at}: {exc}") from None
        except ValueError as exc:
            raise ValueError(f"{at}: {exc}") from None
        opt_entries.append((entry["name"], options))
    scenarios = c.get("scenarios", [{}])
    _require(isinstance(scenarios, list) and bool(scenarios), f"{where}: campaign.scenarios",
             "must be a list of tables")
    scen = [_scenario(s, f"{where}: campaign.scenarios[{i}]") for i, s in enumerate(scenarios)]
    names = [s[0] for s in scen]
    _require(len(set(names)) == len(names), f"{where}: campaign.scenarios",
             f"scenario names must differ, got {names}")
    obj = c.get("objective", {"w1": 1.0, "w2": 1.0})
    _require(isinstance(obj, dict) and set(obj) <= {"w1", "w2"}, f"{where}: campaign.objective",
             "takes w1 and w2")
    w1, w2 = (float(obj.get(k, 1.0)) for k in ("w1", "w2"))
    _require(all(math.isfinite(w) for w in (w1, w2)), f"{where}: campaign.objective",
             "weights must be finite")
    try:
        objective = Objective.paper(w1, w2)
    except ValueError as exc:
        raise ValueError(f"{where}: campaign.objective: {exc}") from None
    total = len(plants) * len(structures) * len(opt_entries) * len(scen) * values["seeds"]
    _require(total <= MAX_RUNS, where, f"{total} runs exceed the limit of {MAX_RUNS}")

    runs = []
    cells = itertools.product(plants, structures, opt_entries, scen)
    index = 0
    for plant, structure, (opt_name, opt_options), (sname, scenario, scanon) in cells:
        make_structure(structure)  # names a bad structure before anything runs
        group = f"{plant} | {structure} | {opt_name} | {sname}"
        for seed_index in range(values["seeds"]):
            canonical = json.dumps({
                "index": index, "root_seed": values["root_seed"], "plant": plant,
                "structure": structure, "derivative": derivative,
                "optimizer": {"name": opt_name, **opt_options}, "pop_size": values["pop_size"],
                "iterations": values["iterations"], "scenario": {"name": sname, **scanon},
                "objective": {"w1": w1, "w2": w2}, "seed_index": seed_index,
            }, sort_keys=True, separators=(",", ":"))
            spec = RunSpec(
                index=index, plant=plant, structure=structure, optimizer=opt_name,
                seed_index=seed_index, root_seed=values["root_seed"],
                pop_size=values["pop_size"], iterations=values["iterations"],
                scenario=scenario, objective=objective, objective_name=sname,
                preset=opt_options.get("preset"), derivative=derivative,
                optimizer_options={k: v for k, v in opt_options.items() if k != "preset"},
            )
            run_id = hashlib.sha256(canonical.encode()).hexdigest()[:20]
            runs.append(CampaignRun(run_id, index, group, canonical, spec))
            index += 1
    return Campaign(name=str(name), runs=tuple(runs))


def load_campaign(path: str | Path) -> Campaign:
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ValueError(f"{p}: no such spec file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{p}: not a text file") from None
    return campaign_from_mapping(data, where=str(p))
