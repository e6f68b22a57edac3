"""Warm kernel speed of two source trees, measured in interleaved pairs.

    python -P benchmarks/kernel_ab.py BEFORE/src AFTER/src [--pairs 3] [--json]

For each tree in turn (before, after, before, after, …; kernels compiled first, so
warm), a fresh process runs ``benchmarks/run.py``'s kernel sections on it: the
per-candidate cost of MSP + PI-PD on G2 (batch 25, ns per candidate-step), HBO and
FPA in lockstep (8 seeds, ns per candidate-step) and the PI-PD on G2 in one block of
eight (the structure without a predictor). Prints each tree's best over its
processes and the ratio after/before: a change that must not slow the kernel keeps
every ratio within 1.05. Both trees must give the same numbers of evaluations.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent

# Runs in the measured tree (PYTHONPATH), with this directory's run.py and peer.py.
PROBE = r"""
import json, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import run
from deadtime import G2, BatchCost, Scenario, make_structure

def pipd_block():
    cost = BatchCost(G2, make_structure("pipd"), Scenario())
    low, high = np.array(cost.bounds).T
    batch = low + (high - low) * np.random.default_rng(0).random((8, len(low)))
    cost(batch)
    best = min(run.timings(lambda: cost(batch), 20))
    return best / 8 / (Scenario().steps + 1) * 1e9

peer = run.section_peer(True)
lock = run.section_lockstep()
out = {"msp_pipd_ns_per_step": peer["ns_per_step"], "pipd_block_ns_per_step": pipd_block()}
for name, row in lock.items():
    out[f"lockstep {name} ns_per_step"] = row["lockstep_ns_per_step"]
    out[f"lockstep {name} nfev"] = row["nfev"]
print(json.dumps(out))
"""


def measure(src: str) -> dict[str, float]:
    env = os.environ | {"PYTHONPATH": src, "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "-P", "-c", PROBE, str(HERE)], env=env,
                          check=True, capture_output=True, text=True)
    return dict(json.loads(done.stdout.strip().splitlines()[-1]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before")
    parser.add_argument("after")
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    for src in (args.before, args.after):  # compile (or load) everything first
        measure(src)
    rows: dict[str, list[dict[str, float]]] = {"before": [], "after": []}
    for _ in range(args.pairs):
        rows["before"].append(measure(args.before))
        rows["after"].append(measure(args.after))
    best = {side: {key: min(r[key] for r in runs) for key in runs[0]}
            for side, runs in rows.items()}
    print(f"warm kernel speed, best of {args.pairs} processes each, interleaved")
    for key in best["before"]:
        a, b = best["before"][key], best["after"][key]
        if key.endswith("nfev"):
            print(f"  {key:<36} {a:>10.0f} {b:>10.0f}  {'same' if a == b else 'DIFFER'}")
        else:
            print(f"  {key:<36} {a:>10.2f} {b:>10.2f}  after/before {b / a:.3f}")
    if args.json:
        print(json.dumps(best))


if __name__ == "__main__":
    main()
