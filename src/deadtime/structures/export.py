"""Export tuned controllers as python-control transfer functions (optional extra)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from deadtime.structures.base import CW, KC1, KC2, KD, KI, KPR, KPY, Structure


def controller_to_control(structure: Structure, gains: Mapping[str, float]) -> dict[str, Any]:
    """The law's blocks as ``control.TransferFunction`` objects.

    Keys: ``"reference"`` (acting on r), ``"feedback"`` (acting on −yf), and,
    for the modified Smith predictor, ``"Kc1"`` (on −ym) and ``"Kc2"`` (on
    −(y − ymd)). For the PI-PD law, reference = Kp1 + Ki/s = C(s) and feedback =
    C(s) + F(s) with F(s) = Kp2 + Kd·s. A filtered derivative is Kd·s/(1 + s/N).
    """
    import control

    law = structure.law(structure.gains_from_mapping(gains))[0]
    s = control.tf("s")
    if structure.derivative == "filtered":
        deriv = s / (1 + s / structure.filter_n)
    else:
        deriv = s
    integral = law[KI] / s if law[KI] else 0
    blocks = {
        "reference": law[KPR] + integral + law[KD] * law[CW] * deriv,
        "feedback": law[KPY] + integral + law[KD] * deriv,
    }
    if structure.key == "msp-pipd":
        blocks["Kc1"] = law[KC1]
        blocks["Kc2"] = law[KC2]
    # constants become static continuous-time systems, like the rest
    return {k: v if isinstance(v, control.TransferFunction) else control.tf([v], [1.0], 0)
            for k, v in blocks.items()}
