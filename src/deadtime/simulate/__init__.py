"""Sampled-data simulation with exact (fractional) dead time, batched in compiled code."""

from __future__ import annotations

from collections.abc import Mapping

from numpy.typing import ArrayLike

from deadtime.plant.model import Plant
from deadtime.simulate.batch import KernelOutput
from deadtime.simulate.discretize import DelayedZOH, discretize, split_delay
from deadtime.simulate.response import Response
from deadtime.simulate.scenario import Scenario
from deadtime.simulate.simulator import Simulator
from deadtime.structures.base import Structure


def simulate(
    plant: Plant,
    structure: Structure,
    gains: Mapping[str, float] | ArrayLike,
    scenario: Scenario | None = None,
) -> Response:
    """Simulate a structure on a plant and return the trajectories.

    Args:
        plant: the true plant G(s)e^{-θs}.
        structure: the loop wiring and its controller (a predictor's model
            defaults to the plant).
        gains: all gains of the structure, as a name → value mapping, one
            vector (d,) or a batch (n, d) in ``structure.gain_names`` order.
        scenario: reference, disturbance, horizon, dt …; defaults to the paper's.

    Returns:
        A :class:`Response` with signals of shape (n, K+1).
    """
    sim = Simulator(plant, structure, scenario or Scenario())
    g = sim.gains_array(gains)
    return Response.from_kernel(sim, g, sim.run(g, trace=True))


__all__ = [
    "DelayedZOH",
    "KernelOutput",
    "Response",
    "Scenario",
    "Simulator",
    "discretize",

    "simulate",
    "split_delay",
]
