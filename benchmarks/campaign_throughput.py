"""Campaign throughput: runs per second on 1 and 2 local workers, and the store's overhead.

A campaign of paper-budget runs (HBO, 25 × 30, MSP + PI-PD on G2) is run into a
fresh store with ``process:1`` and ``process:2``; the same runs are also timed
directly in this process (``run_or_fail``), which gives the per-run overhead of the
executor and the store. Targets (issue 6): scaling efficiency ≥ 80 % from 1 to
2 workers; overhead ≤ 5 % of a paper-budget run.

    python benchmarks/campaign_throughput.py [--runs 16]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

SPEC = """
[campaign]
name = "throughput"
seeds = {runs}
pop_size = 25
iterations = 30
plants = ["G2"]
structures = ["msp-pipd"]
[[campaign.optimizers]]
name = "hbo"
[campaign.objectives.tracking]
w1 = 10.0
w2 = 1.0
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=16)
    parser.add_argument("--repeats", type=int, default=3,
                        help="best of this many timings of each configuration (noisy hosts)")
    args = parser.parse_args()

    import tomllib

    from deadtime.campaign import (
        Store,
        campaign_from_mapping,
        open_executor,
        run_campaign,
        run_or_fail,
    )

    campaign = campaign_from_mapping(tomllib.loads(SPEC.format(runs=args.runs)))
    runs = campaign.runs()
    run_or_fail(runs[0])  # compile / load caches in this process

    def direct_once() -> float:
        start = time.perf_counter()
        for run in runs:
            run_or_fail(run)
        return time.perf_counter() - start

    walls: dict[int, float] = {1: float("inf"), 2: float("inf")}
    direct = float("inf")
    with tempfile.TemporaryDirectory() as folder:
        for attempt in range(args.repeats):
            direct = min(direct, direct_once())
            for workers in (1, 2):
                path = Path(folder) / f"w{workers}_{attempt}.sqlite"
                with open_executor(f"process:{workers}") as ex, Store(path) as store:
                    # warm the workers (import + compile cache) outside the timing
                    list(ex.map(run_or_fail, [runs[0]] * workers))  # type: ignore[union-attr]
                    start = time.perf_counter()
                    done = run_campaign(campaign, ex, store=store, progress=False)
                    walls[workers] = min(walls[workers], time.perf_counter() - start)
                assert done.computed == len(runs) and done.failed == 0
    per_run = direct / len(runs)
    rate1, rate2 = len(runs) / walls[1], len(runs) / walls[2]
    efficiency = rate2 / (2 * rate1)
    overhead = (walls[1] - direct) / direct
    print(f"{len(runs)} paper-budget runs (HBO 25 x 30, MSP + PI-PD on G2), best of "
          f"{args.repeats}")
    print(f"  direct, in process : {per_run:.3f} s per run")
    print(f"  process:1          : {rate1:.2f} runs/s ({walls[1]:.2f} s)")
    print(f"  process:2          : {rate2:.2f} runs/s ({walls[2]:.2f} s)")
    print(f"  scaling efficiency : {efficiency:.1%}  target >= 80 % -> "
          f"{'OK' if efficiency >= 0.8 else 'MISSED'}")
    print(f"  executor + store overhead per run : {overhead:+.1%} of a run "
          f"({(walls[1] - direct) / len(runs) * 1e3:+.1f} ms)  target <= 5 % -> "
          f"{'OK' if overhead <= 0.05 else 'MISSED'}")


if __name__ == "__main__":
    main()
