"""Did the compiler vectorize the kernel? LLVM's loop-vectorizer remarks for one specialization.

    python benchmarks/vectorize_report.py [--order 3] [--lanes 8] [--all]

Compiles the kernel for MSP + PI-PD on a plant of the given order (in a child
process with an empty compile cache, so that LLVM really runs) with
``-pass-remarks*=loop-vectorize`` and prints how many loops were vectorized and
why the others were not. With 8 lanes the lane loop shows as "vectorized loop
(vectorization width: 4, interleaved count: 1)" (two 4-wide passes; the other
vectorized loop is one of the set-up loops); when it is missing, the step costs
2-5x more (see README.md, "Profile"). LLVM's remarks carry no source positions
for numba code, so the report counts reasons.
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import tempfile

CHILD = """
import sys
import llvmlite.binding as llvm
for kind in ("", "-missed", "-analysis"):
    llvm.set_option("", f"-pass-remarks{kind}=loop-vectorize")
import numpy as np
from deadtime import BatchCost, Plant, Scenario, make_structure
order, lanes = int(sys.argv[1]), int(sys.argv[2])
plant = Plant((1.0,), tuple(np.poly([-1.0] * order)), 5.0)
cost = BatchCost(plant, make_structure("msp-pipd"), Scenario(t_final=0.1))
print("=== compiling", file=sys.stderr, flush=True)
cost(np.tile([[0.3, 0.05, 0.2, 0.0, 0.5, 0.1]], (lanes, 1)))
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--order", type=int, default=3)
    parser.add_argument("--lanes", type=int, default=8, help="1 or 8 (the kernel's widths)")
    parser.add_argument("--all", action="store_true", help="print every remark line too")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        proc = subprocess.run([sys.executable, "-c", CHILD, str(args.order), str(args.lanes)],
                              env=env, capture_output=True, text=True, check=True)
    # Only what was compiled after the marker: the kernel, not numpy helpers at import.
    text = proc.stderr.split("=== compiling", 1)[-1]
    remarks = [line.split("remark: <unknown>:0:0: ", 1)[1]
               for line in text.splitlines() if "remark:" in line]
    counts = collections.Counter(remarks)
    vectorized = sum(n for r, n in counts.items() if r.startswith("vectorized loop"))
    print(f"MSP + PI-PD, plant order {args.order}, {args.lanes} lanes: "
          f"{vectorized} loops vectorized, {len(remarks)} remarks")
    for remark, n in counts.most_common():
        print(f"  {n:4d}  {remark}")
    if args.all:
        print(text)


if __name__ == "__main__":
    main()
