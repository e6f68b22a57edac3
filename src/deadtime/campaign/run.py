"""Running a campaign: skip what the store has, fan the rest out, store each as it finishes."""

from __future__ import annotations

import sys
import traceback
from collections.abc import Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from tqdm import tqdm

from deadtime.campaign.spec import Campaign, CampaignRun
from deadtime.campaign.store import Store
from deadtime.study.executor import resolve_workers
from deadtime.study.run import RunSpec, run_one


def run_or_fail(spec: RunSpec) -> dict[str, Any]:
    """The worker: a run's record, or its error (a failing run never stops a campaign)."""
    try:
        return run_one(spec) | {"status": "done"}
    except Exception as exc:  # recorded, by design: one bad run never stops a campaign
        return {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5)}


@contextmanager
def open_executor(text: str) -> Iterator[Executor | None]:
    """``serial`` | ``process[:N]`` | ``dask:local`` | ``dask:tcp://HOST:PORT``.

    Pools made here are closed here; ``serial`` yields None (this process).
    """
    kind, _, arg = text.partition(":")
    if kind == "serial":
        yield None
    elif kind == "process":
        try:
            workers = resolve_workers(int(arg)) if arg else resolve_workers(0)
        except ValueError:
            raise ValueError(f"--executor process:N needs a whole number, got {arg!r}") from None
        if workers < 1:
            raise ValueError("--executor process:N needs N >= 1")
        with ProcessPoolExecutor(max_workers=workers) as pool:
            yield pool
    elif kind == "dask":
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise ValueError("the Dask executor needs the extra: pip install "
                             "'deadtime[dask]'") from None
        if arg == "local":
            with LocalCluster(n_workers=resolve_workers(0), threads_per_worker=1,
                              processes=True, dashboard_address=None) as cluster, \
                    Client(cluster) as client:
                yield client.get_executor()
        elif arg.startswith("tcp://"):
            try:
                client = Client(arg, timeout="5s")
            except OSError as exc:
                raise ValueError(f"cannot reach the Dask scheduler at {arg}: {exc}") from None
            try:
                yield client.get_executor()
            finally:
                client.close()
        else:
            raise ValueError(f"--executor dask:{arg}: expected dask:local or dask:tcp://HOST:PORT")
    else:
        raise ValueError(f"unknown executor {text!r}; use serial, process:N, dask:local or "
                         "dask:tcp://HOST:PORT")


def run_campaign(campaign: Campaign, store: Store, executor: Executor | None, *,
                 progress: bool | None = None) -> dict[str, int]:
    """Run every run the store does not have yet; returns counts of what happened."""
    store.plan(campaign.runs)
    done = store.finished_ids()
    pending: list[CampaignRun] = [r for r in campaign.runs if r.run_id not in done]
    show = sys.stderr.isatty() if progress is None else progress
    counts = {"skipped": len(campaign.runs) - len(pending), "done": 0, "failed": 0}
    bar: Any = tqdm(total=len(campaign.runs), initial=counts["skipped"], unit="run",
                    desc=campaign.name, disable=not show, dynamic_ncols=True)
    try:
        if executor is None:
            for run in pending:
                _store(store, run, run_or_fail(run.spec), counts)
                bar.update(1)
            return counts
        futures: dict[Future[dict[str, Any]], CampaignRun] = {
            executor.submit(run_or_fail, run.spec): run for run in pending}
        try:
            for future in as_completed(futures):
                _store(store, futures[future], future.result(), counts)
                bar.update(1)
        except BrokenProcessPool:
            raise RuntimeError("a worker process died; the runs stored so far are kept — "
                               "run the same command again to resume") from None
        finally:
            for future in futures:
                future.cancel()
        return counts
    finally:
        bar.close()


def _store(store: Store, run: CampaignRun, outcome: dict[str, Any],
           counts: dict[str, int]) -> None:
    if store.record(run.run_id, outcome):
        counts["done" if outcome["status"] == "done" else "failed"] += 1
    else:
        counts["skipped"] += 1  # another process stored it first
