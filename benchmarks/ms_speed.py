"""Ms of one Ms-constrained tuning population: milliseconds per call.

Ms of 25 random MSP + PI-PD candidates on G2 (``Sensitivity.peak``: the grid of ~6 600
frequencies and the zoom), best and median of 30 calls after one warm-up. Run it with
another tree's ``src`` first on PYTHONPATH to compare two versions on one machine:

    python -P benchmarks/ms_speed.py
    PYTHONPATH=OTHER/src python -P benchmarks/ms_speed.py
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from deadtime import G2, make_structure
from deadtime.analysis.sensitivity import Sensitivity


def main() -> None:
    structure = make_structure("msp-pipd")
    lower, upper = np.array(structure.bounds).T
    x = lower + (upper - lower) * np.random.default_rng(0).random((25, lower.size))
    sensitivity = Sensitivity(G2, structure)
    sensitivity.peak(x)
    times = []
    for _ in range(30):
        start = time.perf_counter()
        sensitivity.peak(x)
        times.append(1e3 * (time.perf_counter() - start))
    print(f"Ms of 25 candidates: best {min(times):.2f} ms, "
          f"median {statistics.median(times):.2f} ms")


if __name__ == "__main__":
    main()
