"""A tuned controller as one record: the loop it was tuned in and how it was tuned.

``deadtime tune`` and the app write it as ``result.json`` (with the run's metrics,
margins and history, ``deadtime.report.tune``); ``load_tuned`` reads it back as
the same record, which ``deadtime export`` and the app's downloads use.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from deadtime.cost.delay_range import Aggregate, DelayRobustness
from deadtime.cost.loop import Loop
from deadtime.cost.objective import Objective
from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.simulate.scenario import Scenario
from deadtime.spec import SpecError, read_filter, read_scenario
from deadtime.spec.values import finite
from deadtime.structures.base import Structure

JSON = dict[str, object]


@dataclass(frozen=True)
class TunedController:
    """A tuned controller and what it was tuned for.

    Attributes:
        loop: plant, structure (model, fixed gains), gains, scenario and objective
            (weights and the delay range it is robust over).
        fun: the F it was tuned to (the worst case or mean over a delay range).
        optimizer: the optimizer's name.
        seed: the run's seed (None when it was a generator).
        source: the file it was read from ("" when made in this process).
    """

    loop: Loop
    fun: float
    optimizer: str
    seed: int | None = None
    source: str = ""

    @property
    def plant(self) -> Plant:
        return self.loop.plant

    @property
    def structure(self) -> Structure:
        return self.loop.structure

    @property
    def gains(self) -> dict[str, float]:
        return dict(self.loop.gains)

    @property
    def scenario(self) -> Scenario:
        return self.loop.scenario

    @property
    def delay_range(self) -> tuple[float, float] | None:
        """The delay range in seconds, if it was tuned over one."""
        robustness = self.loop.objective.delay_range
        return None if robustness is None else robustness.bounds(self.loop.plant.delay)

    @property
    def weights(self) -> dict[str, float]:
        return dict(self.loop.objective.weights)


def _field(data: Mapping[str, object], key: str, source: str) -> object:
    if key not in data:
        raise DeadtimeError(f"{source}: no {key!r}; is this a result.json from deadtime tune?")
    return data[key]


def _table(value: object, key: str, source: str) -> dict[str, object]:
    """An object of result.json (None: empty)."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise DeadtimeError(f"{source}: a malformed result.json ({key!r} must be an object); "
                            "write it again with deadtime tune")
    return dict(value)


def load_tuned(path: Path) -> TunedController:
    """Read a ``result.json`` written by ``deadtime tune`` (or the app); clear errors
    otherwise."""
    try:
        return _load_tuned(path)
    except SpecError as exc:
        raise DeadtimeError(f"{path}: a malformed result.json ({exc}); write it again with "
                            "deadtime tune") from None
    except DeadtimeError:
        raise
    except (TypeError, ValueError, AttributeError, KeyError, IndexError) as exc:
        raise DeadtimeError(f"{path}: a malformed result.json ({type(exc).__name__}: {exc}); "
                            "write it again with deadtime tune") from None


def _load_tuned(path: Path) -> TunedController:
    source = str(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise DeadtimeError(f"{source}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DeadtimeError(f"{source}: not a readable JSON file ({exc})") from None
    if not isinstance(data, dict):
        raise DeadtimeError(f"{source}: expected a JSON object (a result.json from deadtime tune)")
    return tuned_from_content(data, source)


def tuned_from_content(data: Mapping[str, object], source: str = "") -> TunedController:
    """The record from result.json's content (the inverse of ``report.tune``'s writer)."""
    from deadtime.delay.profiles import profile_from_content
    from deadtime.plant import get_plant
    from deadtime.structures import make_structure

    plant = get_plant(str(_field(data, "plant", source)))
    model = data.get("model")
    fixed = _table(data.get("fixed"), "fixed", source)
    fr = data.get("fr")
    structure = make_structure(
        str(_field(data, "structure", source)), fixed=dict(fixed),
        derivative=data.get("derivative"), filter_n=data.get("filter_n"),
        model_plant=get_plant(str(model)) if model else None,
        **({} if not fr else {"fr": read_filter(
            {k: v for k, v in _table(fr, "fr", source).items() if k in ("num", "den")},
            "fr")}))
    gains = _field(data, "gains", source)
    if not isinstance(gains, dict) or set(gains) != set(structure.gain_names):
        raise DeadtimeError(f"{source}: 'gains' must give every gain of {structure.key} "
                            f"({', '.join(structure.gain_names)})")
    content = _table(_field(data, "scenario", source), "scenario", source)
    profile = content.pop("plant_delay", None)
    scenario = read_scenario(content, "scenario")
    if profile is not None:
        scenario = dataclasses.replace(scenario, plant_delay=profile_from_content(
            _table(profile, "plant_delay", source)))
    weights = _table(data.get("weights"), "weights", source) or {"iae": 1.0, "iau": 1.0}
    ms_max = data.get("ms_max")
    objective = Objective({k: finite(w, f"weights.{k}") for k, w in weights.items()},
                          _delay_range(data.get("delay_range"), plant.delay),
                          None if ms_max is None else finite(ms_max, "ms_max"))
    optimizer = _table(data.get("optimizer"), "optimizer", source)
    seed = data.get("seed")
    loop = Loop(plant, structure, {k: finite(v, f"gains.{k}") for k, v in gains.items()},
                scenario, objective)
    fun = data.get("F")
    return TunedController(loop, float(fun) if isinstance(fun, int | float) else math.nan,
                           str(optimizer.get("name", "hbo")),
                           seed if isinstance(seed, int) else None, source)


def _delay_range(entry: object, nominal: float) -> DelayRobustness | None:
    """The delay range result.json describes: its text (as written, or its ends in
    seconds where the text rounds them), profiles, aggregate and grid."""
    if not entry:
        return None
    if not isinstance(entry, dict):
        raise TypeError("'delay_range' must be an object")
    low, high = (float(v) for v in entry["seconds"])
    grid = [float(v) for v in entry.get("grid") or []]
    profiles = tuple(str(p) for p in entry.get("profiles") or ())
    aggregate: Aggregate = "mean" if entry.get("aggregate") == "mean" else "max"
    written = DelayRobustness.parse(str(entry["range"]).removesuffix(" s"))
    if written.bounds(nominal) != (low, high):
        written = DelayRobustness(low, high, relative=False)
    for points in (len(grid), len(grid) - 1):  # the grid lists the nominal delay too
        if points >= 1:
            robustness = dataclasses.replace(written, grid=points, profiles=profiles,
                                             aggregate=aggregate)
            if list(robustness.delays(nominal)) == grid:
                return robustness
    return dataclasses.replace(written, profiles=profiles, aggregate=aggregate)
