"""Kernel speed: the paper's MSP+PI-PD on G2, t_sim = 100 s, dt = 0.01 s, batch of 25.

Prints the median per-candidate evaluation time, ns per candidate per simulated
step, and the wall time of a fresh process that imports deadtime and runs its
first evaluation, both with an empty compile cache (first compile) and with the
cache filled. Targets (issue 2): ≤ 0.5 ms per candidate; first compile + run ≤ 20 s.

    python benchmarks/simulate_speed.py [--repeats 30]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

FRESH = """
import time
t0 = time.perf_counter()
import numpy as np
from deadtime import G2, BatchCost, ModifiedSmithPredictor
cost = BatchCost(G2, ModifiedSmithPredictor(fixed={"Kc1": 0.5, "Kc2": 0.0}))
cost(np.array([[6.8, 0.54, 19.4, 1.2]] * 25))
print(time.perf_counter() - t0)
"""


def fresh_process_seconds(cache_dir: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", FRESH], env=env, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    args = parser.parse_args()

    from deadtime import G2, BatchCost, ModifiedSmithPredictor, Scenario

    scenario = Scenario()
    cost = BatchCost(G2, ModifiedSmithPredictor(fixed={"Kc1": 0.5, "Kc2": 0.0}), scenario)
    rng = np.random.default_rng(0)
    low, high = np.array(cost.bounds).T
    batch = low + (high - low) * rng.random((25, cost.dim))
    batch[0] = [6.8, 0.54, 19.4, 1.2]
    cost(batch)  # compile / load from cache
    times = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        cost(batch)
        times.append(time.perf_counter() - start)
    per_candidate = statistics.median(times) / len(batch)
    steps = scenario.steps + 1
    print("MSP+PI-PD on G2, t_sim = 100 s, dt = 0.01 s, batch of 25")
    print(f"  per-candidate evaluation : {per_candidate * 1e3:.3f} ms (median of {args.repeats})"
          f"  target <= 0.5 ms  -> {'OK' if per_candidate <= 5e-4 else 'MISSED'}")
    print(f"  per candidate per step   : {per_candidate / steps * 1e9:.1f} ns")

    with tempfile.TemporaryDirectory() as cache:
        cold = fresh_process_seconds(cache)
        warm = fresh_process_seconds(cache)
    print(f"  fresh process, empty compile cache : {cold:.2f} s  target <= 20 s -> "
          f"{'OK' if cold <= 20 else 'MISSED'}")
    print(f"  fresh process, warm compile cache  : {warm:.2f} s")


if __name__ == "__main__":
    main()
