"""Tuned controllers as code that runs every sample on real hardware (``docs/export.md``)."""

from deadtime.codegen.law import DiscreteLaw, discrete_law
from deadtime.codegen.python import render_python

__all__ = ["DiscreteLaw", "discrete_law", "render_python"]
