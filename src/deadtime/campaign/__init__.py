"""The run pipeline: specs (TOML or Python) → content-keyed runs → one executor layer → SQLite.

``deadtime campaign`` and ``deadtime reproduce`` are both this pipeline; a
study is a campaign plus its report (``deadtime.study``).
"""

from deadtime.campaign.executor import (
    Execution,
    execute,
    execute_stages,
    open_executor,
    run_campaign,
    run_campaigns,
    run_or_fail,
)
from deadtime.campaign.record import Convergence, RunRecord
from deadtime.campaign.runs import Run, RunLabels
from deadtime.campaign.spec import (
    Campaign,
    Entry,
    ReportSettings,
    campaign_from_mapping,
    load_campaign,
)
from deadtime.campaign.store import SpecStatus, Store, StoreError
from deadtime.errors import WorkerDied

__all__ = [
    "Campaign",
    "Convergence",
    "Entry",
    "Execution",
    "ReportSettings",
    "Run",
    "RunLabels",
    "RunRecord",
    "SpecStatus",
    "Store",
    "StoreError",
    "WorkerDied",
    "campaign_from_mapping",
    "execute",
    "execute_stages",
    "load_campaign",
    "open_executor",
    "run_campaign",
    "run_campaigns",
    "run_or_fail",
]
