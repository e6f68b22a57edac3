"""The control structures: open loop, PI-PD, PID, Smith predictor, modified Smith predictor.

References:
    PI-PD law: the seed paper eq. (7); Kaya & Atherton, "PI-PD controllers for
    integrating processes with time delay" (2008).
    Smith predictor: O. J. M. Smith (1957); the seed paper eqs. (5)–(6).
    Modified Smith predictor: Majhi & Atherton, "Modified Smith predictor and
    controller for processes with time delay", IEE Proc. CTA 146(5), 1999;
    wiring reconstructed in ``docs/structures.md`` (the paper's Fig. 3 is missing).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from deadtime.errors import DeadtimeError
from deadtime.structures.base import (
    Blocks,
    FloatArray,
    Predictor,
    Signals,
    Structure,
    pipd_blocks,
)
from deadtime.structures.filters import PredictionFilter

_KP = (0.0, 10.0)
_KI = (0.0, 2.0)
_KD = (0.0, 25.0)
_KP2 = (0.0, 5.0)
_PIPD_BOUNDS = {"Kp1": _KP, "Ki": _KI, "Kd": _KD, "Kp2": _KP2}


@dataclass(frozen=True)
class OpenLoop(Structure):
    """No feedback: u = K·r. For plant step responses and kernel checks."""

    key = "open-loop"
    title = "open loop"

    @property
    def gain_names(self) -> tuple[str, ...]:
        return ("K",)

    def default_bounds(self) -> dict[str, tuple[float, float]]:
        return {"K": (0.0, 10.0)}

    signals = Signals(feedback=False)

    def blocks(self, g: Mapping[str, FloatArray]) -> Blocks:
        return {"kpr": g["K"]}


@dataclass(frozen=True)
class PIPD(Structure):
    """Stand-alone PI-PD (paper eq. 7): u = Kp1·e + Ki∫e − Kp2·y − Kd·dy/dt.

    The PI part acts on the error, the PD part is an inner feedback from y.
    The delay stays in the characteristic equation.
    """

    key = "pipd"
    title = "PI-PD"

    @property
    def gain_names(self) -> tuple[str, ...]:
        return ("Kp1", "Ki", "Kd", "Kp2")

    def default_bounds(self) -> dict[str, tuple[float, float]]:
        return dict(_PIPD_BOUNDS)

    def blocks(self, g: Mapping[str, FloatArray]) -> Blocks:
        return pipd_blocks(g)


@dataclass(frozen=True)
class PID(Structure):
    """Parallel 2-DOF PID: u = Kp(b·r − y) + Ki∫(r − y) + Kd·D[c·r − y].

    D is the ideal derivative or s/(1 + s/N). Set-point weight ``c`` needs the
    filtered derivative (the ideal derivative of a step is an impulse).

    Attributes:
        b: proportional set-point weight.
        c: derivative set-point weight.
    """

    derivative: Literal["ideal", "filtered"] = "filtered"
    b: float = 1.0
    c: float = 0.0

    key = "pid"
    title = "PID"

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("b", "c"):
            if not math.isfinite(getattr(self, name)):
                raise DeadtimeError(f"pid: set-point weight {name} must be finite")
        if self.c != 0.0 and self.derivative == "ideal":
            raise DeadtimeError("pid: set-point weight c != 0 needs derivative='filtered'")

    @property
    def gain_names(self) -> tuple[str, ...]:
        return ("Kp", "Ki", "Kd")

    def default_bounds(self) -> dict[str, tuple[float, float]]:
        return {"Kp": _KP, "Ki": _KI, "Kd": _KD}

    def blocks(self, g: Mapping[str, FloatArray]) -> Blocks:
        return {"kpr": self.b * g["Kp"], "kpy": g["Kp"], "ki": g["Ki"], "kd": g["Kd"],
                "cw": self.c}


Controller = Literal["pi", "pid", "pipd"]


@dataclass(frozen=True)
class SmithPredictor(Predictor):
    """Classical Smith predictor: the controller sees yf = ym + (y − ymd).

    With a perfect model the delay leaves the characteristic equation:
    Y/R = Gc G e^{-θs}/(1 + Gc G) (seed paper eq. 6).

    Attributes:
        controller: the main controller, ``"pi"``, ``"pid"`` (PID on the error)
            or ``"pipd"``.
    """

    controller: Controller = "pipd"

    title = "Smith predictor"

    @property
    def key(self) -> str:  # type: ignore[override]
        return f"sp-{self.controller}"

    def __post_init__(self) -> None:
        if self.controller not in ("pi", "pid", "pipd"):
            raise DeadtimeError(
                f"sp: controller must be 'pi', 'pid' or 'pipd', got {self.controller!r}"
            )
        super().__post_init__()

    @property
    def gain_names(self) -> tuple[str, ...]:
        return {"pi": ("Kp", "Ki"), "pid": ("Kp", "Ki", "Kd"),
                "pipd": ("Kp1", "Ki", "Kd", "Kp2")}[self.controller]

    def default_bounds(self) -> dict[str, tuple[float, float]]:
        return {"Kp": _KP, "Ki": _KI, "Kd": _KD} | _PIPD_BOUNDS

    def blocks(self, g: Mapping[str, FloatArray]) -> Blocks:
        if self.controller == "pipd":
            return pipd_blocks(g)
        pi = {"kpr": g["Kp"], "kpy": g["Kp"], "ki": g["Ki"]}
        return pi | {"kd": g["Kd"]} if self.controller == "pid" else pi

    def describe(self) -> str:
        return f"{self.controller.upper().replace('PIPD', 'PI-PD')} in a " + super().describe()


@dataclass(frozen=True)
class ModifiedSmithPredictor(Predictor):
    """Modified Smith predictor (Majhi & Atherton) with a PI-PD main controller.

    u1 = Kp1·e + Ki∫e − (Kp2·yf + Kd·dyf/dt) − Kc1·ym,  u = u1 − Kc2·(y − ymd),
    yf = ym + (y − ymd), e = r − yf (``docs/structures.md``, a reconstruction).
    Kc1 = Kc2 = 0 is the classical Smith predictor with PI-PD.
    """

    key = "msp-pipd"
    title = "modified Smith predictor + PI-PD"
    signals = Signals(predictor=True, model_error_loop=True)

    @property
    def gain_names(self) -> tuple[str, ...]:
        return ("Kp1", "Ki", "Kd", "Kp2", "Kc1", "Kc2")

    def default_bounds(self) -> dict[str, tuple[float, float]]:
        # Kc2 closes 1 + Kc2·G·e^{-θs}: stable for -1 < Kc2 < Ku (≈ 1.1–1.3 for G1–G3).
        return _PIPD_BOUNDS | {"Kc1": (0.0, 5.0), "Kc2": (0.0, 1.0)}

    def blocks(self, g: Mapping[str, FloatArray]) -> Blocks:
        return pipd_blocks(g) | {"kc1": g["Kc1"], "kc2": g["Kc2"]}


@dataclass(frozen=True)
class FilteredSmithPredictor(SmithPredictor):
    """Normey-Rico & Camacho's filtered Smith predictor: the controller sees
    yf = ym + Fr·(y − ymd), the prediction error through a filter Fr.

    With a perfect model the set-point response is that of the Smith predictor,
    Hyr = C·Pn/(1 + C·Gn), and Fr shapes only the disturbance response and the
    robustness, Hyq = Pn·[1 − C·Gn·Fr·e^{−Ln s}/(1 + C·Gn)]; Fr = 1 is the classical
    Smith predictor. Fr acts on the sampled prediction error and is discretized
    exactly for a held input (``docs/structures.md``, "Filtered Smith predictor").

    Attributes:
        controller: the primary controller, ``"pi"``, ``"pid"`` or ``"pipd"``.
        fr: the filter (``deadtime.structures.filters``; ``lead_lag`` for the rules').

    References:
        J. E. Normey-Rico, E. F. Camacho, "Control of Dead-time Processes",
        Springer 2007, §5.3–5.4; "Unified approach for robust dead-time compensator
        design", J. Process Control 19 (2009) 38–47.
    """

    controller: Controller = "pi"
    derivative: Literal["ideal", "filtered"] = "filtered"
    fr: PredictionFilter = field(default_factory=PredictionFilter)

    title = "filtered Smith predictor"
    signals = Signals(predictor=True, prediction_filter=True)

    @property
    def key(self) -> str:  # type: ignore[override]
        return f"fsp-{self.controller}"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not isinstance(self.fr, PredictionFilter):
            raise DeadtimeError(f"{self.key}: fr must be a PredictionFilter, got {self.fr!r}")
        if (self.derivative == "ideal" and not self.fr.is_identity
                and "Kd" in self.gain_names and self.fixed.get("Kd", None) != 0.0):
            raise DeadtimeError(f"{self.key}: the filtered prediction error is a sampled "
                                "signal with no exact derivative; use derivative='filtered' "
                                "(or fix Kd = 0)")

    @property
    def error_filter(self) -> PredictionFilter:
        return self.fr

    def describe(self) -> str:
        return super().describe() + ("" if self.fr.is_identity else f", {self.fr.describe()}")

