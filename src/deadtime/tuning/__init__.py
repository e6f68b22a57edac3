"""Getting gains: optimizer-based tuning (``tune``) and classical rules (SIMC, AMIGO) on
low-order fits, used as baselines and as seeds for optimizers."""

from deadtime.tuning.rules import (
    FOPDTFit,
    SOPDTFit,
    amigo_pi,
    amigo_pid,
    half_rule_fopdt,
    half_rule_sopdt,
    simc_pi,
    simc_pid,
)
from deadtime.tuning.tune import TuneResult, tune, tune_many

__all__ = [
    "FOPDTFit",
    "SOPDTFit",
    "TuneResult",
    "amigo_pi",
    "amigo_pid",
    "half_rule_fopdt",
    "half_rule_sopdt",
    "simc_pi",
    "simc_pid",
    "tune",
    "tune_many",
]
