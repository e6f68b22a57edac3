"""Classical tuning rules (SIMC, AMIGO) on low-order fits: baselines and seeds for optimizers."""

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

__all__ = [
    "FOPDTFit",
    "SOPDTFit",
    "amigo_pi",
    "amigo_pid",
    "half_rule_fopdt",
    "half_rule_sopdt",
    "simc_pi",
    "simc_pid",
]
