"""``deadtime compile``: fill numba's disk cache ahead of the work (a CI image, a
cluster's workers), with the kernels the built-in studies and batches need."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any


def register(sub: Any) -> None:
    p = sub.add_parser(
        "compile", help="compile the kernels ahead, once per machine",
        description="Compile (or find already compiled) every kernel that deadtime "
                    "reproduce, deadtime benchmark on the default batch and deadtime tune "
                    "on the paper's plants need, into numba's disk cache (beside the "
                    "package, or NUMBA_CACHE_DIR); later commands load them. Every command "
                    "compiles what it lacks itself before its work starts: this only does "
                    "it ahead, e.g. when building a CI image or on each of a cluster's "
                    "machines.")
    p.add_argument("--all", action="store_true",
                   help="also every other built-in benchmark batch (amigo, fopdt, paper; "
                        "each plant's model is identified first: minutes)")
    p.set_defaults(handler=cmd_compile)


def cmd_compile(args: argparse.Namespace) -> int:
    from deadtime.benchmark.batches import BATCHES
    from deadtime.benchmark.run import benchmark_loops
    from deadtime.plant import PAPER_PLANTS
    from deadtime.precompile import compile_phase, kernel_jobs
    from deadtime.structures import make_structure
    from deadtime.study import paper_study
    from deadtime.study.run import study_loops

    start = time.perf_counter()
    names = list(BATCHES) if args.all else ["default"]
    print(f"deadtime compile: the kernels of reproduce, tune on {', '.join(PAPER_PLANTS)} and "
          f"the benchmark's {', '.join(names)} batch{'es' if len(names) > 1 else ''}",
          file=sys.stderr)
    loops = [(plant, make_structure(s)) for plant in PAPER_PLANTS.values()
             for s in ("pid", "pipd", "sp-pi", "sp-pipd", "msp-pipd", "fsp-pi")]
    tuned, single = study_loops(paper_study())
    loops += tuned
    for name in names:
        tuned, more = benchmark_loops(BATCHES[name]())
        loops += tuned
        single += more
    specializations = len(kernel_jobs(loops, single))
    tasks = compile_phase(loops, single, analysis=True, identification=True, progress=True)
    print(f"{specializations} simulator specializations and {tasks - specializations} "
          f"groups of other kernels compiled or loaded in {time.perf_counter() - start:.1f} s")
    return 0
