"""Response: the trajectories of one or more simulated candidates."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from deadtime.simulate.batch import KernelOutput
    from deadtime.simulate.simulator import Simulator

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Response:
    """Sampled closed-loop trajectories; signals have shape (n, T), time (T,).

    After a candidate diverges its samples are NaN.

    Attributes:
        t: sample times.
        r: reference (T,).
        d: input disturbance (T,).
        y: plant output (n, T).
        u: plant input (controller output after limits), held over each sample (n, T).
        gains: (n, d) gains simulated.
        gain_names: their names.
        diverged: (n,) True where a candidate exceeded the divergence bound.
    """

    t: FloatArray
    r: FloatArray
    d: FloatArray
    y: FloatArray
    u: FloatArray
    gains: FloatArray
    gain_names: tuple[str, ...]
    diverged: NDArray[np.bool_]

    @classmethod
    def from_kernel(cls, sim: Simulator, gains: FloatArray, out: KernelOutput) -> Response:
        """Wrap a traced kernel run (``sim.run(gains, trace=True)``)."""
        if out.y is None or out.u is None:
            raise ValueError("the kernel run was not traced; call sim.run(..., trace=True)")
        return cls(t=sim.time, r=sim.reference(), d=sim.disturbance(), y=out.y, u=out.u,
                   gains=gains, gain_names=sim.structure.gain_names,
                   diverged=out.div_step >= 0)

    @property
    def e(self) -> FloatArray:
        """Error r − y, (n, T)."""
        return self.r[None, :] - self.y

    @property
    def n(self) -> int:
        return int(self.y.shape[0])

    def to_frame(self) -> Any:
        """A pandas DataFrame: columns t, r, y, u, e (plus ``candidate`` when n > 1)."""
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("Response.to_frame() needs pandas: pip install pandas") from exc
        frames = []
        for i in range(self.n):
            frame = pd.DataFrame({"t": self.t, "r": self.r, "y": self.y[i], "u": self.u[i],
                                  "e": self.e[i]})
            if self.n > 1:
                frame.insert(0, "candidate", i)
            frames.append(frame)
        return pd.concat(frames, ignore_index=True)

    def to_columns(self, index: int = 0) -> dict[str, FloatArray]:
        """The columns t, r, y, u of one candidate, for CSV output."""
        return {"t": self.t, "r": self.r, "y": self.y[index], "u": self.u[index]}

    def to_csv(self, index: int = 0) -> str:
        """One candidate's t, r, y, u as CSV text, every value to full precision."""
        columns = self.to_columns(index)
        lines = [",".join(columns)]
        lines += [",".join(repr(float(v)) for v in row)
                  for row in zip(*columns.values(), strict=True)]
        return "\n".join(lines) + "\n"

    def plot(self, axes: Any = None, labels: list[str] | None = None) -> Any:
        """Output (with reference) above, control signal below; returns the figure."""
        import matplotlib.pyplot as plt

        if axes is None:
            fig, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5.5))
        else:
            fig = axes[0].figure
        ax_y, ax_u = axes
        ax_y.plot(self.t, self.r, "k--", lw=1, label="r")
        for i in range(self.n):
            name = labels[i] if labels else (f"candidate {i}" if self.n > 1 else "y")
            ax_y.plot(self.t, self.y[i], lw=1.4, label=name)
            ax_u.plot(self.t, self.u[i], lw=1.2, label=name)
        ax_y.set_ylabel("output y")
        ax_u.set_ylabel("control u")
        ax_u.set_xlabel("time [s]")
        for ax in axes:
            ax.grid(True, alpha=0.3)
        ax_y.legend(loc="best", fontsize=8)
        return fig
