"""The compiled kernels' math (cos, sin, pow, exp) is the C library's on every machine,
as Python's ``math`` is: with Intel's SVML present (the icc_rt package) numba would
vectorize those calls with SVML's, whose last bits differ (docs/campaigns.md,
"Reproducible where"). numba reads the setting when it is first imported, so
``deadtime`` imports this module before anything that imports numba."""

import os

os.environ.setdefault("NUMBA_DISABLE_INTEL_SVML", "1")
