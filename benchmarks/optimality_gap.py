"""How far the benchmark's optimal controllers are from the best that can be found.

For every plant × structure × Ms of a benchmark run (its ``results.json``), a much
harder search on the same plant, model, experiment and Ms bound: DE and PSO with
``--factor`` times one seed's global budget each (one run each, population 50), then
the local
stage (``deadtime.tuning.local``) from their results and from ``--starts`` random
controllers of the box that meet the bound. Prints, per entry, the benchmark's load
IAE over the best found (1 = the benchmark found the best), and how many entries
are within 1 %.

    python -P benchmarks/optimality_gap.py --results B/results.json [--batch default]
        [--ms 1.4,1.6,2.0] [--factor 10] [--starts 20] [--workers 2]
        [--plants LABEL,...] [--save BEST.json]

``--plants``: only these plants of the batch; ``--save``: the best found per entry
(its gains and the starts it came from) as JSON.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from concurrent.futures import ProcessPoolExecutor


def _random_starts(case, cell, count: int, seed: int):
    """Up to ``count`` random gain sets of the cell's box (uniform in the local stage's
    asinh coordinates) that meet its constraints, from 40·count draws."""
    import numpy as np

    from deadtime.tuning.local import SCALE
    from deadtime.tuning.tune import tuning_cost

    structure = cell.structure
    cost = tuning_cost(case.plant.plant, structure, cell.scenario, cell.objective)
    box = np.asarray(structure.bounds, dtype=float)
    scale = SCALE * (box[:, 1] - box[:, 0])
    lo, hi = np.arcsinh(box[:, 0] / scale), np.arcsinh(box[:, 1] / scale)
    rng = np.random.default_rng(seed)
    x = scale * np.sinh(rng.uniform(lo, hi, size=(40 * count, box.shape[0])))
    ok = cost.feasible(x)
    chosen = x[ok][:count]
    return [dict(zip(structure.gain_names, map(float, structure.expand(row[None, :])[0]),
                     strict=True)) for row in chosen], int(ok.sum())


def plant_gap(job):
    """The best load IAE found per (structure, Ms) on one plant, and how."""
    from dataclasses import replace

    from deadtime.benchmark.certify import certify_cells

    case, cells, starts = job
    out = {}
    widened = []
    for k, cell in enumerate(cells):
        extra, feasible = _random_starts(case, cell, starts, 1000 + k)
        widened.append(replace(cell, seeds=cell.seeds + tuple(extra)))
        out[(cell.label, cell.objective_label)] = {"feasible_draws": feasible,
                                                   "random_starts": len(extra)}
    for cell, certified in zip(widened, certify_cells(case.plant.plant, widened),
                               strict=True):
        row = out[(cell.label, cell.objective_label)]
        row["best"] = certified.fun if certified is not None else math.inf
        if certified is not None:
            row["gains"], row["starts"] = dict(certified.gains), list(certified.starts[:3])
        row["certified"] = bool(certified and certified.certificate.certified)
    return case.plant.label, out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", required=True)
    parser.add_argument("--batch", default="default")
    parser.add_argument("--ms", default="1.4,1.6,2.0")
    parser.add_argument("--factor", type=int, default=10)
    parser.add_argument("--starts", type=int, default=20)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--plants", default="", help="comma-separated plant labels")
    parser.add_argument("--save", default="", help="the best found per entry, as JSON")
    args = parser.parse_args()

    from deadtime.benchmark.batches import load_batch
    from deadtime.benchmark.optimal import OptimalSettings, optimal_campaigns
    from deadtime.benchmark.run import certification_cells, prepare
    from deadtime.campaign import run_campaigns

    levels = tuple(float(v) for v in args.ms.split(","))
    data = json.loads(open(args.results).read())
    bench = data["settings"]["optimal"]
    budget = bench["pop_size"] * bench["iterations"] * args.factor
    start = time.perf_counter()
    cases = prepare(load_batch(args.batch))
    if args.plants:
        wanted = set(args.plants.split(","))
        cases = [c for c in cases if c.plant.label in wanted]
    structures = tuple(data["settings"]["structures"])
    found: dict[tuple[str, str, str], list] = {}
    cells_of = {}
    for optimizer in ("de", "pso"):
        pop = 50
        settings = OptimalSettings(optimizer=optimizer, pop_size=pop,
                                   iterations=max(1, budget // pop - 1), seeds=1)
        campaigns = [[c for c in optimal_campaigns(case.plant, case.model, case.experiments,
                                                   levels, structures, settings)
                      if not c.name.endswith("-free")] for case in cases]
        flat = [c for per in campaigns for c in per]
        executions = list(run_campaigns(flat, args.workers, progress=True))
        i = 0
        for case, per in zip(cases, campaigns, strict=True):
            records = [e.records for e in executions[i:i + len(per)]]
            i += len(per)
            for cell in certification_cells(per, records):
                key = (case.plant.label, cell.label, cell.objective_label)
                found.setdefault(key, []).extend(cell.seeds)
                cells_of[key] = cell
    print(f"DE and PSO at {budget} evaluations each: {time.perf_counter() - start:.0f} s")
    from dataclasses import replace

    jobs = []
    for case in cases:
        cells = [replace(cells_of[k], seeds=tuple(v)) for k, v in found.items()
                 if k[0] == case.plant.label]
        jobs.append((case, cells, args.starts))
    with ProcessPoolExecutor(args.workers) as pool:
        results = dict(pool.map(plant_gap, jobs))
    print(f"with the local stage from them and {args.starts} random feasible starts: "
          f"{time.perf_counter() - start:.0f} s\n")
    if args.save:
        with open(args.save, "w") as f:
            json.dump([{"plant": plant, "structure": label, "objective": objective, **row}
                       for plant, rows_of in results.items()
                       for (label, objective), row in rows_of.items()], f, indent=1)
    entries = {(e["plant"], e["method"], e["ms_target"]): e for e in data["entries"]
               if e["kind"] == "optimal"}
    rows, within, total, worst = [], 0, 0, (0.0, "")
    for (plant, label, objective), _ in found.items():
        target = float(objective.removeprefix("ms-"))
        entry = entries.get((plant, label, target))
        best = results[plant][(label, objective)]["best"]
        mine = entry["criteria"]["load_iae"] if entry and entry["criteria"] else math.inf
        if not entry or not entry["criteria"] or not entry["criteria"]["settles"]:
            mine = math.inf
        ratio = mine / best if math.isfinite(best) else math.nan
        rows.append((plant, label, target, mine, best, ratio))
        if math.isfinite(best):
            total += 1
            within += bool(ratio <= 1.01)
            if ratio > worst[0]:
                worst = (ratio, f"{label} on {plant} at Ms ≤ {target:g}")
    print(f"{'plant':<16} {'structure':<10} {'Ms':>4} {'benchmark':>11} {'best found':>11} "
          f"{'ratio':>7}")
    for plant, label, target, mine, best, ratio in sorted(rows, key=lambda r: -r[5]
                                                          if math.isfinite(r[5]) else 0):
        print(f"{plant:<16} {label:<10} {target:>4g} {mine:>11.5g} {best:>11.5g} "
              f"{ratio:>7.4f}")
    print(f"\n{within} of {total} entries within 1 % of the best found; the largest ratio "
          f"{worst[0]:.4f} ({worst[1]}); {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
