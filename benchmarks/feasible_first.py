"""Ms-constrained tuning never ends without a controller within the bound.

Runs ``tune`` (what ``deadtime tune --ms-max`` runs) at Ms <= 1.4 and 1.6 with every
optimizer (seeds 0-4, the default 25 x 30) on G1-G3 for pipd, pid, sp-pipd and
msp-pipd, checks each result's Ms independently, and prints how many ended within
the bound and how many needed the second search from a feasible start.

    python -P benchmarks/feasible_first.py [--workers 2]
"""

from __future__ import annotations

import argparse
import itertools
import time
from concurrent.futures import ProcessPoolExecutor

BOUNDS = (1.4, 1.6)
OPTIMIZERS = ("hbo", "fpa", "pso", "de", "random")
PLANTS = ("G1", "G2", "G3")
STRUCTURES = ("pipd", "pid", "sp-pipd", "msp-pipd")
SEEDS = range(5)


def one(case: tuple[float, str, str, str, int]) -> tuple[tuple[float, str, str, str, int],
                                                          str, float]:
    from deadtime import DeadtimeError, Objective, get_plant, make_structure, tune
    from deadtime.analysis.sensitivity import max_sensitivity
    from deadtime.optimize import make_optimizer

    bound, optimizer, plant_name, key, seed = case
    plant, structure = get_plant(plant_name), make_structure(key)
    try:
        result = tune(plant, structure, make_optimizer(optimizer), max_iter=30, seed=seed,
                      objective=Objective.paper(10.0, 1.0, ms_max=bound))
    except DeadtimeError as exc:
        return case, f"none: {exc}", float("nan")
    ms = float(max_sensitivity(plant, structure,
                               structure.gains_from_mapping(result.gains)).ms[0])
    again = "run again" in result.optimization.message
    return case, ("restarted" if again else "found"), ms


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    cases = list(itertools.product(BOUNDS, OPTIMIZERS, PLANTS, STRUCTURES, SEEDS))
    start = time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        outcomes = list(pool.map(one, cases, chunksize=4))
    within = [o for o in outcomes if o[2] <= o[0][0] + 1e-9]
    restarted = [o for o in outcomes if o[1] == "restarted"]
    failed = [o for o in outcomes if o[1].startswith("none") or not o[2] <= o[0][0] + 1e-9]
    print(f"{len(outcomes)} tunings in {time.perf_counter() - start:.0f} s: {len(within)} "
          f"within the bound, {len(restarted)} of them after a second search from the "
          f"feasible start, {len(failed)} without a controller within the bound")
    for bound in BOUNDS:
        for name in OPTIMIZERS:
            rows = [o for o in outcomes if o[0][0] == bound and o[0][1] == name]
            print(f"  Ms <= {bound}: {name:6s} {sum(o in within for o in rows):3d} / "
                  f"{len(rows)} within, {sum(o in restarted for o in rows)} restarted")
    for case, what, ms in failed:
        print("  FAILED", case, what, ms)


if __name__ == "__main__":
    main()
