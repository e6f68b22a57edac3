"""Campaigns: many tuning runs from a TOML spec, on local processes or Dask, stored in SQLite."""

from deadtime.campaign.run import open_executor, run_campaign, run_or_fail
from deadtime.campaign.spec import Campaign, CampaignRun, campaign_from_mapping, load_campaign
from deadtime.campaign.store import Store, StoreError

__all__ = [
    "Campaign",
    "CampaignRun",
    "Store",
    "StoreError",
    "campaign_from_mapping",
    "load_campaign",
    "open_executor",
    "run_campaign",
    "run_or_fail",
]
