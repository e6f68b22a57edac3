"""Studies: a campaign plus its report, the paper's study, robustness sweeps, statistics."""

from deadtime.study.paper import PAPER_COST, PAPER_GAINS, paper_study, paper_study_mapping
from deadtime.study.result import StudyResult
from deadtime.study.robustness import SweepPoint, sweep
from deadtime.study.run import run_study

__all__ = [
    "PAPER_COST",
    "PAPER_GAINS",
    "StudyResult",
    "SweepPoint",
    "paper_study",
    "paper_study_mapping",
    "run_study",
    "sweep",
]
