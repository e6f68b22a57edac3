"""The paper study's configuration: every default of PAPER.md is a field, readable from TOML."""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from deadtime.cost.objective import Objective
from deadtime.optimize import optimizer_names
from deadtime.plant.catalog import get_plant
from deadtime.simulate.scenario import Scenario
from deadtime.structures import STRUCTURE_NAMES

MAX_SEEDS = 1000


def _default_objectives() -> dict[str, tuple[float, float]]:
    # "paper": F = IAE + ∫|u| as the paper states it. Over 100 s its minimum is
    # u ≡ 0 (F ≈ 95.6 on G1–G3: the disturbance alone moves y a little), so the
    # optimizers switch the controller off. "tracking" weights the error 10×,
    # the smallest round weight at which following the reference pays.
    return {"paper": (1.0, 1.0), "tracking": (10.0, 1.0)}


def _default_presets() -> dict[str, str]:
    # The paper's Table 1 gives FPA's parameters (p = 0.25, step 1): its preset.
    # It gives none for HBO, whose canonical form is the authors' code.
    return {"fpa": "paper"}


@dataclass(frozen=True)
class StudyConfig:
    """What ``deadtime reproduce`` runs; printed in full in the report.

    Attributes:
        plants: catalog names or plant expressions.
        structures: structure names (``deadtime.structures.STRUCTURE_NAMES``).
        optimizers: optimizer names (``deadtime.optimize.optimizer_names()``).
        presets: optimizer name → preset, e.g. ``{"fpa": "paper"}``.
        seeds: independent runs per (plant, structure, optimizer) cell.
        root_seed: run i gets ``SeedSequence(root_seed, spawn_key=(i,))``.
        pop_size, iterations: the paper's budget, 25 × 30.
        t_final, dt, reference, disturbance, disturbance_time: the scenario.
        objectives: name → (w1, w2) of F = w1·IAE + w2·∫|u|; every cell is run
            under each objective.
        derivative: "ideal" (the paper's law) or "filtered".
        delay_deltas: relative plant-delay errors for the robustness table.
        sine_amplitude, sine_period: the time-varying delay of the robustness
            table, θ(t) = θ·(1 + a·sin(2πt/period)), a relative amplitude.
        workers: local processes; 0 = one per core.
    """

    plants: tuple[str, ...] = ("G1", "G2", "G3")
    structures: tuple[str, ...] = ("pipd", "sp-pipd", "msp-pipd")
    optimizers: tuple[str, ...] = ("hbo", "fpa", "pso", "de", "random")
    presets: dict[str, str] = field(default_factory=_default_presets)
    seeds: int = 5
    root_seed: int = 2026
    pop_size: int = 25
    iterations: int = 30
    t_final: float = 100.0
    dt: float = 0.01
    reference: float = 1.0
    disturbance: float = 0.1
    disturbance_time: float = 50.0
    objectives: dict[str, tuple[float, float]] = field(default_factory=_default_objectives)
    derivative: str = "ideal"
    delay_deltas: tuple[float, ...] = (-0.2, -0.1, 0.0, 0.1, 0.2)
    sine_amplitude: float = 0.1
    sine_period: float = 30.0
    workers: int = 0

    def __post_init__(self) -> None:
        for name in ("plants", "structures", "optimizers", "delay_deltas"):
            value = getattr(self, name)
            if isinstance(value, str) or not isinstance(value, list | tuple) or not value:
                raise ValueError(f"{name} must be a non-empty list, got {value!r}")
            object.__setattr__(self, name, tuple(value))
        for plant in self.plants:
            get_plant(plant)  # raises a clear error for a bad expression
        for s in self.structures:
            if s not in STRUCTURE_NAMES:
                raise ValueError(f"structures: unknown {s!r}; choose from {STRUCTURE_NAMES}")
        for o in self.optimizers:
            if o not in optimizer_names():
                raise ValueError(f"optimizers: unknown {o!r}; choose from {optimizer_names()}")
        if not isinstance(self.presets, dict):
            raise ValueError(f"presets must be a table, got {self.presets!r}")
        for key, value in self.presets.items():
            if key not in optimizer_names() or not isinstance(value, str):
                raise ValueError(f"presets: {key} = {value!r} is not an optimizer preset")
        for name, low, high in (("seeds", 1, MAX_SEEDS), ("pop_size", 4, 10_000),
                                ("iterations", 1, 100_000), ("workers", 0, 1024),
                                ("root_seed", 0, 2**63 - 1)):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or not low <= value <= high:
                raise ValueError(f"{name} must be an int in [{low}, {high}], got {value!r}")
        for d in self.delay_deltas:
            if not (isinstance(d, int | float) and math.isfinite(d) and d > -1.0):
                raise ValueError(f"delay_deltas must be finite numbers > -1, got {d!r}")
        if not isinstance(self.objectives, dict) or not self.objectives:
            raise ValueError(f"objectives must be a non-empty table, got {self.objectives!r}")
        clean: dict[str, tuple[float, float]] = {}
        for key, pair in self.objectives.items():
            if not (isinstance(pair, list | tuple) and len(pair) == 2
                    and all(isinstance(w, int | float) and not isinstance(w, bool)
                            for w in pair)):
                raise ValueError(f"objectives.{key} must be [w1, w2], got {pair!r}")
            Objective.paper(float(pair[0]), float(pair[1]))  # validates the weights
            clean[key] = (float(pair[0]), float(pair[1]))
        object.__setattr__(self, "objectives", clean)
        if self.derivative not in ("ideal", "filtered"):
            raise ValueError(f"derivative must be 'ideal' or 'filtered', got {self.derivative!r}")
        if not (isinstance(self.sine_amplitude, int | float) and 0.0 <= self.sine_amplitude <= 1.0):
            raise ValueError(f"sine_amplitude must be in [0, 1], got {self.sine_amplitude!r}")
        if not (isinstance(self.sine_period, int | float) and math.isfinite(self.sine_period)
                and self.sine_period > 0):
            raise ValueError(f"sine_period must be finite and > 0, got {self.sine_period!r}")
        self.scenario()  # validates the scenario fields

    def scenario(self) -> Scenario:
        return Scenario(t_final=self.t_final, dt=self.dt, reference=self.reference,
                        disturbance=self.disturbance, disturbance_time=self.disturbance_time)

    def objective(self, name: str) -> Objective:
        w1, w2 = self.objectives[name]
        return Objective.paper(w1, w2)

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        for key, value in out.items():
            if isinstance(value, tuple):
                out[key] = list(value)
        out["objectives"] = {k: list(v) for k, v in self.objectives.items()}
        return out

    def to_toml(self) -> str:
        """The config as TOML that :func:`load_config` reads back."""
        lines = ["[study]"]
        for key, value in self.to_dict().items():
            if key in ("presets", "objectives"):
                continue
            lines.append(f"{key} = {_toml_value(value)}")
        lines += ["", "[study.presets]"]
        lines += [f"{k} = {_toml_value(v)}" for k, v in self.presets.items()]
        lines += ["", "[study.objectives]  # name = [w1, w2] of F = w1*IAE + w2*int|u|"]
        lines += [f"{k} = {_toml_value(list(v))}" for k, v in self.objectives.items()]
        return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def config_from_mapping(data: dict[str, Any], *, where: str = "config") -> StudyConfig:
    """A StudyConfig from parsed TOML ({"study": {...}}); unknown keys are errors."""
    unknown_top = sorted(set(data) - {"study"})
    if unknown_top:
        raise ValueError(f"{where}: unknown table(s) {unknown_top}; expected [study]")
    study = dict(data.get("study", {}))
    known = {f.name for f in fields(StudyConfig)}
    unknown = sorted(set(study) - known)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) in [study]: {unknown}; known: {sorted(known)}")
    for key in ("t_final", "dt", "reference", "disturbance", "disturbance_time",
                "sine_amplitude", "sine_period"):
        if key in study and isinstance(study[key], int) and not isinstance(study[key], bool):
            study[key] = float(study[key])
        if key in study and not isinstance(study[key], float):
            raise ValueError(f"{where}: study.{key} must be a number, got {study[key]!r}")
    try:
        return StudyConfig(**study)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


def load_config(path: str | Path) -> StudyConfig:
    """Read a study config from a TOML file."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{p}: not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ValueError(f"{p}: not a text file") from None
    return config_from_mapping(data, where=str(p))
