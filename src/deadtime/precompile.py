"""The compile phase: the compiled kernels a command needs, compiled once, in this
process, before its work starts.

numba compiles a kernel the first time it is called with new argument types and
saves the machine code in its disk cache (beside the package, or in
``NUMBA_CACHE_DIR``); every later process loads it instead (docs/campaigns.md, "The
compile step"). A command lists the loops it will simulate and calls
``compile_phase`` before any pool's worker gets work: this process compiles what
the cache lacks, so no two processes compile the same kernel and numba's cache
index (which two processes saving at once could overwrite) has one writer per
kernel; the workers only load. With everything cached the phase only loads, and
shows nothing. On two cores or more and a cold cache, a second process compiles
part of it meanwhile (``split``: the loop-independent kernels, and the one-lane
specializations when that evens the two out), which the phase waits for.

What a phase compiles: the simulator's specializations for the loops
(``kernel_jobs``: per plant, model and filter order, in blocks of eight and one
lane), and, when asked, the exact delay analysis, the margins and Ms
(the same kernels for every loop) and identification's forced responses.
``deadtime compile`` runs the phase ahead for the built-in studies and batches (a
CI image, a cluster's workers).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
from tqdm import tqdm

from deadtime.errors import DeadtimeError
from deadtime.simulate.batch import specialization_key
from deadtime.simulate.kernel import VECTOR_LANES
from deadtime.simulate.scenario import Scenario
from deadtime.simulate.simulator import Simulator

Loop = tuple[Any, Any]  # (plant, structure)


@dataclass(frozen=True)
class KernelJob:
    """One simulator specialization: a loop (plant, structure) in blocks of ``lanes``."""

    plant: Any
    structure: Any
    lanes: int


def _probe(plant: Any, structure: Any) -> Simulator | None:
    """A short simulator of the loop, whose tables are the kernel's for it (None: a loop
    the simulator refuses; its run will say why)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a loop's warnings are its run's to give
        try:
            return Simulator(plant, structure,
                             Scenario(t_final=0.05, dt=0.01, disturbance_time=0.02))
        except (DeadtimeError, ValueError):
            return None


def kernel_jobs(loops: Iterable[Loop], single: Iterable[Loop] = ()) -> list[KernelJob]:
    """One job per specialization that simulating these loops needs: blocks of
    ``VECTOR_LANES`` (a batch's bulk) and one lane (a batch's tail, a controller's
    metrics) per distinct set of orders (``batch.specialization_key``); for the loops
    ``single``, only ever simulated a controller at a time, one lane only."""
    jobs: dict[tuple[int, ...], KernelJob] = {}
    seen: set[str] = set()
    for lane_counts, group in (((VECTOR_LANES, 1), loops), ((1,), single)):
        for plant, structure in group:
            if (text := f"{lane_counts} {plant!r} {structure!r}") in seen:  # no hash
                continue
            seen.add(text)
            sim = _probe(plant, structure)
            if sim is None:
                continue
            for lanes in lane_counts:
                jobs.setdefault(specialization_key(sim.tables, lanes),
                                KernelJob(plant, structure, lanes))
    return list(jobs.values())


def compile_job(job: KernelJob) -> None:
    """Compile (or load from numba's disk cache) one job's specialization."""
    sim = _probe(job.plant, job.structure)
    if sim is not None:
        low, high = np.array(job.structure.bounds).T
        sim.run(job.structure.expand(np.tile((low + high) / 2.0, (job.lanes, 1))),
                columns=frozenset())


@dataclass(frozen=True)
class Task:
    """One thing the phase compiles (or loads): what it is, the call that does it, and
    what a second process needs to do the same (the simulator job, or the name of the
    call in this module); ``cost``: its compile time relative to the others."""

    label: str
    run: Callable[[], None]
    job: KernelJob | None = None
    call: str | None = None
    cost: float = 1.0


# Relative compile times on a cold cache (benchmarks/README.md, "One compile step"): a
# specialization in blocks of eight, in one lane, the analysis, identification.
COST_LANES, COST_ONE_LANE, COST_ANALYSIS, COST_IDENTIFICATION = 10.0, 6.0, 25.0, 3.0


def compile_analysis() -> None:
    """The exact delay analysis, the margins and Ms once on a small predictor loop:
    every analysis kernel, with the signatures the analysis calls them with."""
    from deadtime.analysis.delay_stability import delay_coverage, stability_interval
    from deadtime.analysis.margins import margins
    from deadtime.analysis.sensitivity import max_sensitivity
    from deadtime.plant.model import Plant
    from deadtime.structures import make_structure

    plant = Plant((1.0,), (2.0, 3.0, 1.0), 1.0)
    structure = make_structure("msp-pipd")
    gains = {"Kp1": 0.5, "Ki": 0.1, "Kd": 0.2, "Kp2": 0.1, "Kc1": 0.1, "Kc2": 0.1}
    stability_interval(plant, structure, gains)
    delay_coverage(plant, structure, structure.gains_from_mapping(gains), 0.8, 1.2)
    margins(plant, structure, gains, points=201)
    max_sensitivity(plant, structure, structure.gains_from_mapping(gains))


def compile_identification() -> None:
    """Identification's forced and free responses (every trial model runs them)."""
    from deadtime.simulate.forced import forced_response_tf, free_responses

    den = np.array([1.0, 3.0, 2.0])
    forced_response_tf(np.array([1.0]), den, 0.35, np.ones(20), 0.1)
    free_responses(den, 0.1, 20)


def plan(loops: Iterable[Loop] = (), single: Iterable[Loop] = (), *, analysis: bool = False,
         identification: bool = False) -> list[Task]:
    """The tasks of a phase: the simulator specializations of the loops and of the
    loops ``single`` (``kernel_jobs``; one task each), then the analysis kernels and
    identification's, if asked."""
    tasks = [Task(f"simulator: plant order {job.plant.order}, {job.structure.key}, "
                  f"{job.lanes} lane{'s' if job.lanes > 1 else ''}",
                  partial(compile_job, job), job=job,
                  cost=COST_LANES if job.lanes > 1 else COST_ONE_LANE)
             for job in kernel_jobs(loops, single)]
    if analysis:
        tasks.append(Task("exact delay analysis, margins, Ms", compile_analysis,
                          call="compile_analysis", cost=COST_ANALYSIS))
    if identification:
        tasks.append(Task("identification", compile_identification,
                          call="compile_identification", cost=COST_IDENTIFICATION))
    return tasks


def split(tasks: list[Task]) -> tuple[list[Task], list[Task]]:
    """(here, beside): what this process compiles and what a second one may meanwhile.
    Each simulator dispatcher (blocks of eight, one lane) stays in one process, so its
    cache index has one writer; the loop-independent kernels (analysis, identification)
    share none with the simulator's. The one-lane specializations go beside with them
    when that makes the longer of the two shorter."""
    lanes = [t for t in tasks if t.job is not None and t.job.lanes > 1]
    one = [t for t in tasks if t.job is not None and t.job.lanes == 1]
    other = [t for t in tasks if t.job is None]

    def cost(group: list[Task]) -> float:
        return sum(t.cost for t in group)

    if max(cost(lanes), cost(other) + cost(one)) < max(cost(lanes) + cost(one), cost(other)):
        return lanes, other + one
    return lanes + one, other


def _start_beside(tasks: list[Task]) -> subprocess.Popen[bytes] | None:
    """A process compiling ``tasks`` (``split``'s second list) into the cache while this
    one compiles the rest. The small matrix kernels the simulator's set-up calls were
    compiled or loaded by ``plan``'s probes, before this starts. None on one core, or
    when it cannot start (this process does the work)."""
    if (os.cpu_count() or 1) < 2 or not tasks:
        return None
    work = [("job", t.job) if t.job is not None else ("call", t.call) for t in tasks]
    try:
        child = subprocess.Popen(
            [sys.executable, "-c", "import pickle, sys; from deadtime import precompile as p; "
             "[p.compile_job(w) if k == 'job' else getattr(p, w)() "
             "for k, w in pickle.load(sys.stdin.buffer)]"],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    except OSError:
        return None
    assert child.stdin is not None
    try:
        child.stdin.write(pickle.dumps(work))
        child.stdin.close()
    except (OSError, pickle.PicklingError):  # it does nothing; this process does it all
        child.kill()
        child.wait()
        return None
    return child


# A phase that loads everything from the cache takes well under this; one that
# compiles, seconds per kernel: the bar shows only then.
QUIET_SECONDS = 1.0


def compile_phase(loops: Iterable[Loop] = (), single: Iterable[Loop] = (), *,
                  analysis: bool = False, identification: bool = False,
                  progress: bool | None = None) -> int:
    """Compile (or load) what ``plan`` lists, here and now; return how many tasks ran.

    ``progress``: show the bar (None: when stderr is a terminal). It appears only
    once the phase has taken ``QUIET_SECONDS``, i.e. when something compiles.
    """
    start = time.perf_counter()
    tasks = plan(loops, single, analysis=analysis, identification=identification)
    # planning builds a short simulator per loop, which loads (or, on a cold cache,
    # compiles) the small matrix kernels: slow planning means a cold cache, and then the
    # rest compiles beside (on a warm one, loading here is quicker than a process)
    cold = time.perf_counter() - start > QUIET_SECONDS
    here, later = split(tasks) if cold else (tasks, [])
    beside = _start_beside(later) if here else None
    if beside is None:
        here, later = tasks, []
    show = sys.stderr.isatty() if progress is None else progress
    try:
        with tqdm(total=len(tasks), desc="compiling kernels (once per machine)",
                  unit="kernel", disable=not show or not tasks, delay=QUIET_SECONDS,
                  dynamic_ncols=True, leave=False) as bar:
            for task in here:
                bar.set_postfix_str(task.label, refresh=False)
                task.run()
                bar.update(1)
            if beside is not None:
                beside.wait()
            for task in later:  # loaded from what the second process saved
                bar.set_postfix_str(task.label, refresh=False)
                task.run()
                bar.update(1)
    finally:
        if beside is not None and beside.poll() is None:  # interrupted: stop it too
            beside.kill()
            beside.wait()
    return len(tasks)


__all__ = ["KernelJob", "Task", "compile_analysis", "compile_identification", "compile_job",
           "compile_phase", "kernel_jobs", "plan", "split"]
