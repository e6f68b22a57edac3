"""Population-based box-bounded minimizers with an ask/tell interface, and one loop.

The optimizers know nothing about control: they see a batch cost (n, d) → (n,)
and bounds.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from deadtime.optimize.base import History, IterationInfo, Optimizer, OptimizeResult, State
from deadtime.optimize.baselines import DE, PSO, RandomSearch
from deadtime.optimize.fpa import FPA, levy_steps, mantegna_sigma
from deadtime.optimize.hbo import HBO, colleague_range, hbo_gamma, heap_parent
from deadtime.optimize.minimize import minimize

_REGISTRY: dict[str, type[Optimizer]] = {}


def register(key: str, cls: type[Optimizer]) -> None:
    """Add an optimizer under a short name; a name can be registered once."""
    if key in _REGISTRY:
        raise ValueError(f"an optimizer named {key!r} is already registered")
    _REGISTRY[key] = cls


for _key, _cls in (("hbo", HBO), ("fpa", FPA), ("pso", PSO), ("de", DE),
                   ("random", RandomSearch)):
    register(_key, _cls)


def optimizer_names() -> tuple[str, ...]:
    return tuple(_REGISTRY)


def make_optimizer(key: str, **options: Any) -> Optimizer:
    """Build an optimizer by short name: ``"hbo"``, ``"fpa"``, ``"pso"``, ``"de"``, ``"random"``."""
    try:
        cls = _REGISTRY[key.lower()]
    except KeyError:
        raise ValueError(
            f"unknown optimizer {key!r}; choose one of {', '.join(_REGISTRY)}"
        ) from None
    try:
        return cls(**options)
    except TypeError:
        known = sorted(f.name for f in dataclasses.fields(cls))
        unknown = sorted(set(options) - set(known))
        raise ValueError(f"{key}: unknown option(s) {unknown}; it takes {known}") from None


__all__ = [
    "DE",
    "FPA",
    "HBO",
    "PSO",
    "History",
    "IterationInfo",
    "OptimizeResult",
    "Optimizer",
    "RandomSearch",
    "State",
    "colleague_range",
    "hbo_gamma",
    "heap_parent",
    "levy_steps",
    "make_optimizer",
    "mantegna_sigma",
    "minimize",
    "optimizer_names",
    "register",
]
