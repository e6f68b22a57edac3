"""From a step test (or a model) to the controller to run, with the evidence:
``deadtime design`` (docs/design.md)."""

from deadtime.design.choice import MS_SLACK, SIMPLER_WITHIN, Candidate
from deadtime.design.region import Region, confidence_region
from deadtime.design.run import DesignResult, DesignSettings, design_fit, design_model

__all__ = ["MS_SLACK", "SIMPLER_WITHIN", "Candidate", "DesignResult", "DesignSettings",
           "Region", "confidence_region", "design_fit", "design_model"]
