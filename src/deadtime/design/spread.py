"""Each candidate across the model's uncertainty: its score and Ms on every draw of
the confidence region, and the responses the report draws (docs/design.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from deadtime.benchmark.criteria import IAE, Criteria, measure
from deadtime.cost.loop import Loop
from deadtime.design.candidates import ModelCase, Tuned
from deadtime.design.region import Region
from deadtime.simulate.scenario import Scenario

FloatArray = NDArray[np.float64]


def score(criteria: Criteria, objective: str) -> float:
    """What a candidate is ranked by: the load IAE, or for ``combined`` the set-point
    IAE plus the load IAE (inf: the loop does not work)."""
    if not criteria.works:
        return math.inf
    value = criteria.load_iae + (criteria.setpoint_iae if objective == "combined" else 0.0)
    return value if math.isfinite(value) else math.inf


@dataclass(frozen=True)
class Spread:
    """A candidate on the nominal model and on every draw.

    Attributes:
        nominal, worst: the score on the nominal model and its largest over the
            nominal model and every draw (inf: some draw's loop does not work).
        ms_nominal, ms_worst: Ms likewise.
        failures: the draws on which the loop does not work (unstable, not settling).
        draws: how many draws.
    """

    nominal: float
    worst: float
    ms_nominal: float
    ms_worst: float
    failures: int
    draws: int

    def to_dict(self) -> dict[str, float | int]:
        return {"nominal": self.nominal, "worst": self.worst, "ms_nominal": self.ms_nominal,
                "ms_worst": self.ms_worst, "failures": self.failures, "draws": self.draws}


def spread(tuned: Tuned, case: ModelCase, region: Region, objective: str) -> Spread:
    """``tuned`` (a controller it has) measured on every plant of ``region``, the
    predictor's model kept at the nominal one, as it would be in operation."""
    assert tuned.structure is not None and tuned.criteria is not None
    nominal = tuned.criteria
    scores, ms = [score(nominal, objective)], [nominal.ms]
    failures = 0
    for plant in region.draws:
        c = measure(plant, tuned.structure, tuned.gains, case.experiments)
        failures += not c.works
        scores.append(score(c, objective))
        ms.append(c.ms if c.works else math.inf)
    return Spread(scores[0], max(scores), ms[0], max(ms), failures, len(region.draws))


@dataclass(frozen=True)
class Band:
    """One experiment's response of one candidate: on the nominal model and the
    envelope (pointwise least and largest) over the draws (equal to the nominal one
    without draws)."""

    t: FloatArray
    reference: FloatArray
    y: FloatArray
    y_low: FloatArray
    y_high: FloatArray
    u: FloatArray
    u_low: FloatArray
    u_high: FloatArray


def _band(tuned: Tuned, scenario: Scenario, region: Region) -> Band:
    assert tuned.structure is not None
    runs = [Loop(p, tuned.structure, tuned.gains, scenario, IAE).evaluate().response
            for p in (region.nominal, *region.draws)]
    y = np.array([r.y[0] for r in runs])
    u = np.array([r.u[0] for r in runs])
    with np.errstate(invalid="ignore"):
        return Band(runs[0].t, np.asarray(runs[0].r, dtype=float), y[0], np.nanmin(y, 0),
                    np.nanmax(y, 0), u[0], np.nanmin(u, 0), np.nanmax(u, 0))


def bands(tuned: Tuned, case: ModelCase, region: Region) -> dict[str, Band]:
    """The load and set-point responses of ``tuned`` (``Band``)."""
    return {"load": _band(tuned, case.experiments.load, region),
            "setpoint": _band(tuned, case.experiments.setpoint, region)}


__all__ = ["Band", "Spread", "bands", "score", "spread"]
