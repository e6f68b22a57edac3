"""python-control interop (optional extra ``deadtime[control]``): plants in, controllers out."""

from __future__ import annotations

from typing import Any

import numpy as np

from deadtime.errors import DeadtimeError
from deadtime.plant.model import Plant


def from_control(system: Any, delay: float = 0.0) -> Plant:
    """A Plant from a SISO ``control.TransferFunction`` (or ``StateSpace``) and a delay.

    python-control has no exact delays, so the delay is given separately.
    """
    try:
        import control
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("from_control needs python-control: pip install deadtime[control]") \
            from exc
    if isinstance(system, control.StateSpace):
        system = control.ss2tf(system)
    if not isinstance(system, control.TransferFunction):
        raise TypeError(f"expected a control.TransferFunction, got {type(system).__name__}")
    if system.ninputs != 1 or system.noutputs != 1:
        raise DeadtimeError("only SISO systems are plants here")
    if not system.isctime():
        raise DeadtimeError("the plant must be a continuous-time system")
    num = np.asarray(system.num_array[0, 0] if hasattr(system, "num_array")
                     else system.num[0][0], dtype=float)
    den = np.asarray(system.den_array[0, 0] if hasattr(system, "den_array")
                     else system.den[0][0], dtype=float)
    return Plant(tuple(num), tuple(den), delay)


def to_control(plant: Plant) -> tuple[Any, float]:
    """(control.TransferFunction of G(s), delay θ)."""
    import control

    return control.tf(list(plant.num), list(plant.den)), plant.delay
