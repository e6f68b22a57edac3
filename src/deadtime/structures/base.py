"""What every control structure shares: named gains, bounds, fixed gains, one law.

A structure is a declaration (``docs/structures.md``, "Structures as data"): the
signals its controller reads (``Signals``: whether a model of the plant runs
inside it, whether a block closes the model error at the plant input) and how
its gains make the blocks of one general sampled law::

    yf = y + P·(ym − ymd)                 P = 1 inside a predictor, else 0
    u1 = kpr·r − kpy·yf + ki·∫(r − yf) − kc1·ym + kd·D[cw·r − yf]
    u  = u1 − kc2·(y − ymd)

(``blocks``: gains → the seven block gains, ``LAW_COLUMNS``); a filtered Smith
predictor filters the prediction error, yf = ym + Fr·(y − ymd) (``error_filter``).
Everything else is derived from that declaration, not written per structure: the kernel runs the
law, ``deadtime.analysis`` builds the characteristic equation and the loop
broken at the plant input from the blocks, and ``deadtime.codegen`` prints the
same law. A new structure is one class (see ``tests/structures/test_one_file.py``);
``register_structure`` gives it a name for ``make_structure``, specs and the CLI.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant
from deadtime.structures.filters import IDENTITY, PredictionFilter

FloatArray = NDArray[np.float64]
Derivative = Literal["ideal", "filtered"]

# Column order of the law-coefficient matrix handed to the kernel.
LAW_COLUMNS = ("kpr", "kpy", "ki", "kd", "kc1", "kc2", "cw")
KPR, KPY, KI, KD, KC1, KC2, CW = range(len(LAW_COLUMNS))
_COLUMN = {name: i for i, name in enumerate(LAW_COLUMNS)}
# A structure's blocks: block name (a LAW_COLUMNS entry) → its gain per candidate (n,);
# a block it does not name is 0.
Blocks = Mapping[str, FloatArray | float]


class Law(NamedTuple):
    """The law's block gains by name, one entry per candidate (columns of ``law``)."""

    kpr: FloatArray
    kpy: FloatArray
    ki: FloatArray
    kd: FloatArray
    kc1: FloatArray
    kc2: FloatArray
    cw: FloatArray


@dataclass(frozen=True)
class Signals:
    """What a structure's controller reads besides r and y, declared once.

    Attributes:
        predictor: a model Gm·e^{−θm s} of the plant runs inside the controller, driven
            by the controller's own output; the law sees yf = ym + (y − ymd).
        model_error_loop: the ``kc2`` block feeds the model error y − ymd back at the
            plant input (the modified Smith predictor), which can stabilize the
            disturbance path of an integrating or unstable plant; without it a
            predictor cannot be internally stable for such plants.
        feedback: the controller acts on y at all (False: the open loop, nothing to
            export).
        prediction_filter: the prediction error reaches the law through a filter Fr
            (the filtered Smith predictor), which can be designed to reject a load on
            an integrating plant.
    """

    predictor: bool = False
    model_error_loop: bool = False
    feedback: bool = True
    prediction_filter: bool = False

    @property
    def integrating_loads(self) -> bool:
        """Whether the loop can reject a load on an integrating plant: no predictor, or
        one with the model-error loop or a prediction-error filter (the classical Smith
        predictor leaves a drift: it is not internally stable there)."""
        return not self.predictor or self.model_error_loop or self.prediction_filter


@dataclass(frozen=True)
class Structure:
    """Base of all control structures.

    Attributes:
        fixed: gains held at a value and not tuned, e.g. ``{"Kc1": 0.0}``.
        derivative: ``"ideal"`` (exact derivative, the paper's law) or
            ``"filtered"`` (D(s) = s/(1 + s/N)).
        filter_n: derivative filter bandwidth N in rad/s (used when filtered).
        bounds_override: search bounds replacing the defaults for some gains.
    """

    fixed: Mapping[str, float] = field(default_factory=dict)
    derivative: Derivative = "ideal"
    filter_n: float = 100.0
    bounds_override: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    # Subclasses set these.
    key = "structure"
    title = "structure"
    signals: ClassVar[Signals] = Signals()

    def __post_init__(self) -> None:
        names = self.gain_names
        fixed = dict(self.fixed)
        for name, value in fixed.items():
            if name not in names:
                raise DeadtimeError(f"{self.key}: cannot fix unknown gain {name!r}; gains are "
                                    f"{names}")
            if not math.isfinite(float(value)):
                raise DeadtimeError(f"{self.key}: fixed gain {name} must be finite, got {value!r}")
            fixed[name] = float(value)
        if len(fixed) == len(names):
            raise DeadtimeError(f"{self.key}: every gain is fixed; nothing is left to tune")
        object.__setattr__(self, "fixed", fixed)
        if self.derivative not in ("ideal", "filtered"):
            raise DeadtimeError(
                f"{self.key}: derivative must be 'ideal' or 'filtered', got {self.derivative!r}"
            )
        if not (math.isfinite(self.filter_n) and self.filter_n > 0.0):
            raise DeadtimeError(f"{self.key}: filter_n must be finite and > 0, got "
                                f"{self.filter_n!r}")
        override: dict[str, tuple[float, float]] = {}
        for name, pair in dict(self.bounds_override).items():
            if name not in names:
                raise DeadtimeError(f"{self.key}: bounds for unknown gain {name!r}; gains are "
                                    f"{names}")
            low, high = (float(v) for v in pair)
            if not (math.isfinite(low) and math.isfinite(high) and low < high):
                raise DeadtimeError(f"{self.key}: bounds for {name} must be finite with "
                                    f"low < high, got ({low}, {high})")
            override[name] = (low, high)
        object.__setattr__(self, "bounds_override", override)

    # ------------------------------------------------------------------ gains
    @property
    def gain_names(self) -> tuple[str, ...]:
        """All gains of the structure, in the paper's order."""
        raise NotImplementedError

    def default_bounds(self) -> dict[str, tuple[float, float]]:
        """Search box for every gain (before overrides)."""
        raise NotImplementedError

    @property
    def uses_predictor(self) -> bool:
        return self.signals.predictor

    @property
    def model(self) -> Plant | None:
        """The predictor's model as given; None means "the same as the plant"."""
        return None

    def model_for(self, plant: Plant) -> Plant | None:
        """The model the predictor runs on ``plant`` (None without a predictor)."""
        return None

    @property
    def error_filter(self) -> PredictionFilter:
        """The filter Fr on the prediction error y − ymd (Fr = 1 but in a filtered
        Smith predictor): yf = ym + Fr·(y − ymd)."""
        return IDENTITY

    @property
    def free_names(self) -> tuple[str, ...]:
        """The gains an optimizer tunes (all gains minus the fixed ones)."""
        return tuple(n for n in self.gain_names if n not in self.fixed)

    @property
    def bounds(self) -> list[tuple[float, float]]:
        """Search bounds of the free gains, as (low, high) pairs."""
        box = self.default_bounds() | dict(self.bounds_override)
        return [box[name] for name in self.free_names]

    def expand(self, free: ArrayLike) -> FloatArray:
        """Free gains (n, d_free) → all gains (n, d) with the fixed ones filled in."""
        x = np.asarray(free, dtype=float)
        free_columns, fixed_columns, fixed_values = self._expansion
        if x.ndim != 2 or x.shape[1] != free_columns.size:
            raise DeadtimeError(
                f"{self.key}: expected free gains of shape (n, {len(self.free_names)}) "
                f"for {self.free_names}, got {x.shape}"
            )
        full = np.empty((x.shape[0], len(self.gain_names)))
        full[:, free_columns] = x
        full[:, fixed_columns] = fixed_values
        return full

    @cached_property
    def _expansion(self) -> tuple[NDArray[np.intp], NDArray[np.intp], FloatArray]:
        """Columns of the free and the fixed gains, and the fixed values (built once:
        ``expand`` runs once per evaluation of a sequential optimizer)."""
        names = self.gain_names
        free = np.array([j for j, n in enumerate(names) if n not in self.fixed], dtype=np.intp)
        fixed = np.array([j for j, n in enumerate(names) if n in self.fixed], dtype=np.intp)
        return free, fixed, np.array([self.fixed[names[j]] for j in fixed], dtype=float)

    def gains_from_mapping(self, gains: Mapping[str, float]) -> FloatArray:
        """All gains as a (1, d) array from a name → value mapping; fixed gains may be omitted."""
        unknown = sorted(set(gains) - set(self.gain_names))
        if unknown:
            raise DeadtimeError(f"{self.key}: unknown gains {unknown}; gains are {self.gain_names}")
        values = {**self.fixed, **{k: float(v) for k, v in gains.items()}}
        missing = [n for n in self.gain_names if n not in values]
        if missing:
            raise DeadtimeError(f"{self.key}: missing gains {missing}; gains are {self.gain_names}")
        row = np.array([[values[n] for n in self.gain_names]])
        if not np.all(np.isfinite(row)):
            raise DeadtimeError(f"{self.key}: gains must be finite, got {dict(values)}")
        return row

    def free_from_mapping(self, gains: Mapping[str, float]) -> FloatArray:
        """The free gains as a (1, d_free) array, what a cost takes, from a name → value
        mapping (values given for fixed gains are not used: the fixed values are)."""
        full = self.gains_from_mapping(gains)
        return full[:, self._expansion[0]]

    def law(self, gains: ArrayLike) -> FloatArray:
        """All gains (n, d) → law coefficients (n, 7) in LAW_COLUMNS order."""
        g = np.asarray(gains, dtype=float)
        if g.ndim != 2 or g.shape[1] != len(self.gain_names):
            raise DeadtimeError(
                f"{self.key}: expected gains of shape (n, {len(self.gain_names)}) for "
                f"{self.gain_names}, got {g.shape}"
            )
        out = np.zeros((g.shape[0], len(LAW_COLUMNS)))
        for name, value in self.blocks(dict(zip(self.gain_names, g.T, strict=True))).items():
            if name not in _COLUMN:
                raise DeadtimeError(f"{self.key}: no block {name!r} in the law; blocks are "
                                    f"{LAW_COLUMNS}")
            out[:, _COLUMN[name]] = value
        return out

    def law_blocks(self, gains: ArrayLike) -> Law:
        """``law`` by block name: what the analysis and the exported code read."""
        return Law(*self.law(gains).T)

    def blocks(self, g: Mapping[str, FloatArray]) -> Blocks:
        """The structure's declaration: its gains (name → (n,)) as the law's blocks."""
        raise NotImplementedError

    def with_model(self, model: Plant) -> Structure:
        """The same structure with ``model`` as its predictor's model."""
        raise DeadtimeError(f"structure {self.key!r} has no predictor, so it takes no model")

    def describe(self) -> str:
        fixed = ", ".join(f"{k}={v:g}" for k, v in self.fixed.items())
        return f"{self.title}" + (f" ({fixed})" if fixed else "")


def pipd_blocks(g: Mapping[str, FloatArray]) -> dict[str, FloatArray]:
    """PI-PD (eq. 7): u = Kp1·e + Ki∫e − Kp2·y − Kd·dy/dt, a 2-DOF PID with c = 0."""
    return {"kpr": g["Kp1"], "kpy": g["Kp1"] + g["Kp2"], "ki": g["Ki"], "kd": g["Kd"]}


@dataclass(frozen=True)
class Predictor(Structure):
    """What every predictor structure shares: a model of the plant inside the controller.

    Attributes:
        model_plant: the model Gm·e^{−θm s}; None = the plant it runs on.
        model_delay: the model's delay θm when it is not the model's own (None): so
            that a model of "the plant, with another delay" needs no plant.
    """

    model_plant: Plant | None = None
    model_delay: float | None = None

    signals: ClassVar[Signals] = Signals(predictor=True)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.model_delay is not None:
            theta = float(self.model_delay)
            if not (math.isfinite(theta) and theta >= 0.0):
                raise DeadtimeError(f"{self.key}: the model delay must be finite and >= 0, "
                                    f"got {self.model_delay!r}")
            object.__setattr__(self, "model_delay", theta)

    @property
    def model(self) -> Plant | None:
        if self.model_delay is not None and self.model_plant is not None:
            return self.model_plant.with_delay(self.model_delay)
        return self.model_plant

    def model_for(self, plant: Plant) -> Plant:
        model = self.model_plant or plant
        return model if self.model_delay is None else model.with_delay(self.model_delay)

    def with_model(self, model: Plant) -> Structure:
        return dataclasses.replace(self, model_plant=model, model_delay=None)

