"""Robust tuning with a guarantee: does it hold, what does it cost, how long does it take.

MSP + PI-PD on G1, G2, G3 tuned by HBO with the paper's budget (25 × 30), F =
10·IAE + ∫|u|, once nominally and once with ``--delay-range -20%:+20%`` (the
worst case over five delays of the range, only controllers exactly stable over
all of it), on the same seeds. Printed per plant:

* whether every robust controller's exact stability interval covers the range;
* F on a fine grid of 41 delays in the range (not the tuning grid): finite and
  within 2× the controller's nominal F at every point?
* the price of robustness: median nominal F, robust against nominal tuning;
* time-varying delays within the range: a sine θ0(1 + 0.2·sin(2πt/P)) with
  P = 30 s and P = 10 s, and a random walk θ0·[0.8, 1.2] moving 0.05·θ0 every
  second: bounded (no divergence) and the largest error after the set-point
  transient;
* the time of a robust run against a nominal one (same budget, this process).

    python benchmarks/robust_tuning.py [--seeds 10] [--json]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from deadtime import G1, G2, G3, HBO, Objective, Scenario, make_structure, simulate, tune
from deadtime.analysis import stability_interval
from deadtime.cost import BatchCost
from deadtime.cost.delay_range import DelayRobustness
from deadtime.delay import ConstantDelay, RandomWalkDelay, SineDelay

RANGE = DelayRobustness(-0.2, 0.2)


def varying_checks(plant, structure, gains) -> dict[str, float]:
    """Max |e| after the set-point transient (t in [20, 50) s) under each profile; inf if
    the loop diverged."""
    theta = plant.delay
    profiles = {
        "sine_P30": SineDelay(mean=theta, amplitude=0.2 * theta, period=30.0),
        "sine_P10": SineDelay(mean=theta, amplitude=0.2 * theta, period=10.0),
        "walk": RandomWalkDelay(start=theta, step=0.05 * theta, low=0.8 * theta,
                                high=1.2 * theta, interval=1.0, seed=1),
    }
    model = replace(structure, model_plant=plant)
    out = {}
    for name, profile in profiles.items():
        r = simulate(plant, model, gains, Scenario(plant_delay=profile))
        window = (r.t >= 20.0) & (r.t < 50.0)
        out[name] = np.inf if r.diverged[0] else float(np.abs(r.e[0, window]).max())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--json", action="store_true", help="also print one JSON line")
    args = parser.parse_args()
    structure = make_structure("msp-pipd")
    nominal_objective = Objective.paper(10.0, 1.0)
    robust_objective = Objective.paper(10.0, 1.0, RANGE)
    tune(G2, structure, HBO(pop_size=5), max_iter=1, seed=0,
         objective=nominal_objective)  # compile outside the timings
    summary = {}
    for name, plant in (("G1", G1), ("G2", G2), ("G3", G3)):
        low, high = RANGE.bounds(plant.delay)
        fine = np.linspace(low, high, 41)
        rows = []
        t_nominal = t_robust = 0.0
        for seed in range(args.seeds):
            start = time.perf_counter()
            nominal = tune(plant, structure, HBO(), max_iter=30, seed=seed,
                           objective=nominal_objective)
            t_nominal += time.perf_counter() - start
            start = time.perf_counter()
            robust = tune(plant, structure, HBO(), max_iter=30, seed=seed,
                          objective=robust_objective)
            t_robust += time.perf_counter() - start
            iv = stability_interval(plant, structure, robust.gains)
            free = structure.free_from_mapping(robust.gains)
            at_nominal = float(BatchCost(plant, structure, Scenario(),
                                         nominal_objective)(free)[0])
            on_grid = np.array([BatchCost(plant, structure, Scenario(
                plant_delay=ConstantDelay(float(d))), nominal_objective)(free)[0]
                for d in fine])
            rows.append({"seed": seed, "nominal_tuned_F": nominal.fun,
                         "robust_F_at_nominal": at_nominal, "robust_worst_F": robust.fun,
                         "covers": iv.covers(low, high), "lo": iv.lo, "hi": iv.hi,
                         "grid_max_ratio": float(on_grid.max() / at_nominal),
                         "grid_finite": bool(np.isfinite(on_grid).all()),
                         **varying_checks(plant, structure, robust.gains)})
        price = (np.median([r["robust_F_at_nominal"] for r in rows])
                 / np.median([r["nominal_tuned_F"] for r in rows]) - 1.0)
        summary[name] = {
            "seeds": args.seeds, "all_cover": all(r["covers"] for r in rows),
            "min_lo_pct": 100 * min(r["lo"] / plant.delay - 1 for r in rows),
            "min_hi_pct": 100 * min(r["hi"] / plant.delay - 1 for r in rows),
            "worst_grid_ratio": max(r["grid_max_ratio"] for r in rows),
            "all_grid_finite": all(r["grid_finite"] for r in rows),
            "median_nominal_tuned_F": float(np.median([r["nominal_tuned_F"] for r in rows])),
            "median_robust_F_at_nominal": float(np.median([r["robust_F_at_nominal"]
                                                           for r in rows])),
            "median_price_pct": 100 * price,
            "max_error_sine_P30": max(r["sine_P30"] for r in rows),
            "max_error_sine_P10": max(r["sine_P10"] for r in rows),
            "max_error_walk": max(r["walk"] for r in rows),
            "robust_over_nominal_time": t_robust / t_nominal,
            "robust_run_s": t_robust / args.seeds, "nominal_run_s": t_nominal / args.seeds,
        }
        s = summary[name]
        print(f"{name} (θ0 = {plant.delay:g} s, range [{low:g}, {high:g}] s, {args.seeds} seeds)")
        print(f"  every robust interval covers the range: {s['all_cover']} (narrowest: "
              f"{s['min_lo_pct']:+.0f} % / {s['min_hi_pct']:+.0f} %)")
        print(f"  41-point grid: all finite {s['all_grid_finite']}, worst F / nominal F "
              f"{s['worst_grid_ratio']:.3f} (target ≤ 2)")
        print(f"  median nominal F: nominal tuning {s['median_nominal_tuned_F']:.2f}, robust "
              f"{s['median_robust_F_at_nominal']:.2f} → price {s['median_price_pct']:+.1f} %")
        print(f"  varying delay, max |e| after the transient: sine P = 30 s "
              f"{s['max_error_sine_P30']:.3g}, P = 10 s {s['max_error_sine_P10']:.3g}, "
              f"walk {s['max_error_walk']:.3g} (inf = diverged)")
        print(f"  time per run: robust {s['robust_run_s']:.2f} s, nominal "
              f"{s['nominal_run_s']:.2f} s → {s['robust_over_nominal_time']:.1f}x")
    if args.json:
        print(json.dumps(summary))


if __name__ == "__main__":
    main()
