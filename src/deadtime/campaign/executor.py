"""The one executor layer: runs fanned out to this process, local processes or Dask.

Parallelism is passed in, never owned: ``execute`` takes ``None`` (this
process), an ``int`` (a local pool of that many processes, 0 = one per core,
made and closed here) or any ``concurrent.futures.Executor`` (e.g. a Dask
client's ``get_executor()``), used as it is and left open. ``open_executor``
turns the CLI's ``serial | process[:N] | dask:local | dask:tcp://HOST:PORT``
into one. Local pools start their workers with ``forkserver`` (``spawn`` where
there is none), never ``fork``: numba, threads and Dask do not mix with fork.

Results depend on the run alone (its generator comes from its content), so
every executor gives bit-identical records.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
import traceback
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, TypeVar

from tqdm import tqdm

from deadtime.blas import one_blas_thread
from deadtime.campaign.record import Convergence, RunRecord
from deadtime.campaign.runs import Run
from deadtime.campaign.spec import Campaign
from deadtime.errors import DeadtimeError, WorkerDied
from deadtime.simulate.batch import LOCKSTEP_RUNS
from deadtime.tuning.tune import tune_many

if TYPE_CHECKING:
    from deadtime.campaign.store import Store

T = TypeVar("T")
R = TypeVar("R")


def resolve_workers(workers: int) -> int:
    """0 → one per core."""
    return (os.cpu_count() or 1) if workers == 0 else workers


def local_pool(workers: int) -> ProcessPoolExecutor:
    method = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
    return ProcessPoolExecutor(max_workers=resolve_workers(workers),
                               mp_context=multiprocessing.get_context(method),
                               initializer=_start_worker)


_worker_blas: Any = None


def _start_worker() -> None:
    """A pool worker is one core's worth: BLAS on one thread for its whole life, for
    every job (``deadtime.blas``; Dask's workers start with OPENBLAS_NUM_THREADS=1)."""
    global _worker_blas
    _worker_blas = one_blas_thread()


# Runs of one family (the same loop, optimizer and budget; any seed and objective)
# tuned together in lockstep (a study's 5 seeds × 3 objectives of a cell fit one group).
LOCKSTEP = LOCKSTEP_RUNS


def run_or_fail(run: Run) -> RunRecord:
    """The worker for one run: its record, or the error it raised."""
    return run_group([run])[0]


def run_group(runs: Sequence[Run]) -> list[RunRecord]:
    """The worker: runs of one family (they differ only in their seed and objective),
    tuned in lockstep (each result equals the run alone); a record per run, or the
    error it raised (one bad run never stops the others). The group's wall time is
    shared out evenly."""
    from deadtime import __version__

    start = time.perf_counter()
    first = runs[0]
    blank = [RunRecord(r.run_id, r.labels, "failed", r.root_seed, r.spawn_key, __version__)
             for r in runs]
    try:
        with one_blas_thread():
            results = tune_many(first.plant, first.structure, [r.optimizer for r in runs],
                                [r.seed() for r in runs], scenario=first.scenario,
                                objective=[r.objective for r in runs],
                                max_iter=first.iterations)
    except Exception as exc:  # recorded, by design: the same error for the whole group
        seconds = (time.perf_counter() - start) / len(runs)
        error, trace = f"{type(exc).__name__}: {exc}", traceback.format_exc(limit=5)
        return [replace(b, error=error, traceback=trace, seconds=seconds) for b in blank]
    seconds = (time.perf_counter() - start) / len(runs)
    records = []
    for record, result in zip(blank, results, strict=True):
        if isinstance(result, Exception):
            records.append(replace(record, error=f"{type(result).__name__}: {result}",
                                   seconds=seconds))
            continue
        opt, h = result.optimization, result.optimization.history
        records.append(replace(
            record, status="done", gains=result.gains, fun=result.fun,
            metrics=result.metrics,
            convergence=Convergence(tuple(int(v) for v in h.nit),
                                    tuple(int(v) for v in h.nfev),
                                    tuple(float(v) for v in h.best)),
            nfev=opt.nfev, nit=opt.nit, message=opt.message, seconds=seconds))
    return records


def lockstep_groups(runs: Sequence[Run], size: int = LOCKSTEP) -> list[list[Run]]:
    """Runs grouped by family (``Run.family``), in run order, at most ``size`` each: the
    work items of ``execute``, the likely longest first (so that the last items to
    finish, while some workers already idle, are short ones)."""
    cells: dict[str, list[Run]] = {}
    for run in runs:
        cells.setdefault(run.family, []).append(run)
    groups = [members[i:i + size] for members in cells.values()
              for i in range(0, len(members), size)]
    return sorted(groups, key=lambda g: -sum(_expected_work(r) for r in g))


def _expected_work(run: Run) -> float:
    """A rough relative cost of a run, for ordering only: its scenarios (a robust
    objective's delays and profiles, about half of which a losing candidate skips),
    twice as much with a predictor's models."""
    robustness = run.objective.delay_range
    scenarios = 1.0 if robustness is None else 1.0 + 0.5 * (robustness.grid
                                                            + len(robustness.profiles))
    return scenarios * (2.0 if run.structure.uses_predictor else 1.0)


@dataclass(frozen=True)
class Execution:
    """What ``execute`` did: a record per run (in run order) and counts."""

    records: tuple[RunRecord, ...]
    computed: int
    failed: int
    skipped: int


def compile_for(runs: Sequence[Run], loops: Sequence[tuple[Any, Any]] = (),
                show: bool = False) -> None:
    """The compile phase (``deadtime.precompile``) for these runs and the loops the
    caller simulates a controller at a time, here, before any worker gets work: the
    workers then load every kernel from numba's cache instead of compiling the same
    ones side by side."""
    from deadtime.precompile import compile_phase

    compile_phase([(run.plant, run.structure) for run in runs], loops, analysis=True,
                  progress=show)


def on_executor(executor: int | Executor | None, fn: Callable[..., R], *args: Any
                ) -> Future[R]:
    """``fn(*args)`` as a task on ``executor`` when it is an Executor (queued behind what
    its workers already have, so the caller only plans, collects and writes), else
    here and now (an error raised at once): a Future either way."""
    if isinstance(executor, Executor):
        return executor.submit(fn, *args)
    future: Future[R] = Future()
    future.set_result(fn(*args))
    return future


def _submitted(pool: Executor, fn: Callable[[T], R], items: Sequence[T]) -> list[Future[R]]:
    return [pool.submit(fn, item) for item in items]


def completed(futures: Sequence[Future[R]]) -> Generator[R, None, None]:
    """The futures' results as they finish; a dead worker is one WorkerDied, and what
    is left is cancelled when the caller stops (an error, or done)."""
    try:
        for future in as_completed(futures):
            yield future.result()
    except BrokenProcessPool:
        raise WorkerDied("a worker process died; the runs stored so far are kept — run the "
                         "same command again to resume") from None
    finally:
        for future in futures:
            future.cancel()


def execute(runs: Sequence[Run], executor: int | Executor | None = None, *,
            store: Store | None = None, progress: bool | None = None,
            description: str = "runs") -> Execution:
    """Run every run (those ``store`` has are read back instead) and return their records.

    With a store each record is stored as soon as it arrives, in its own
    transaction, so a killed execution loses only the runs in flight. The kernels
    the runs need are compiled here first (``compile_for``), once per machine.
    """
    (execution,) = execute_stages([runs], executor, store=store, progress=progress,
                                  description=description)
    return execution


def execute_stages(stages: Sequence[Sequence[Run]], executor: int | Executor | None = None,
                   *, store: Store | None = None, progress: bool | None = None,
                   description: str = "runs", own_loops: Sequence[tuple[Any, Any]] = (),
                   ) -> Generator[Execution, None, None]:
    """``execute`` for several sets of runs submitted at once, yielding each set's
    Execution (in order) as soon as its last run is in, while the later sets keep
    the workers busy: the caller can work on the first results meanwhile.

    Every stage's groups are submitted before the first is yielded; leaving the
    iteration early cancels the runs not started yet. A run several stages share
    (the same content and seed) is computed once, for the first of them: each
    Execution counts as ``computed`` the runs computed for it and as ``skipped`` those
    read back from the store, so that the counts of all stages add up to the
    distinct runs. Before any run, the compile phase (``compile_for``) compiles here
    what the runs and ``own_loops`` need: loops (plant, structure) the caller, or tasks
    it submits to the same executor, will simulate a controller at a time.
    """
    stored: dict[str, RunRecord] = {}
    if store is not None:
        for runs in stages:
            stored |= store.records(runs)
    from_store = set(stored)
    counted: set[str] = set()  # stored runs an earlier stage counted as skipped
    seen: set[str] = set()
    pending: list[list[Run]] = []
    for runs in stages:
        todo = [r for r in runs if r.run_id not in stored and r.run_id not in seen]
        seen.update(r.run_id for r in todo)
        pending.append(todo)
    total = len(from_store) + len(seen)
    show = sys.stderr.isatty() if progress is None else progress
    if executor is not None and not isinstance(executor, Executor) and (
            not isinstance(executor, int) or isinstance(executor, bool) or executor < 0):
        raise DeadtimeError(f"executor must be None, an Executor or a number of worker "
                            f"processes >= 0, got {executor!r}")
    everything = [r for runs in pending for r in runs]
    if everything:  # before any worker starts or gets work: they only load kernels
        compile_for(everything, own_loops, show)
    bar: Any = tqdm(total=total, initial=len(from_store), unit="run",
                    desc=description, disable=not show, dynamic_ncols=True)
    fresh: dict[str, RunRecord] = {}
    pool: Executor | None = None
    owned = False
    if isinstance(executor, Executor):
        pool = executor
    elif executor is not None and resolve_workers(executor) > 1 and len(everything) > 1:
        pool, owned = local_pool(executor), True
    outcomes: Generator[list[RunRecord], None, None] | None = None
    try:
        groups = [lockstep_groups(runs) for runs in pending]
        if pool is None:
            outcomes = (run_group(g) for stage in groups for g in stage)
        else:
            outcomes = completed(_submitted(pool, run_group,
                                             [g for stage in groups for g in stage]))
        missing = [{r.run_id for r in runs} for runs in pending]
        for k, runs in enumerate(stages):
            while missing[k]:
                for record in next(outcomes):
                    if store is None or store.add(record):
                        fresh[record.run_id] = record
                    else:  # another process stored it first: keep theirs
                        stored[record.run_id] = store.records_by_id(
                            [record.run_id])[record.run_id]
                    for left in missing:
                        left.discard(record.run_id)
                    bar.update(1)
            by_id = stored | fresh
            mine = {r.run_id for r in pending[k]}
            computed = [fresh[i] for i in mine if i in fresh]
            skipped = {r.run_id for r in runs if r.run_id in from_store} - counted
            counted |= skipped
            yield Execution(records=tuple(by_id[r.run_id].relabelled(r.labels) for r in runs),
                            computed=len(computed), failed=sum(not r.done for r in computed),
                            skipped=len(skipped))
    finally:
        if outcomes is not None:
            outcomes.close()  # cancels the runs not started (a stage left early)
        bar.close()
        if owned and pool is not None:  # close only the pools made here
            pool.shutdown(cancel_futures=True)


def run_campaign(campaign: Campaign, executor: int | Executor | None = None, *,
                 store: Store | None = None, progress: bool | None = None) -> Execution:
    """Plan a campaign's runs in the store (if any), then ``execute`` them."""
    runs = campaign.runs()
    if store is not None:
        store.plan(campaign, runs)
    return execute(runs, executor, store=store, progress=progress, description=campaign.name)


def run_campaigns(campaigns: Sequence[Campaign], executor: int | Executor | None = None, *,
                  store: Store | None = None, progress: bool | None = None,
                  own_loops: Sequence[tuple[Any, Any]] = ()) -> Generator[Execution, None, None]:
    """``run_campaign`` for several campaigns at once (``execute_stages``; ``own_loops`` as
    there): each one's Execution as soon as it is complete, the later ones running
    meanwhile."""
    stages = [c.runs() for c in campaigns]
    if store is not None:
        for campaign, runs in zip(campaigns, stages, strict=True):
            store.plan(campaign, runs)
    return execute_stages(stages, executor, store=store, progress=progress,
                          description=" + ".join(c.name for c in campaigns),
                          own_loops=own_loops)


@contextmanager
def open_executor(text: str) -> Iterator[Executor | None]:
    """``serial`` | ``process[:N]`` | ``dask:local`` | ``dask:tcp://HOST:PORT``.

    Pools made here are closed here; ``serial`` yields None (this process).
    """
    kind, _, arg = text.partition(":")
    if kind == "serial" and not arg:
        yield None
    elif kind == "process":
        try:
            workers = resolve_workers(int(arg)) if arg else resolve_workers(0)
        except ValueError:
            raise DeadtimeError(f"--executor process:N needs a whole number, got {arg!r}") \
                from None
        if workers < 1:
            raise DeadtimeError("--executor process:N needs N >= 1")
        with local_pool(workers) as pool:
            yield pool
    elif kind == "dask":
        with _dask(arg) as pool:
            yield pool
    else:
        raise DeadtimeError(f"unknown executor {text!r}; use serial, process:N, dask:local or "
                            "dask:tcp://HOST:PORT")


#: Dask's settings for runs that hold the GIL for seconds (``dask:local``; a cluster's
#: processes take them as environment variables, docs/campaigns.md, "On a cluster"):
#: no statistical profiler (it samples every worker's stack every 10 ms, taking the GIL
#: from the run); no scheduler-side queuing (a worker would ask for its next task only
#: when one ends, a round trip through the client process's event loop, which the
#: client's own work holds up); and the event loops' periodic wake-ups (a tick every
#: 20 ms, a memory check every 100 ms), each of which takes the GIL from the run, at 1 s.
DASK_CONFIG: dict[str, object] = {
    "distributed.worker.profile.enabled": False,
    "distributed.scheduler.worker-saturation": float("inf"),
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
}


def dask_environment() -> dict[str, str]:
    """``DASK_CONFIG`` as the environment variables a cluster's scheduler and workers
    read (``DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False`` …)."""
    return {"DASK_" + key.upper().replace(".", "__").replace("-", "_"): str(value)
            for key, value in DASK_CONFIG.items()}


@contextmanager
def _dask(arg: str) -> Iterator[Executor]:
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise DeadtimeError("the Dask executor needs the extra: pip install "
                            "'deadtime[dask]'") from None
    if arg == "local":
        import dask

        with dask.config.set(DASK_CONFIG), \
                LocalCluster(n_workers=resolve_workers(0), threads_per_worker=1,
                             processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            yield client.get_executor()
    elif arg.startswith("tcp://"):
        try:
            client = Client(arg, timeout="5s")
        except OSError as exc:
            raise DeadtimeError(f"cannot reach the Dask scheduler at {arg}: {exc}") from None
        try:
            yield client.get_executor()
        finally:
            client.close()
    else:
        raise DeadtimeError(f"--executor dask:{arg}: expected dask:local or "
                            "dask:tcp://HOST:PORT")
