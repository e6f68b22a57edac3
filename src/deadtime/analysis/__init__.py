"""Analysis with exact delays: loop transfer, margins, delay-stability intervals."""

from deadtime.analysis.delay_stability import (
    Crossing,
    StabilityInterval,
    stability_interval,
    stability_intervals,
    stable_fractions,
)
from deadtime.analysis.margins import Margins, loop_response, margins
from deadtime.analysis.robustness import LoopRobustness, loop_robustness

__all__ = [
    "Crossing",
    "LoopRobustness",
    "Margins",
    "StabilityInterval",
    "loop_response",
    "loop_robustness",
    "margins",
    "stability_interval",
    "stability_intervals",
    "stable_fractions",
]
