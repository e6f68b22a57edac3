"""Performance metrics of simulated loops, computed from the kernel's accumulators."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray

from deadtime.simulate.batch import KernelOutput
from deadtime.simulate.kernel import (
    IAE,
    IAU,
    ISE,
    ISU,
    ITAE,
    ITSE,
    PEAK,
    T10,
    T90,
    T_OUT,
)
from deadtime.simulate.simulator import Simulator

FloatArray = NDArray[np.float64]

METRIC_NAMES = (
    "iae", "ise", "itae", "itse", "iau", "isu", "overshoot", "rise_time", "settling_time",
)

METRIC_DESCRIPTIONS = {
    "iae": "∫|e| dt",
    "ise": "∫e² dt",
    "itae": "∫t·|e| dt",
    "itse": "∫t·e² dt",
    "iau": "∫|u| dt",
    "isu": "∫u² dt",
    "overshoot": "peak overshoot of the set-point response, % of the step",
    "rise_time": "10–90 % rise time of the set-point response, s",
    "settling_time": "2 % settling time of the set-point response, s (window length if never)",
}


@dataclass(frozen=True)
class Metrics:
    """Per-candidate metrics, each an (n,) array.

    Integrals run over [0, t_final] with the true (noise-free) error e = r − y.
    Overshoot, rise and settling time are measured on the set-point response,
    from the reference step to the disturbance step (or the end). Values of a
    diverged candidate cover only the samples before it diverged.
    """

    iae: FloatArray
    ise: FloatArray
    itae: FloatArray
    itse: FloatArray
    iau: FloatArray
    isu: FloatArray
    overshoot: FloatArray
    rise_time: FloatArray
    settling_time: FloatArray
    diverged: NDArray[np.bool_]
    diverged_at: FloatArray

    @classmethod
    def from_kernel(cls, out: KernelOutput, sim: Simulator) -> Metrics:
        acc = out.acc
        sc = sim.scenario
        start, end = sim.step_window()
        t_start = start * sc.dt
        window = (end - 1 - start) * sc.dt
        has_step = sc.reference != 0.0
        nan = np.full(acc.shape[0], np.nan)
        overshoot = np.maximum(0.0, acc[:, PEAK] - 1.0) * 100.0 if has_step else nan
        rise = acc[:, T90] - acc[:, T10] if has_step else nan
        # t_out is the last sample outside the 2 % band; settled one sample later.
        never = acc[:, T_OUT] >= (end - 1) * sc.dt - 1e-12
        settle = np.where(never, window, acc[:, T_OUT] + sc.dt - t_start) if has_step else nan
        diverged = out.div_step >= 0
        return cls(
            iae=acc[:, IAE].copy(),
            ise=acc[:, ISE].copy(),
            itae=acc[:, ITAE].copy(),
            itse=acc[:, ITSE].copy(),
            iau=acc[:, IAU].copy(),
            isu=acc[:, ISU].copy(),
            overshoot=overshoot,
            rise_time=rise,
            settling_time=settle,
            diverged=diverged,
            diverged_at=np.where(diverged, out.div_step * sc.dt, np.nan),
        )

    def at(self, index: int = 0) -> ControllerMetrics:
        """One candidate's metrics."""
        return ControllerMetrics(
            iae=float(self.iae[index]), ise=float(self.ise[index]),
            itae=float(self.itae[index]), itse=float(self.itse[index]),
            iau=float(self.iau[index]), isu=float(self.isu[index]),
            overshoot=float(self.overshoot[index]), rise_time=float(self.rise_time[index]),
            settling_time=float(self.settling_time[index]),
            diverged=bool(self.diverged[index]), diverged_at=float(self.diverged_at[index]))


@dataclass(frozen=True)
class ControllerMetrics:
    """The metrics of one controller (see :class:`Metrics`); NaN where undefined
    (no overshoot without a reference step, ``diverged_at`` of a stable loop)."""

    iae: float
    ise: float
    itae: float
    itse: float
    iau: float
    isu: float
    overshoot: float
    rise_time: float
    settling_time: float
    diverged: bool
    diverged_at: float

    def to_dict(self) -> dict[str, float | bool | None]:
        """JSON-ready: NaN becomes None."""
        return {f.name: v if isinstance(v := getattr(self, f.name), bool)
                else (None if math.isnan(v) else v) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: Mapping[str, float | bool | None]) -> ControllerMetrics:
        return cls(**{f.name: bool(data[f.name]) if f.name == "diverged"
                      else (math.nan if data[f.name] is None else float(data[f.name]))  # type: ignore[arg-type]
                      for f in fields(cls)})


def evaluate_metrics(sim: Simulator, gains: FloatArray) -> Metrics:
    """Simulate all gains (n, d) and return their metrics."""
    return Metrics.from_kernel(sim.run(gains), sim)
