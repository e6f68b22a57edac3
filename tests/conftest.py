"""Shared fixtures: the paper's plants and gains (docs/paper.md), as the paper prints them."""

from __future__ import annotations

import os

import pytest
from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

# Two test processes on two cores (pyproject's `-n 2`): BLAS threads beside them only
# spin against the other process (deadtime/blas.py; the suite took 243 s with
# OpenBLAS's thread per core, 176 s with one). The CLI's subprocesses inherit the
# variables; this process may have loaded numpy already, so it is limited directly too.
for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")
_blas = threadpool_limits(limits=1, user_api="blas")

# Tables 2/4/6: (Kp1, Ki, Kd, Kp2) per plant and optimizer.
PAPER_GAINS = {
    ("G1", "FPA"): (5.3, 0.43, 12.8, 1.3),
    ("G1", "HBO"): (6.4, 0.8, 18.86, 0.9),
    ("G2", "FPA"): (5.2, 0.3, 14.7, 0.8),
    ("G2", "HBO"): (6.8, 0.54, 19.4, 1.2),
    ("G3", "FPA"): (2.8, 0.25, 4.7, 0.3),
    ("G3", "HBO"): (1.3, 0.33, 3.5, 0.1),
}


@pytest.fixture
def paper_gains() -> dict[tuple[str, str], tuple[float, float, float, float]]:
    return dict(PAPER_GAINS)
