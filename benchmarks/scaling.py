"""How far the benchmark scales, predicted from one run's recorded task durations.

    python benchmarks/scaling.py STORE.sqlite OUT_DIR [--workers 2,8,32,128]

A benchmark run with ``--store`` leaves every tuning run's ``seconds`` in the store (a
lockstep group's wall time shared out over its runs) and, in ``OUT_DIR/results.json``
(``info.task_seconds``), the wall time of every plant's fit, rules and local stage. This
replays them on N workers as the benchmark submits them (a discrete-event simulation of
a first-in-first-out pool): the fits first, all of them before the campaigns start; then
every tuning group (the runs of one plant, structure and scenario, the unbounded MSP
apart, 16 at most, longest first within a plant); the rules queued behind them once the
first plant's first campaign is in; each plant's local stage queued when its groups are
done. Every task costs its duration plus the per-task overhead measured here (an empty
task's round trip through a 2-process pool). It prints the predicted wall time for each
N, where it stops scaling (the critical path: the fits, then a plant's slowest group and
its local stage), and the main process's share of the CPU the run used; run it on a 2-worker run's
files and compare the N = 2 line with that run's measured time (``info.seconds``).
"""

from __future__ import annotations

import argparse
import heapq
import json
import sqlite3
import time
from collections import defaultdict
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

GROUP = 16  # runs per lockstep group at most (campaign.executor.LOCKSTEP)


def _noop(x: int) -> int:
    return x


def task_overhead(samples: int = 400) -> float:
    """Seconds a task costs beyond its work: an empty task's round trip through a pool
    of 2 processes, both busy (the wall time of ``samples`` of them × 2 / samples)."""
    with ProcessPoolExecutor(2) as pool:
        list(pool.map(_noop, range(20)))  # started
        start = time.perf_counter()
        list(pool.map(_noop, range(samples)))
        return 2.0 * (time.perf_counter() - start) / samples


def tuning_groups(store: Path) -> dict[str, list[float]]:
    """Per plant (its label as the store has it), its lockstep groups' durations, longest
    first."""
    families: dict[tuple[str, str, str, bool], list[float]] = defaultdict(list)
    with sqlite3.connect(store) as db:
        for (text,) in db.execute("SELECT record FROM results"):
            r = json.loads(text)
            key = (r["plant"], r["structure"], r["scenario"], r["objective"] == "free")
            families[key].append(float(r["seconds"]))
    out: dict[str, list[float]] = defaultdict(list)
    for (plant, *_), seconds in families.items():
        out[plant] += [sum(seconds[i:i + GROUP]) for i in range(0, len(seconds), GROUP)]
    return {p: sorted(g, reverse=True) for p, g in out.items()}


def replay(fits: list[float], groups: list[list[float]], rules: list[float],
           optima: list[float], workers: int, overhead: float) -> float:
    """The predicted wall time of the benchmark on ``workers`` (module docstring)."""
    free = [0.0] * workers  # when each worker is next free
    heapq.heapify(free)

    def run(duration: float, ready: float) -> float:
        start = max(heapq.heappop(free), ready)
        end = start + duration + overhead
        heapq.heappush(free, end)
        return end

    models_done = max(run(s, 0.0) for s in fits) if fits else 0.0
    ends = [[run(s, models_done) for s in plant] for plant in groups]  # FIFO: plant order
    first = min(ends[0]) if ends and ends[0] else models_done
    for s in rules:
        run(s, first)
    finish = [max(e) if e else models_done for e in ends]
    return max(run(s, f) for s, f in zip(optima, finish, strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("store", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--workers", default="2,8,32,128")
    args = parser.parse_args()
    info = json.loads((args.out / "results.json").read_text())["info"]
    plants = [p["plant"] for p in json.loads((args.out / "results.json").read_text())["plants"]]
    tasks = info["task_seconds"]
    by_plant = tuning_groups(args.store)
    groups = [by_plant.get(p, []) for p in plants]
    overhead = task_overhead()
    flat = [s for g in groups for s in g]
    work = sum(tasks["models"]) + sum(flat) + sum(tasks["rules"]) + sum(tasks["optima"])
    # with workers to spare: every fit at once, then a plant's groups at once, then its
    # local stage (which waits for its slowest group)
    chain = max(tasks["models"]) + max(max(g, default=0.0) + o for g, o in
                                       zip(groups, tasks["optima"], strict=True))
    longest = max([*tasks["models"], *flat, *tasks["rules"], *tasks["optima"]])
    print(f"{len(flat)} tuning groups, {len(plants)} plants; work {work:.1f} s of tasks; "
          f"per-task overhead {1e3 * overhead:.2f} ms; the longest task {longest:.1f} s; "
          f"the critical path {chain:.1f} s (the slowest fit, then a plant's slowest group and "
          f"its local stage); main process {info['main_cpu_seconds']:.1f} CPU s of a "
          f"{info['seconds']:.1f} s run")
    for n in (int(v) for v in args.workers.split(",")):
        wall = replay(tasks["models"], groups, tasks["rules"], tasks["optima"], n, overhead)
        print(f"  {n:4d} workers: {wall:8.1f} s predicted, {work / wall / n:5.1%} busy"
              + (f" (measured on 2: {info['seconds']:.1f} s, prediction/measured "
                 f"{wall / info['seconds']:.3f})" if n == 2 else ""))


if __name__ == "__main__":
    main()
