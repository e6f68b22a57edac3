"""Costs: integral and step-response metrics, weighted objectives, the batch cost."""

from deadtime.cost.delay_range import DelayRobustness
from deadtime.cost.metrics import METRIC_DESCRIPTIONS, METRIC_NAMES, Metrics, evaluate_metrics
from deadtime.cost.objective import BatchCost, Objective
from deadtime.cost.robust import GuaranteedRobustCost, RobustCost, delay_set_cost

__all__ = [
    "METRIC_DESCRIPTIONS",
    "METRIC_NAMES",
    "BatchCost",
    "DelayRobustness",
    "GuaranteedRobustCost",
    "Metrics",
    "Objective",
    "RobustCost",
    "delay_set_cost",
    "evaluate_metrics",
]
