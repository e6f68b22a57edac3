"""Frequency-domain analysis with exact delays: loop transfer, margins, sensitivity."""

from deadtime.analysis.margins import Margins, loop_response, margins

__all__ = ["Margins", "loop_response", "margins"]
