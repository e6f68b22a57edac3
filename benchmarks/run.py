"""deadtime's performance, side by side with the peer a Python user would write.

    python benchmarks/run.py [--quick] [--json]     (sections 1–8)
    python benchmarks/run.py --cold | --scale [--json]

1. per-candidate cost of MSP + PI-PD on G2 (t_sim = 100 s, dt = 0.01, batch 25)
   for deadtime and for python-control + Padé(10) (``benchmarks/peer.py``), the
   ratio, and the peer's error in F against deadtime's exact-delay value;
2. ns per candidate per simulated step, against an estimate of the flops per step;
3. scaling in horizon, delay, batch size and plant order (skipped with --quick);
4. paper-budget tuning runs (HBO, FPA 25 × 30): wall time and share outside the kernel;
6. sequential optimizers in lockstep: HBO and FPA (paper preset), 8 seeds as one
   ``minimize_many``, ns per candidate-step (every evaluation counted at its full
   10 001 steps) against the same runs one at a time;
7. early abandoning, per optimizer (5 seeds in lockstep): the share of
   candidate-steps not simulated, the time with and without it, and whether every
   result is the same;
8. robust tuning (MSP + PI-PD on G2, delay range ±20 %: 5 delays and one sine
   profile, exact stability pre-check) against nominal tuning, HBO and PSO, 5
   seeds in lockstep: the time ratio and where the robust run's time goes;
9. (``--cold``, alone) the first run on a machine: ``import deadtime``, ``tune``,
   ``reproduce`` and ``benchmark`` in fresh processes with an empty compile cache, and
   again with the cache they filled;
10. (``--scale``, alone) the benchmark's default batch on process:2 and dask:local,
   runs per second, and the share of an Ms-constrained run its checks take;
5. ``deadtime reproduce`` wall times on this machine's cores: the default (5 seeds)
   with and without the robust objective and trade-off, and ``--seeds 30`` with the
   paper and tracking objectives only (skipped with --quick; several minutes).

Targets (issue 8): ≥ 300× the peer; ≤ 20 ns per candidate-step; flat in θ (10 %);
outside-kernel share ≤ 15 %. Issue 14: lockstep ≤ 15 ns per candidate-step;
robust ≤ 2× nominal; default reproduce ≤ 45 s; --seeds 30 (paper and tracking)
≤ 150 s. All numbers come from this one run on this machine.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

GAINS = (6.8, 0.54, 19.4, 1.2, 0.5, 0.1)
MILD_GAINS = (0.3, 0.05, 0.2, 0.0, 0.5, 0.1)


def timings(fn, repeats: int) -> list[float]:  # type: ignore[no-untyped-def]
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return times


def median_time(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    return statistics.median(timings(fn, repeats))


def best_time(fn, repeats: int) -> float:  # type: ignore[no-untyped-def]
    """The fastest of several timings: on a shared host, the least disturbed one."""
    fn()
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def flops_per_step(nx: int, nm: int) -> int:
    """Multiply-adds counted as 2 flops: outputs, law, three state updates."""
    outputs = 2 * (2 * nx) + 2 * (3 * nm)  # y, dy/dt; ym, ymd, model derivative
    law = 30  # law, limits, integrator, cost sums
    updates = 2 * (nx * nx + 2 * nx) + 2 * (2 * nm * nm + 3 * nm)
    return outputs + law + updates


def section_peer(quick: bool) -> dict[str, float]:
    from deadtime import G2, BatchCost, Scenario, make_structure
    from peer import peer_cost

    structure = make_structure("msp-pipd", derivative="filtered")
    cost = BatchCost(G2, structure, Scenario())
    rng = np.random.default_rng(0)
    low, high = np.array(structure.bounds).T
    batch = low + (high - low) * rng.random((25, len(low)))
    batch[0] = GAINS
    # Least-disturbed timings on both sides (this host is shared and its speed
    # drifts by 2x within minutes); the medians are reported too.
    ours_times = timings(lambda: cost(batch), 10 if quick else 30)
    peer_times = timings(lambda: peer_cost(GAINS), 3 if quick else 10)
    ours, peer = min(ours_times) / 25, min(peer_times)
    f_ours = float(cost(np.array([GAINS]))[0])
    f_peer = peer_cost(GAINS)
    steps = Scenario().steps + 1
    nx = G2.order
    return {"per_eval_ms": ours * 1e3, "peer_per_eval_ms": peer * 1e3,
            "median_per_eval_ms": statistics.median(ours_times) / 25 * 1e3,
            "median_peer_per_eval_ms": statistics.median(peer_times) * 1e3,
            "ratio_vs_peer": peer / ours, "ns_per_step": ours / steps * 1e9,
            "flops_per_step": flops_per_step(nx, nx),
            "gflops": flops_per_step(nx, nx) / (ours / steps) / 1e9,
            "F_deadtime": f_ours, "F_peer": f_peer,
            "peer_rel_error_F": abs(f_peer - f_ours) / abs(f_ours)}


def section_scaling() -> dict[str, list[tuple[float, float]]]:
    from deadtime import BatchCost, Plant, Scenario, make_structure

    structure = make_structure("msp-pipd")
    base = np.tile(np.array(GAINS)[None, :], (32, 1))
    out: dict[str, list[tuple[float, float]]] = {}
    g2 = Plant((1.0,), (1.0, 3.0, 3.0, 1.0), 5.0)
    rows = []
    for steps in (10**3, 10**4, 10**5, 10**6):
        sc = Scenario(t_final=steps * 0.01, dt=0.01, disturbance_time=steps * 0.005)
        cost = BatchCost(g2, structure, sc)
        per = best_time(lambda cost=cost: cost(base), 7)
        rows.append((steps, per / (32 * (steps + 1)) * 1e9))
    out["ns_per_step_vs_steps"] = rows
    rows = []
    for theta in (0.1, 1.0, 10.0, 100.0):
        cost = BatchCost(g2.with_delay(theta), structure, Scenario(t_final=300.0,
                                                                    disturbance_time=150.0))
        rows.append((theta, best_time(lambda cost=cost: cost(base), 7) / (32 * 30001) * 1e9))
    out["ns_per_step_vs_delay"] = rows
    rows = []
    cost = BatchCost(g2, structure, Scenario())
    for n in (1, 10, 100, 1000, 10000):
        x = np.tile(np.array(GAINS)[None, :], (n, 1))
        rows.append((n, best_time(lambda x=x: cost(x), 7 if n < 1000 else 3) / (n * 10001) * 1e9))
    out["ns_per_step_vs_batch"] = rows
    rows = []
    # Mild gains, so that every order runs all its steps (the paper's G2 gains
    # diverge within seconds on the slower high-order plants and would time less).
    mild = np.tile(np.array(MILD_GAINS)[None, :], (32, 1))
    for order in range(1, 9):
        plant = Plant((1.0,), tuple(np.poly([-1.0] * order)), 5.0)
        cost = BatchCost(plant, structure, Scenario())
        if cost.metrics(mild[:1]).diverged[0]:
            raise RuntimeError(f"order {order}: the mild gains diverge; the timing would be short")
        rows.append((order, best_time(lambda cost=cost: cost(mild), 7) / (32 * 10001) * 1e9))
    out["ns_per_step_vs_order"] = rows
    return out


def section_tuning() -> dict[str, dict[str, float]]:
    """Paper-budget runs; the kernel's own time is clocked around every call of it."""
    from deadtime import G2, BatchCost, Objective, Scenario, make_structure
    from deadtime.optimize import FPA, HBO, minimize
    from deadtime.simulate import simulator

    structure = make_structure("msp-pipd")
    kernel = simulator.run_batch
    inside = [0.0]

    def clocked(*args):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        kernel(*args)
        inside[0] += time.perf_counter() - start

    out = {}
    simulator.run_batch = clocked  # type: ignore[assignment]
    try:
        for opt in (HBO(), FPA(preset="paper")):
            cost = BatchCost(G2, structure, objective=Objective.paper(10.0, 1.0))
            minimize(cost, opt, bounds=structure.bounds, max_iter=2, seed=0)  # warm up
            best = None
            for _ in range(3):  # the least disturbed of three runs
                inside[0] = 0.0
                start = time.perf_counter()
                res = minimize(cost, opt, bounds=structure.bounds, max_iter=30, seed=1)
                wall = time.perf_counter() - start
                row = {"wall_s": wall, "nfev": res.nfev, "kernel_s": inside[0],
                       "outside_kernel_share": 1.0 - inside[0] / wall}
                if best is None or wall < best["wall_s"]:
                    best = row
            # the Python around the kernel per evaluation: the same run on a 3-step loop
            tiny = BatchCost(G2, structure, Scenario(t_final=0.02, dt=0.01),
                             Objective.paper(10.0, 1.0))
            minimize(tiny, opt, bounds=structure.bounds, max_iter=2, seed=0)
            per_eval = min(_timed_run(tiny, opt, structure) for _ in range(3))
            best["python_us_per_eval"] = per_eval * 1e6
            out[opt.name + (" paper" if opt.preset else "")] = best
    finally:
        simulator.run_batch = kernel  # type: ignore[assignment]
    return out


def _timed_run(cost, opt, structure) -> float:  # type: ignore[no-untyped-def]
    """Seconds per evaluation of one paper-budget run."""
    from deadtime.optimize import minimize

    start = time.perf_counter()
    res = minimize(cost, opt, bounds=structure.bounds, max_iter=30, seed=1)
    return (time.perf_counter() - start) / res.nfev


def _lockstep_cost():  # type: ignore[no-untyped-def]
    from deadtime import G2, BatchCost, Objective, Scenario, make_structure

    return BatchCost(G2, make_structure("msp-pipd"), Scenario(), Objective.paper(10.0, 1.0))


def section_lockstep() -> dict[str, dict[str, float]]:
    """8 seeds of HBO / FPA in lockstep against the same runs alone (best of 3 each)."""
    from deadtime.optimize import FPA, HBO, minimize, minimize_many

    cost = _lockstep_cost()
    seeds = [np.random.SeedSequence(1, spawn_key=(k,)) for k in range(8)]
    steps = cost.scenario.steps + 1
    out = {}
    for opt in (HBO(), FPA(preset="paper")):
        minimize_many(cost, [opt] * 8, bounds=cost.bounds, seeds=seeds, max_iter=2)
        together = best_time(lambda opt=opt: minimize_many(
            cost, [opt] * 8, bounds=cost.bounds, seeds=seeds, max_iter=30), 3)
        runs = minimize_many(cost, [opt] * 8, bounds=cost.bounds, seeds=seeds, max_iter=30)
        alone = best_time(lambda opt=opt: [minimize(cost, opt, bounds=cost.bounds, seed=s,
                                                    max_iter=30) for s in seeds], 3)
        alone_runs = [minimize(cost, opt, bounds=cost.bounds, seed=s, max_iter=30)
                      for s in seeds]
        nfev = sum(r.nfev for r in runs)
        out[opt.name + (" paper" if getattr(opt, "preset", None) else "")] = {
            "lockstep_s": together, "alone_s": alone, "nfev": nfev,
            "lockstep_ns_per_step": together / (nfev * steps) * 1e9,
            "alone_ns_per_step": alone / (nfev * steps) * 1e9,
            "identical": all(a.fun == b.fun and np.array_equal(a.x, b.x) and a.nfev == b.nfev
                             for a, b in zip(runs, alone_runs, strict=True))}
    return out


def section_abandoning() -> dict[str, dict[str, float]]:
    """Every optimizer, 5 seeds in lockstep, with and without early abandoning."""
    from deadtime.optimize import DE, FPA, HBO, PSO, RandomSearch, minimize_many

    cost = _lockstep_cost()
    seeds = [np.random.SeedSequence(1, spawn_key=(k,)) for k in range(5)]
    out = {}
    for opt in (HBO(), FPA(preset="paper"), PSO(), DE(), RandomSearch()):
        def run(abandon: bool, opt=opt):  # type: ignore[no-untyped-def]
            return minimize_many(cost, [opt] * 5, bounds=cost.bounds, seeds=seeds,
                                 max_iter=30, early_abandoning=abandon)
        run(True)
        cost.log.__init__()  # type: ignore[misc]
        with_it = run(True)
        saved = cost.log.saved
        without = run(False)
        out[opt.name + (" paper" if getattr(opt, "preset", None) else "")] = {
            "steps_saved": saved,
            "with_s": best_time(lambda: run(True), 3),
            "without_s": best_time(lambda: run(False), 3),
            "identical": all(a.fun == b.fun and np.array_equal(a.x, b.x) and a.nfev == b.nfev
                             and np.array_equal(a.history.best, b.history.best)
                             for a, b in zip(with_it, without, strict=True))}
    return out


def section_robust() -> dict[str, dict[str, float]]:
    """Robust against nominal tuning on the same seeds (best of 5), the robust run's
    time in the exact coverage check and in the kernel, and the candidate-steps each
    simulates (a floor for the time ratio at equal speed per step)."""
    from deadtime import G2, Objective, Scenario, make_structure
    from deadtime.analysis import delay_stability
    from deadtime.cost import joint
    from deadtime.cost.delay_range import DelayRobustness
    from deadtime.optimize import HBO, PSO, minimize_many
    from deadtime.simulate import simulator
    from deadtime.tuning.tune import tuning_cost

    structure = make_structure("msp-pipd")
    delays = DelayRobustness(-0.2, 0.2, profiles=("sine:mean=100%,amplitude=10%,period=30",))
    objectives = {"nominal": Objective.paper(10.0, 1.0),
                  "robust": Objective.paper(10.0, 1.0, delays)}
    seeds = [np.random.SeedSequence(1, spawn_key=(k,)) for k in range(5)]
    clock = {"coverage": 0.0, "kernel": 0.0, "steps": 0.0}
    coverage, kernel = delay_stability.delay_coverage, simulator.run_batch

    def timed(name, fn):  # type: ignore[no-untyped-def]
        def wrapper(*args, **kwargs):  # type: ignore[no-untyped-def]
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                clock[name] += time.perf_counter() - start
                if name == "kernel":  # candidate-steps run: to divergence or abandoning
                    law, _, _, options, _, outputs = args[:6]  # batch.run_batch's
                    div, stop = outputs.div_step, outputs.stop_step
                    ends = np.full(law.shape[0], options.steps + 1)
                    ends = np.where(stop >= 0, np.minimum(ends, stop + 1), ends)
                    clock["steps"] += float(np.where(div >= 0, np.minimum(ends, div + 1),
                                                     ends).sum())
        return wrapper

    out = {}
    joint.delay_coverage = timed("coverage", coverage)  # type: ignore[assignment]
    simulator.run_batch = timed("kernel", kernel)  # type: ignore[assignment]
    try:
        for opt in (HBO(), PSO()):
            row: dict[str, float] = {}
            for name, objective in objectives.items():
                def run(objective=objective, opt=opt):  # type: ignore[no-untyped-def]
                    cost = tuning_cost(G2, structure, Scenario(), objective)
                    return minimize_many(cost, [opt] * 5, bounds=structure.bounds,
                                         seeds=seeds, max_iter=30)
                run()
                best = None
                for _ in range(5):
                    clock.update(coverage=0.0, kernel=0.0, steps=0.0)
                    start = time.perf_counter()
                    run()
                    wall = time.perf_counter() - start
                    if best is None or wall < best[0]:
                        best = (wall, clock["coverage"], clock["kernel"])
                row[f"{name}_s"] = best[0]
                row[f"{name}_candidate_steps"] = clock["steps"]
                if name == "robust":
                    row["robust_coverage_share"] = best[1] / best[0]
                    row["robust_kernel_share"] = best[2] / best[0]
            row["ratio"] = row["robust_s"] / row["nominal_s"]
            row["steps_ratio"] = row["robust_candidate_steps"] / row["nominal_candidate_steps"]
            out[opt.name] = row
    finally:
        joint.delay_coverage = coverage  # type: ignore[assignment]
        simulator.run_batch = kernel  # type: ignore[assignment]
    return out


def _reproduce(folder: Path, *extra: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "deadtime.cli", "reproduce", "--out",
                    str(folder / f"r{len(list(folder.iterdir()))}"), *extra],
                   check=True, capture_output=True)
    return time.perf_counter() - start


def _spec_without_robust(folder: Path, seeds: int) -> Path:
    """The study as issue 14 found it: the paper and tracking objectives, no trade-off."""
    from deadtime.campaign.toml import dump_campaign
    from deadtime.study.paper import paper_study_mapping

    mapping = paper_study_mapping(seeds)
    campaign = mapping["campaign"]
    campaign["objectives"].pop("robust")
    campaign["report"]["tradeoff_widths"] = []
    path = folder / f"nominal-{seeds}.toml"
    path.write_text(dump_campaign(mapping))
    return path


def section_reproduce() -> dict[str, float]:
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        _reproduce(folder)  # warm: compile caches
        return {
            "default_s": _reproduce(folder),
            "default_without_robust_s": _reproduce(
                folder, "--config", str(_spec_without_robust(folder, 5))),
            "seeds30_without_robust_s": _reproduce(
                folder, "--config", str(_spec_without_robust(folder, 30))),
        }


def _fresh(cmd: list[str], cache: Path) -> float:
    """Wall time of ``cmd`` in a fresh process whose numba cache is ``cache``; then,
    untimed, until any compiler it left behind is done (trees before the compile
    phase started ``python -m deadtime.warm`` beside ``tune``; it would share the cores
    with the next command)."""
    start = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True,
                   env=os.environ | {"NUMBA_CACHE_DIR": str(cache)})
    seconds = time.perf_counter() - start
    deadline = time.monotonic() + 300.0
    while time.monotonic() < deadline and subprocess.run(
            ["pgrep", "-f", "deadtime.warm"], capture_output=True).returncode == 0:
        time.sleep(0.2)
    return seconds


def section_cold(benchmark: bool = True) -> dict[str, float]:
    """9. The first run on a machine: each command in a fresh process with an empty
    cache directory, then again with the cache it filled (warm): ``import deadtime``,
    ``tune``, the default ``reproduce`` and (``benchmark``) the default benchmark. The
    tree measured is the one ``python -m deadtime`` imports (``PYTHONPATH``)."""
    cli = [sys.executable, "-m", "deadtime.cli"]
    out: dict[str, float] = {}
    with tempfile.TemporaryDirectory() as name:
        folder = Path(name)
        out["import_s"] = _fresh([sys.executable, "-c", "import deadtime"], folder / "c0")
        commands = {
            "tune": [*cli, "tune", "--plant", "G2", "--structure", "msp-pipd", "--optimizer",
                     "hbo", "--force", "--out", str(folder / "t")],
            "reproduce": [*cli, "reproduce", "--force", "--out", str(folder / "r")],
        }
        if benchmark:
            commands["benchmark"] = [*cli, "benchmark", "--force", "--out", str(folder / "b")]
        for key, command in commands.items():
            cache = folder / f"{key}-cache"
            out[f"{key}_cold_s"] = _fresh(command, cache)
            out[f"{key}_warm_s"] = _fresh(command, cache)
    return out


def _timed(owner: object, name: str, spent: list[float]):  # type: ignore[no-untyped-def]
    """Wrap ``owner.name`` so that its calls add their wall time to ``spent[0]``."""
    inner = getattr(owner, name)

    def timed(*args, **kwargs):  # type: ignore[no-untyped-def]
        start = time.perf_counter()
        try:
            return inner(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - start

    setattr(owner, name, timed)
    return inner


def _check_overhead() -> dict[str, float]:
    """Where an Ms-constrained tuning run of the benchmark spends its time: one lockstep
    group of the default batch's first delayed plant (MSP + PI-PD, every Ms bound,
    both seeds), this process alone; and the criteria measured of each controller."""
    from deadtime.analysis import sensitivity
    from deadtime.benchmark.batches import representative
    from deadtime.benchmark.criteria import measure
    from deadtime.benchmark.optimal import PAPER_STRUCTURE, OptimalSettings, optimal_campaigns
    from deadtime.benchmark.run import prepare
    from deadtime.campaign.executor import lockstep_groups, run_group
    from deadtime.cost import joint

    case = next(c for c in prepare(representative()) if c.plant.plant.delay > 0)
    campaign = optimal_campaigns(case.plant, case.model, case.experiments, (1.4, 1.6, 2.0),
                                 (PAPER_STRUCTURE,), OptimalSettings())[0]
    group = lockstep_groups(campaign.runs())[0]
    run_group(group)  # compiled and loaded
    ms_time, coverage_time = [0.0], [0.0]
    peak = _timed(sensitivity.Sensitivity, "peak", ms_time)
    coverage = _timed(joint, "delay_coverage", coverage_time)  # every check goes through it
    try:
        start = time.perf_counter()
        records = run_group(group)
        wall = time.perf_counter() - start
    finally:
        sensitivity.Sensitivity.peak = peak  # type: ignore[method-assign]
        joint.delay_coverage = coverage
    done = [r for r in records if r.status == "done"]
    start = time.perf_counter()
    for r in done:
        measure(case.plant.plant, group[0].structure, r.gains, case.experiments)
    per_controller = (time.perf_counter() - start) / max(len(done), 1)
    return {"group_runs": float(len(group)), "group_wall_s": wall,
            "ms_share": ms_time[0] / wall, "coverage_share": coverage_time[0] / wall,
            "criteria_s_per_controller": per_controller}


def section_scale() -> dict[str, object]:
    """10. The benchmark's scale: the default batch on process:2 and on a local Dask
    cluster of 2 workers (warm, each from an empty store), runs per second; and the
    share of a tuning run its Ms and delay-stability checks take."""
    from deadtime.benchmark.batches import representative
    from deadtime.benchmark.run import run_benchmark
    from deadtime.campaign import open_executor

    out: dict[str, object] = {}
    for kind in ("process:2", "dask:local"):
        with open_executor(kind) as executor:
            result = run_benchmark("default", representative(), executor=executor)
        out[kind] = {"runs": result.info["runs"], "seconds": result.info["seconds"],
                     "runs_per_second": result.info["runs_per_second"]}
    out["checks"] = _check_overhead()
    return out


def _print_scale(result: dict[str, object]) -> None:
    scale = section_scale()
    result["scale"] = scale
    print("10. the benchmark's scale (default batch, warm)")
    for kind in ("process:2", "dask:local"):
        row = scale[kind]
        assert isinstance(row, dict)
        print(f"  {kind:<10}: {row['runs']} runs in {row['seconds']:.1f} s, "
              f"{row['runs_per_second']:.2f} runs/s")
    checks = scale["checks"]
    assert isinstance(checks, dict)
    print(f"  one Ms-constrained lockstep group ({checks['group_runs']:.0f} runs, MSP + PI-PD): "
          f"{checks['group_wall_s']:.2f} s; Ms {checks['ms_share']:.1%} of it, exact "
          f"stability checks {checks['coverage_share']:.1%}; criteria of one controller "
          f"{1000 * checks['criteria_s_per_controller']:.0f} ms")


def _print_cold(result: dict[str, object], benchmark: bool) -> None:
    cold = section_cold(benchmark)
    result["cold"] = cold
    print("9. a fresh process, an empty compile cache (cold), then the cache it filled (warm)")
    print(f"  import deadtime: {cold['import_s']:.2f} s (target <= 1.5)")
    print(f"  tune G2 msp-pipd hbo: {cold['tune_cold_s']:.1f} s cold (target <= 20), "
          f"{cold['tune_warm_s']:.1f} s warm")
    for key in ("reproduce", "benchmark"):
        if f"{key}_cold_s" in cold:
            ratio = cold[f"{key}_cold_s"] / cold[f"{key}_warm_s"]
            print(f"  {key} (default): {cold[f'{key}_cold_s']:.0f} s cold, "
                  f"{cold[f'{key}_warm_s']:.0f} s warm: {ratio:.2f}x (target <= 1.5)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="items 1, 2 and 4 only")
    parser.add_argument("--json", action="store_true", help="end with one JSON object")
    parser.add_argument("--cold", action="store_true",
                        help="section 9 alone: the first run on a machine (minutes: every "
                             "kernel compiled from nothing)")
    parser.add_argument("--no-benchmark", action="store_true",
                        help="with --cold: leave out the default benchmark (~10 minutes)")
    parser.add_argument("--scale", action="store_true",
                        help="section 10 alone: the benchmark on process:2 and dask:local "
                             "(minutes)")
    args = parser.parse_args()
    result: dict[str, object] = {}
    if args.cold or args.scale:
        if args.cold:
            _print_cold(result, not args.no_benchmark)
        else:
            _print_scale(result)
        if args.json:
            print(json.dumps(result))
        return
    peer = section_peer(args.quick)
    result.update(peer)
    print("1-2. MSP + PI-PD on G2, t_sim = 100 s, dt = 0.01 s, batch of 25 (filtered derivative)")
    print(f"  deadtime            : {peer['per_eval_ms']:.3f} ms per candidate "
          f"(best of the timings; median {peer['median_per_eval_ms']:.3f})")
    print(f"  python-control+Padé : {peer['peer_per_eval_ms']:.1f} ms per candidate "
          f"(median {peer['median_peer_per_eval_ms']:.1f})")
    print(f"  ratio               : {peer['ratio_vs_peer']:.0f}x  (target >= 300x)")
    print(f"  F: deadtime {peer['F_deadtime']:.5f} (exact delay), peer {peer['F_peer']:.5f} "
          f"(Padé 10): relative error {peer['peer_rel_error_F']:.2e}")
    print(f"  {peer['ns_per_step']:.1f} ns per candidate-step (target <= 20) for about "
          f"{peer['flops_per_step']} flops: {peer['gflops']:.1f} GFLOP/s on one core")
    tuning = section_tuning()
    result["tuning"] = tuning
    print("4. paper-budget tuning runs (25 x 30), MSP + PI-PD on G2")
    for name, row in tuning.items():
        print(f"  {name:<10}: {row['wall_s']:.3f} s for {row['nfev']} evaluations "
              f"(best of 3); outside the kernel {row['outside_kernel_share']:.1%} "
              f"(target <= 15 %); Python per evaluation {row['python_us_per_eval']:.0f} us")
    if not args.quick:
        scaling = section_scaling()
        result["scaling"] = scaling
        print("3. scaling (ns per candidate-step, batch of 32 unless stated; best of 7)")
        for key, rows in scaling.items():
            print(f"  {key}: " + ", ".join(f"{x:g} -> {v:.1f}" for x, v in rows))
    lockstep = section_lockstep()
    result["lockstep"] = lockstep
    print("6. 8 seeds in lockstep (minimize_many), paper budget, MSP + PI-PD on G2")
    for name, row in lockstep.items():
        print(f"  {name:<10}: {row['lockstep_ns_per_step']:.1f} ns per candidate-step "
              f"(target <= 15); alone {row['alone_ns_per_step']:.1f}; results identical: "
              f"{row['identical']}")
    abandoning = section_abandoning()
    result["early_abandoning"] = abandoning
    print("7. early abandoning, 5 seeds in lockstep")
    for name, row in abandoning.items():
        print(f"  {name:<10}: {row['steps_saved']:.1%} of candidate-steps saved; "
              f"{row['with_s']:.3f} s with, {row['without_s']:.3f} s without; "
              f"results identical: {row['identical']}")
    robust_rows = section_robust()
    result["robust"] = robust_rows
    print("8. robust (±20 %: 5 delays + 1 sine, exact pre-check) vs nominal tuning, 5 seeds")
    for name, row in robust_rows.items():
        print(f"  {name:<10}: {row['robust_s']:.2f} s vs {row['nominal_s']:.2f} s: "
              f"{row['ratio']:.2f}x (target <= 2); robust run: coverage check "
              f"{row['robust_coverage_share']:.0%}, kernel {row['robust_kernel_share']:.0%}; "
              f"candidate-steps simulated {row['steps_ratio']:.2f}x nominal's")
    if not args.quick:
        times = section_reproduce()
        result["reproduce"] = times
        print("5. deadtime reproduce (warm, every core)")
        print(f"  default (5 seeds, 3 objectives, trade-off): {times['default_s']:.0f} s "
              f"(target <= 45); without the robust objective and trade-off: "
              f"{times['default_without_robust_s']:.0f} s")
        print(f"  --seeds 30, paper and tracking objectives: "
              f"{times['seeds30_without_robust_s']:.0f} s (target <= 90, issue 28)")
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
