"""The process models identification fits, each with an exact, continuous delay θ.

A model is a static gain K times a unit-gain dynamic part with a few
parameters (time constants, damping, a zero) times e^{−θs}. K and the offsets
enter the output linearly and are solved for exactly at every trial of the
others (``deadtime.identify.fit``), so the search only sees the dynamics and θ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant


@dataclass(frozen=True)
class ProcessModel:
    """One model family.

    Attributes:
        name: the key (``fopdt`` …).
        form: the transfer function, for people.
        dynamic: the nonlinear parameters besides θ, in order.
        integrating: a free integrator (then the record's start may be ramping).
    """

    name: str
    form: str
    dynamic: tuple[str, ...]
    integrating: bool = False

    @property
    def parameters(self) -> tuple[str, ...]:
        """Every parameter of the plant: K, the dynamic ones, θ."""
        return ("K", *self.dynamic, "theta")

    def unit_tf(self, values: tuple[float, ...]) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(num, den) of the dynamic part with K = 1, descending powers of s."""
        p = dict(zip(self.dynamic, values, strict=True))
        if self.name == "fopdt":
            return (1.0,), (p["T"], 1.0)
        if self.name == "integrating":
            return (1.0,), (p["T"], 1.0, 0.0)
        den = (p["T"] ** 2, 2.0 * p["zeta"] * p["T"], 1.0)
        return ((p["Tz"], 1.0) if self.name == "sopdt-zero" else (1.0,)), den

    def unit_plant(self, values: tuple[float, ...], theta: float) -> Plant:
        """The dynamic part with K = 1 and delay θ."""
        num, den = self.unit_tf(values)
        return Plant(num, den, theta)

    def plant(self, params: dict[str, float]) -> Plant:
        unit = self.unit_plant(tuple(params[n] for n in self.dynamic), params["theta"])
        return Plant(tuple(params["K"] * c for c in unit.num), unit.den, unit.delay)

    def expression(self, params: dict[str, float]) -> str:
        """The plant as an expression ``--plant`` and ``get_plant`` take (full precision)."""
        k, theta = params["K"], params["theta"]
        delay = f"*exp(-{theta!r}*s)" if theta > 0.0 else ""
        if self.name == "fopdt":
            return f"{k!r}{delay}/({params['T']!r}*s + 1)"
        if self.name == "integrating":
            return f"{k!r}{delay}/(s*({params['T']!r}*s + 1))"
        t, zeta = params["T"], params["zeta"]
        den = f"({t * t!r}*s^2 + {2.0 * zeta * t!r}*s + 1)"
        if self.name == "sopdt-zero":
            return f"{k!r}*({params['Tz']!r}*s + 1){delay}/{den}"
        return f"{k!r}{delay}/{den}"

    def derived(self, params: dict[str, float]) -> dict[str, float]:
        """Figures people read off a second-order model: its two time constants when
        the poles are real (ζ ≥ 1), else its natural frequency."""
        if "zeta" not in params:
            return {}
        t, zeta = params["T"], params["zeta"]
        if zeta >= 1.0:
            root = math.sqrt(zeta * zeta - 1.0)
            return {"T1": t * (zeta + root), "T2": t * (zeta - root)}
        return {"omega_n": 1.0 / t}


MODELS: dict[str, ProcessModel] = {
    "fopdt": ProcessModel("fopdt", "K·e^{−θs}/(T s + 1)", ("T",)),
    "sopdt": ProcessModel("sopdt", "K·e^{−θs}/(T² s² + 2ζT s + 1)", ("T", "zeta")),
    "sopdt-zero": ProcessModel("sopdt-zero", "K·(Tz s + 1)·e^{−θs}/(T² s² + 2ζT s + 1)",
                               ("T", "zeta", "Tz")),
    "integrating": ProcessModel("integrating", "K·e^{−θs}/(s (T s + 1))", ("T",), True),
}
MODEL_NAMES = (*MODELS, "auto")


def get_model(name: str) -> ProcessModel:
    try:
        return MODELS[name]
    except KeyError:
        raise DeadtimeError(f"unknown model {name!r}; choose one of "
                            f"{', '.join(MODEL_NAMES)}") from None
