"""BLAS on one thread, where this project's linear algebra runs.

Everything here is many small computations (a simulation's bookkeeping, a fit's
least squares on a few thousand samples), and every core already runs one of them:
a worker per core, or the tests' two processes. OpenBLAS threads beside them only
spin against the other processes, a benchmark's model fits most of all
(benchmarks/README.md, "BLAS threads", has the measurements). Its threads also
split a product's sums differently, so a fit's last bits depended on the thread
count, hence on the executor (Dask's workers already run one thread) and the
machine.
"""

from __future__ import annotations

from typing import Any


def one_blas_thread() -> Any:
    """A context manager: BLAS limited to one thread inside it."""
    from threadpoolctl import threadpool_limits  # type: ignore[import-untyped]

    return threadpool_limits(limits=1, user_api="blas")
