"""Delay models for the true plant: constant, sine, steps, bounded random walk."""

from deadtime.delay.profiles import (
    ConstantDelay,
    DelayProfile,
    RandomWalkDelay,
    SineDelay,
    StepsDelay,
    parse_profile,
)

__all__ = [
    "ConstantDelay",
    "DelayProfile",
    "RandomWalkDelay",
    "SineDelay",
    "StepsDelay",
    "parse_profile",
]
