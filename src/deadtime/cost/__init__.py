"""Costs: integral and step-response metrics, weighted objectives, the batch cost."""

from deadtime.cost.metrics import METRIC_DESCRIPTIONS, METRIC_NAMES, Metrics, evaluate_metrics
from deadtime.cost.objective import BatchCost, Objective

__all__ = [
    "METRIC_DESCRIPTIONS",
    "METRIC_NAMES",
    "BatchCost",
    "Metrics",
    "Objective",
    "evaluate_metrics",
]
