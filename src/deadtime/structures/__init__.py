"""Control structures: gain names, default bounds, fixed gains, and the law they map to."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from deadtime.errors import DeadtimeError
from deadtime.structures.base import LAW_COLUMNS, Derivative, Structure
from deadtime.structures.library import (
    PID,
    PIPD,
    ModifiedSmithPredictor,
    OpenLoop,
    SmithPredictor,
)

_FACTORIES: dict[str, Callable[..., Structure]] = {
    "open-loop": OpenLoop,
    "pipd": PIPD,
    "pid": PID,
    "sp-pi": lambda **kw: SmithPredictor(controller="pi", **kw),
    "sp-pid": lambda **kw: SmithPredictor(controller="pid", **kw),
    "sp-pipd": lambda **kw: SmithPredictor(controller="pipd", **kw),
    "msp-pipd": ModifiedSmithPredictor,
}

STRUCTURE_NAMES: tuple[str, ...] = tuple(_FACTORIES)


def make_structure(name: str, **options: Any) -> Structure:
    """Build a structure from its short name (``"msp-pipd"``, ``"pipd"``, …).

    Options are the structure's fields: ``fixed``, ``derivative``, ``filter_n``,
    ``bounds_override`` and, for predictors, ``model_plant``.
    """
    try:
        factory = _FACTORIES[name]
    except KeyError:
        raise DeadtimeError(
            f"unknown structure {name!r}; choose one of {', '.join(STRUCTURE_NAMES)}"
        ) from None
    predictor = name.startswith(("sp-", "msp-"))
    if not predictor and options.get("model_plant") is not None:
        raise DeadtimeError(f"structure {name!r} has no predictor, so it takes no model")
    if not predictor:
        options.pop("model_plant", None)
    return factory(**{k: v for k, v in options.items() if v is not None})



__all__ = [
    "LAW_COLUMNS",
    "PID",
    "PIPD",
    "STRUCTURE_NAMES",
    "Derivative",
    "ModifiedSmithPredictor",
    "OpenLoop",
    "SmithPredictor",
    "Structure",
    "make_structure",
]
