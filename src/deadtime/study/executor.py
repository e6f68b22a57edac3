"""Map a picklable function over run specs on local processes or any Executor.

Parallelism is passed in, never owned: an ``int`` makes (and closes) a local
process pool of that many workers, an ``Executor`` (e.g. a Dask client's
``get_executor()``) is used as it is and left open, ``None`` or 1 runs in this
process. Results come back in input order, whatever order they finish in.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from typing import Any, TypeVar

from tqdm import tqdm

T = TypeVar("T")
R = TypeVar("R")


def resolve_workers(workers: int) -> int:
    """0 → one per core."""
    return os.cpu_count() or 1 if workers == 0 else workers


def map_runs(
    fn: Callable[[T], R],
    items: Sequence[T],
    executor: int | Executor | None = None,
    *,
    progress: bool | None = None,
    description: str = "runs",
) -> list[R]:
    """[fn(item) for item in items], possibly in parallel, with a progress bar on a terminal."""
    show = sys.stderr.isatty() if progress is None else progress
    bar: Any = tqdm(total=len(items), desc=description, disable=not show, unit="run",
                    dynamic_ncols=True)
    try:
        if executor is None or executor == 1:
            out = []
            for item in items:
                out.append(fn(item))
                bar.update(1)
            return out
        if isinstance(executor, int):
            with ProcessPoolExecutor(max_workers=resolve_workers(executor)) as pool:
                return _collect(pool, fn, items, bar)
        return _collect(executor, fn, items, bar)
    finally:
        bar.close()


def _collect(pool: Executor, fn: Callable[[T], R], items: Sequence[T], bar: Any) -> list[R]:
    futures: dict[Future[R], int] = {pool.submit(fn, item): i for i, item in enumerate(items)}
    results: list[R | None] = [None] * len(items)
    try:
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.update(1)
    except BaseException:
        for future in futures:
            future.cancel()
        raise
    return results  # type: ignore[return-value]
