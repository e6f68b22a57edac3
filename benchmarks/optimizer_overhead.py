"""Optimizer overhead per evaluation, with a trivial cost (so only the algorithm is timed).

Target (issue 3): ≤ 20 µs per evaluation for HBO and FPA at the paper's 25 × 30
on 4 dimensions. When a Python with mealpy is given (mealpy pins an old numpy,
so keep it in its own virtual environment), its OriginalHBO and OriginalFPA are
timed in the same run on the same problem:

    python benchmarks/optimizer_overhead.py [--mealpy-python /path/to/venv/bin/python]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import time

import numpy as np

MEALPY_SNIPPET = """
import json, time, numpy as np
from mealpy import FloatVar, HBO, FPA
def trivial(x):
    return float(x[0])
out = {}
for name, make in (("HBO", lambda: HBO.OriginalHBO(epoch=30, pop_size=25)),
                   ("FPA", lambda: FPA.OriginalFPA(epoch=30, pop_size=25))):
    times = []
    for seed in range(REPEATS):
        problem = {"obj_func": trivial, "bounds": FloatVar(lb=[-5.0] * 4, ub=[5.0] * 4),
                   "minmax": "min", "log_to": None}
        model = make()
        start = time.perf_counter()
        model.solve(problem, seed=seed)
        elapsed = time.perf_counter() - start
        times.append(elapsed / model.nfe_counter if hasattr(model, "nfe_counter")
                     else elapsed / (25 * 31))
    out[name] = sorted(times)[len(times) // 2]
print(json.dumps(out))
"""


QUALITY_SNIPPET = """
import json, numpy as np
from mealpy import FloatVar, HBO
shift = np.array([1.3, -0.7, 2.1, -1.9])
def sphere(x):
    return float(np.sum((x - shift) ** 2))
def rosenbrock(x):
    z = x - shift + 1.0
    return float(np.sum(100.0 * (z[1:] - z[:-1] ** 2) ** 2 + (1.0 - z[:-1]) ** 2))
out = {}
for name, f in (("sphere", sphere), ("rosenbrock", rosenbrock)):
    best = []
    for seed in range(30):
        problem = {"obj_func": f, "bounds": FloatVar(lb=[-5.0] * 4, ub=[5.0] * 4),
                   "minmax": "min", "log_to": None}
        best.append(HBO.OriginalHBO(epoch=30, pop_size=25).solve(problem, seed=seed)
                    .target.fitness)
    out[name] = float(np.mean(best))
print(json.dumps(out))
"""

SHIFT = np.array([1.3, -0.7, 2.1, -1.9])


def quality_ours() -> dict[str, float]:
    from deadtime.optimize import HBO, minimize

    def sphere(x: np.ndarray) -> np.ndarray:
        return np.sum((x - SHIFT) ** 2, axis=1)

    def rosenbrock(x: np.ndarray) -> np.ndarray:
        z = x - SHIFT + 1.0
        return np.sum(100.0 * (z[:, 1:] - z[:, :-1] ** 2) ** 2 + (1.0 - z[:, :-1]) ** 2, axis=1)

    bounds = [(-5.0, 5.0)] * 4
    return {name: float(np.mean([minimize(f, HBO(), bounds=bounds, max_iter=30, seed=s).fun
                                 for s in range(30)]))
            for name, f in (("sphere", sphere), ("rosenbrock", rosenbrock))}


def trivial(x: np.ndarray) -> np.ndarray:
    return x[:, 0].copy()


def ours(repeats: int) -> dict[str, float]:
    from deadtime.optimize import DE, FPA, HBO, PSO, RandomSearch, minimize

    bounds = [(-5.0, 5.0)] * 4
    out = {}
    for label, opt in (("HBO", HBO()), ("HBO paper", HBO(preset="paper")), ("FPA", FPA()),
                       ("FPA paper", FPA(preset="paper")), ("PSO", PSO()), ("DE", DE()),
                       ("RandomSearch", RandomSearch())):
        minimize(trivial, opt, bounds=bounds, max_iter=2, seed=0)  # load compiled helpers
        per_eval = []
        for seed in range(repeats):
            start = time.perf_counter()
            res = minimize(trivial, opt, bounds=bounds, max_iter=30, seed=seed)
            per_eval.append((time.perf_counter() - start) / res.nfev)
        out[label] = statistics.median(per_eval)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument("--mealpy-python", default=None,
                        help="a Python interpreter that has mealpy installed")
    args = parser.parse_args()

    mine = ours(args.repeats)
    theirs: dict[str, float] = {}
    if args.mealpy_python:
        code = MEALPY_SNIPPET.replace("REPEATS", str(args.repeats))
        result = subprocess.run([args.mealpy_python, "-c", code], capture_output=True,
                                text=True, check=True)
        theirs = json.loads(result.stdout.strip().splitlines()[-1])

    print("optimizer overhead per evaluation (trivial cost, 4-D, 25 x 30, median of "
          f"{args.repeats} runs)")
    for label, value in mine.items():
        line = f"  deadtime {label:<13} {value * 1e6:7.1f} us"
        base = label.split()[0]
        if label in ("HBO", "FPA"):
            line += f"   target <= 20 us -> {'OK' if value <= 20e-6 else 'MISSED'}"
            if base in theirs:
                line += (f"   mealpy Original{base}: {theirs[base] * 1e6:.1f} us"
                         f" (ratio {theirs[base] / value:.1f}x)")
        print(line)
    if not args.mealpy_python:
        print("  (mealpy not timed: pass --mealpy-python to compare)")
        return
    result = subprocess.run([args.mealpy_python, "-c", QUALITY_SNIPPET], capture_output=True,
                            text=True, check=True)
    their_quality = json.loads(result.stdout.strip().splitlines()[-1])
    my_quality = quality_ours()
    print("mean best cost, shifted 4-D problems, 25 x 30, 30 seeds")
    for name, value in my_quality.items():
        print(f"  {name:<10} deadtime HBO {value:10.4g}   mealpy OriginalHBO "
              f"{their_quality[name]:10.4g}")


if __name__ == "__main__":
    main()
