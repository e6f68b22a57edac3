"""Studies: single tuning runs, the paper's study, statistics over seeds."""

from deadtime.study.config import StudyConfig, config_from_mapping, load_config
from deadtime.study.paper import PAPER_COST, PAPER_GAINS, StudyResult, plan_runs, run_study
from deadtime.study.run import RunSpec, TuneResult, run_one, tune

__all__ = [
    "PAPER_COST",
    "PAPER_GAINS",
    "RunSpec",
    "StudyConfig",
    "StudyResult",
    "TuneResult",
    "config_from_mapping",
    "load_config",
    "plan_runs",
    "run_one",
    "run_study",
    "tune",
]
