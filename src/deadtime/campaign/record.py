"""The result of one run, as one frozen record from the worker to the store, JSON, CSV and report.

``to_dict``/``from_dict`` are used only at the edges (results.json, CSV, SQLite);
everything in between reads attributes.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from deadtime.campaign.runs import RunLabels
from deadtime.cost.metrics import ControllerMetrics

Status = Literal["done", "failed"]
# How a run's error starts when it ended infeasible (``deadtime.errors.Infeasible``).
INFEASIBLE = "Infeasible: "


@dataclass(frozen=True)
class Convergence:
    """Best cost so far at the end of each iteration (index 0: the initial population)."""

    nit: tuple[int, ...]
    nfev: tuple[int, ...]
    best: tuple[float, ...]


@dataclass(frozen=True)
class RunRecord:
    """What one run produced, or why it failed.

    Attributes:
        run_id: the run's content key.
        labels: how the current spec names the run.
        status: "done" or "failed".
        gains: every gain of the structure by name (fixed ones included); empty if failed.
        fun: the tuned controller's cost F (NaN if failed).
        metrics: the tuned controller's metrics under the run's scenario.
        convergence: the optimizer's best-so-far history.
        nfev, nit, message: as in ``OptimizeResult``.
        root_seed, spawn_key: the run's generator, ``SeedSequence(root_seed, spawn_key=...)``.
        error, traceback: what a failed run raised.
        seconds: wall time of the run in its worker (not part of the result).
        version: the deadtime version that computed it.
    """

    run_id: str
    labels: RunLabels
    status: Status
    root_seed: int
    spawn_key: tuple[int, ...]
    version: str
    gains: Mapping[str, float] = field(default_factory=dict)
    fun: float = math.nan
    metrics: ControllerMetrics | None = None
    convergence: Convergence | None = None
    nfev: int = 0
    nit: int = 0
    message: str = ""
    error: str | None = None
    traceback: str | None = None
    seconds: float = 0.0

    @property
    def done(self) -> bool:
        return self.status == "done"

    @property
    def infeasible(self) -> bool:
        """Ended without a controller that meets the run's constraints (no candidate
        stable over its required delay range): a result, not a failure of the run."""
        return self.status == "failed" and (self.error or "").startswith(INFEASIBLE)

    @property
    def diverged(self) -> bool:
        return self.metrics is not None and self.metrics.diverged

    def relabelled(self, labels: RunLabels) -> RunRecord:
        """The same result under the names of another spec that plans the same run."""
        return replace(self, labels=labels)

    def to_dict(self) -> dict[str, object]:
        """JSON-ready (NaN → None); ``from_dict`` reads it back."""
        c = self.convergence
        return {
            "run_id": self.run_id, "objective": self.labels.objective,
            "scenario": self.labels.scenario, "plant": self.labels.plant,
            "structure": self.labels.structure, "optimizer": self.labels.optimizer,
            "seed_index": self.labels.seed_index, "status": self.status,
            "root_seed": self.root_seed, "spawn_key": list(self.spawn_key),
            "gains": dict(self.gains), "fun": None if math.isnan(self.fun) else self.fun,
            "metrics": self.metrics.to_dict() if self.metrics else None,
            "history_nit": list(c.nit) if c else None,
            "history_nfev": list(c.nfev) if c else None,
            "history_best": list(c.best) if c else None,
            "nfev": self.nfev, "nit": self.nit, "message": self.message, "error": self.error,
            "traceback": self.traceback, "seconds": self.seconds, "version": self.version,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> RunRecord:
        labels = RunLabels(d["objective"], d["scenario"], d["plant"], d["structure"],
                           d["optimizer"], int(d["seed_index"]))
        convergence = None
        if d.get("history_best") is not None:
            convergence = Convergence(tuple(d["history_nit"]), tuple(d["history_nfev"]),
                                      tuple(float(v) for v in d["history_best"]))
        return cls(
            run_id=d["run_id"], labels=labels, status=d["status"], root_seed=d["root_seed"],
            spawn_key=tuple(d["spawn_key"]), version=d["version"], gains=dict(d["gains"]),
            fun=math.nan if d["fun"] is None else float(d["fun"]),
            metrics=ControllerMetrics.from_dict(d["metrics"]) if d["metrics"] else None,
            convergence=convergence, nfev=d["nfev"], nit=d["nit"], message=d["message"],
            error=d["error"], traceback=d["traceback"], seconds=d["seconds"],
        )
