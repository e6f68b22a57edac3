"""A study's results: every run's record and the rows derived from them, typed."""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from deadtime.analysis.robustness import LoopRobustness
from deadtime.campaign.record import RunRecord
from deadtime.campaign.runs import Cell
from deadtime.campaign.spec import Campaign
from deadtime.cost.metrics import ControllerMetrics
from deadtime.cost.objective import Objective
from deadtime.errors import DeadtimeError
from deadtime.simulate.scenario import Scenario
from deadtime.study.compensators import CompensatorRow
from deadtime.study.robustness import SweepPoint
from deadtime.study.stats import rank_sum, summarize
from deadtime.study.tradeoff import TradeoffPoint

if TYPE_CHECKING:
    from deadtime.simulate.response import Response
    from deadtime.study.verdicts import Verdict

CELL_KEYS = ("objective", "plant", "structure", "optimizer")


@dataclass(frozen=True)
class ObjectiveCosts:
    """One controller simulated in the study's scenario: F under each objective, its metrics."""

    F: Mapping[str, float]
    metrics: ControllerMetrics


@dataclass(frozen=True)
class ReferenceController:
    """A controller from outside the study's runs, simulated in its scenario: a classical
    rule's (SIMC, AMIGO), or the paper's own gains; or why the rule does not apply.

    Attributes:
        source: the rule ("SIMC PI" …) or the optimizer whose gains the paper printed.
    """

    plant: str
    source: str
    structure: str = ""
    gains: Mapping[str, float] = field(default_factory=dict)
    evaluation: ObjectiveCosts | None = None
    error: str | None = None


@dataclass(frozen=True)
class RobustnessRow:
    """A cell's best controller under one true plant delay (or delay profile)."""

    cell: Cell
    point: SweepPoint


@dataclass(frozen=True)
class MarginsRow:
    """Margins and the exact delay-stability interval of a cell's best controller."""

    cell: Cell
    robustness: LoopRobustness


@dataclass(frozen=True)
class CellStatistics:
    """Final F over a cell's finished runs; ``infeasible_runs`` found no controller
    meeting their constraints (none stable over the required delay range), a result;
    ``failed_runs`` raised an error."""

    cell: Cell
    summary: Mapping[str, float]  # study.stats.summarize: best, median, mean, std, …
    diverged_runs: int
    failed_runs: int = 0
    infeasible_runs: int = 0


@dataclass(frozen=True)
class RankSum:
    """Two-sided Mann–Whitney U between two optimizers' final F in one cell."""

    objective: str
    plant: str
    structure: str
    optimizer_a: str
    optimizer_b: str
    median_a: float
    median_b: float
    U: float
    p_value: float


@dataclass
class StudyResult:
    """Every run of a study plus the rows derived from them.

    ``records`` holds every run's record in spec order, failed ones included;
    ``runs`` only the finished ones, which everything else is computed from.
    """

    campaign: Campaign
    records: list[RunRecord]
    baselines: list[ReferenceController] = field(default_factory=list)
    paper_gains: list[ReferenceController] = field(default_factory=list)
    robustness: list[RobustnessRow] = field(default_factory=list)
    margins: list[MarginsRow] = field(default_factory=list)
    tradeoff: list[TradeoffPoint] = field(default_factory=list)
    compensators: list[CompensatorRow] = field(default_factory=list)
    verdicts: list[Verdict] = field(default_factory=list)
    responses: dict[Cell, Response] = field(default_factory=dict)  # best runs the figures draw
    info: dict[str, str | int | float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if len(self.campaign.scenarios) != 1:
            names = [s.label for s in self.campaign.scenarios]
            raise DeadtimeError(f"a study compares its cells under one scenario; spec "
                                f"{self.campaign.name!r} has {len(names)} ({', '.join(names)}): "
                                "run it with deadtime campaign run, or keep one scenario")

    # ------------------------------------------------------------------ the spec's axes
    @property
    def scenario(self) -> Scenario:
        return self.campaign.scenarios[0].value

    @property
    def objectives(self) -> tuple[str, ...]:
        return tuple(e.label for e in self.campaign.objectives)

    @property
    def plants(self) -> tuple[str, ...]:
        return tuple(e.label for e in self.campaign.plants)

    @property
    def structures(self) -> tuple[str, ...]:
        return tuple(e.label for e in self.campaign.structures)

    @property
    def optimizers(self) -> tuple[str, ...]:
        return tuple(e.label for e in self.campaign.optimizers)

    def objective(self, label: str) -> Objective:
        return self.campaign.objective(label)

    # ------------------------------------------------------------------ lookups
    @property
    def runs(self) -> list[RunRecord]:
        return [r for r in self.records if r.done]

    @property
    def failed(self) -> list[RunRecord]:
        """Runs that raised an error (not those that ended infeasible)."""
        return [r for r in self.records if not r.done and not r.infeasible]

    @property
    def infeasible(self) -> list[RunRecord]:
        """Runs that found no controller meeting their constraints: a result."""
        return [r for r in self.records if r.infeasible]

    def cell_runs(self, cell: Cell) -> list[RunRecord]:
        return [r for r in self.runs if r.labels.cell == cell]

    def cells(self) -> list[Cell]:
        return list(dict.fromkeys(r.labels.cell for r in self.runs))

    def best_run(self, cell: Cell) -> RunRecord | None:
        runs = self.cell_runs(cell)
        return min(runs, key=lambda r: r.fun) if runs else None

    def costs(self, cell: Cell) -> list[float]:
        return [r.fun for r in self.cell_runs(cell)]

    # ------------------------------------------------------------------ statistics
    def statistics(self) -> list[CellStatistics]:
        """Every cell of the spec that has runs, finished or not (failed runs counted)."""
        rows = []
        for cell in dict.fromkeys(r.labels.cell for r in self.records):
            costs = self.costs(cell)
            failed = sum(1 for r in self.failed if r.labels.cell == cell)
            infeasible = sum(1 for r in self.infeasible if r.labels.cell == cell)
            rows.append(CellStatistics(cell, summarize(costs) if costs else {"n": 0},
                                       sum(r.diverged for r in self.cell_runs(cell)), failed,
                                       infeasible))
        return rows

    def rank_sums(self) -> list[RankSum]:
        rows = []
        for objective, plant, structure in itertools.product(self.objectives, self.plants,
                                                             self.structures):
            for a, b in itertools.combinations(self.optimizers, 2):
                ca = self.costs((objective, plant, structure, a))
                cb = self.costs((objective, plant, structure, b))
                if not ca or not cb:
                    continue
                u, p = rank_sum(ca, cb)
                rows.append(RankSum(objective, plant, structure, a, b, float(np.median(ca)),
                                    float(np.median(cb)), u, p))
        return rows

    # ------------------------------------------------------------------ edges
    def to_frame(self) -> Any:
        """The finished runs as a pandas DataFrame, one row per run (gains as columns)."""
        import pandas as pd

        rows = []
        for r in self.runs:
            assert r.metrics is not None
            rows.append(dict(zip(CELL_KEYS, r.labels.cell, strict=True))
                        | {"seed_index": r.labels.seed_index, "fun": r.fun, "nfev": r.nfev,
                           "seconds": r.seconds}
                        | {f"gain_{k}": v for k, v in r.gains.items()}
                        | {k: getattr(r.metrics, k) for k in ("iae", "iau", "overshoot",
                                                              "diverged")})
        return pd.DataFrame(rows)

    def to_dict(self) -> dict[str, object]:
        """Everything, as plain values (``deadtime.files.json_text`` makes it JSON)."""
        derived: dict[str, list[Any]] = {
                   "statistics": self.statistics(), "rank_sums": self.rank_sums(),
                   "baselines": self.baselines, "paper_gains": self.paper_gains,
                   "robustness": self.robustness, "tradeoff": self.tradeoff,
                   "compensators": self.compensators}
        return {"spec": self.campaign.to_mapping(), "info": self.info,
                "runs": [r.to_dict() for r in self.records]} | {
                    key: [asdict(row) for row in rows] for key, rows in derived.items()} | {
                    "margins": [{"cell": list(m.cell)} | m.robustness.to_dict()
                                for m in self.margins]} | {
                    "verdicts": [asdict(v) for v in self.verdicts]}
