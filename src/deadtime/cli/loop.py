"""Commands on one loop: ``simulate``, ``tune``, ``margins``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from deadtime.cli.options import (
    UsageError,
    add_loop_options,
    add_scenario_options,
    parse_assignments,
    parse_bounds,
    parse_robust,
    parse_weights,
    prepare_out_dir,
    scenario_from,
    structure_from,
)
from deadtime.errors import DeadtimeError


def register(sub: Any) -> None:
    from deadtime.optimize import optimizer_names
    from deadtime.structures import STRUCTURE_NAMES

    sim = sub.add_parser("simulate", help="simulate one controller and print its costs",
                         description="Simulate a control structure on a plant with exact "
                                     "dead time; write t,r,y,u as CSV and/or print the costs.")
    add_loop_options(sim, STRUCTURE_NAMES)
    sim.add_argument("--gains", required=True, metavar="K=V,...",
                     help="every gain of the structure, e.g. Kp1=6.8,Ki=0.54,Kd=19.4,Kp2=1.2")
    sim.add_argument("--weights", default="1,1", metavar="W1,W2",
                     help="F = W1·IAE + W2·∫|u| (1,1)")
    add_scenario_options(sim)
    sim.add_argument("--out", default=None, metavar="FILE.csv", help="write t,r,y,u here")
    sim.add_argument("--json", action="store_true", help="print one JSON object of every cost")
    sim.set_defaults(handler=simulate)

    tun = sub.add_parser("tune", help="tune a controller with an optimizer",
                         description="Tune the gains of a structure on a plant; write gains, "
                                     "cost, convergence history and figures under --out.")
    add_loop_options(tun, STRUCTURE_NAMES)
    tun.add_argument("--optimizer", required=True, choices=optimizer_names())
    tun.add_argument("--preset", choices=("paper",), default=None,
                     help="the seed paper's variant of HBO or FPA")
    tun.add_argument("--pop", type=int, default=25, help="population size (25)")
    tun.add_argument("--iterations", type=int, default=None, help="iterations (30)")
    tun.add_argument("--budget", type=int, default=None, help="evaluations, instead of "
                     "--iterations")
    tun.add_argument("--seed", type=int, default=0, help="random seed (0)")
    tun.add_argument("--fix", default=None, metavar="K=V,...", help="gains held fixed")
    tun.add_argument("--bounds", default=None, metavar="K=LOW:HIGH,...",
                     help="search bounds replacing the defaults")
    tun.add_argument("--weights", default="1,1", metavar="W1,W2",
                     help="F = W1·IAE + W2·∫|u| (1,1)")
    tun.add_argument("--robust", default=None, metavar="delays=-20%,...,20%[;profile=...]",
                     help="tune over true plant delays θ(1+δ) (and delay profiles), the model "
                          "keeping θ")
    tun.add_argument("--delay-range", default=None, metavar="LO:HI",
                     help="tune for true plant delays in this range, e.g. -20%%:+20%% (of θ) "
                          "or 4:6 (s): only controllers provably stable over all of it "
                          "count, and F is the worst case over a grid of it")
    tun.add_argument("--delay-grid", type=int, default=5, metavar="N",
                     help="delays of --delay-range simulated for F (5, ends included)")
    tun.add_argument("--delay-profile", action="append", default=None, metavar="KIND:K=V,...",
                     help="a time-varying delay also in F with --delay-range (repeatable); "
                          "delays may be %% of θ, e.g. sine:mean=100%%,amplitude=10%%,period=30")
    tun.add_argument("--aggregate", choices=("max", "mean"), default="max",
                     help="worst case or mean over the delay range or --robust set (max)")
    add_scenario_options(tun)
    tun.add_argument("--out", required=True, metavar="DIR")
    tun.add_argument("--force", action="store_true", help="write into a non-empty --out")
    tun.set_defaults(handler=tune)

    mar = sub.add_parser("margins", help="gain, phase and delay margins and Ms (exact delay)",
                         description="Margins of the loop broken at the plant input, from the "
                                     "exact frequency response (no Padé); prints one JSON "
                                     "object.")
    add_loop_options(mar, STRUCTURE_NAMES)
    mar.add_argument("--gains", required=True, metavar="K=V,...",
                     help="every gain of the structure")
    mar.set_defaults(handler=margins)


def simulate(args: argparse.Namespace) -> int:
    from deadtime.campaign.keys import scenario_content
    from deadtime.cost import Metrics, Objective
    from deadtime.files import json_text
    from deadtime.plant import get_plant
    from deadtime.simulate import Response, Simulator

    plant = get_plant(args.plant)
    structure = structure_from(args, plant)
    scenario = scenario_from(args)
    gains = parse_assignments(args.gains, "--gains")
    w1, w2 = parse_weights(args.weights)
    objective = Objective.paper(w1, w2)
    sim = Simulator(plant, structure, scenario)
    g = sim.gains_array(gains)
    out = sim.run(g, trace=True)
    response = Response.from_kernel(sim, g, out)
    metrics = Metrics.from_kernel(out, sim)
    cost = float(objective.combine(metrics, scenario)[0])
    if args.out is not None:
        from deadtime.files import write_text_atomic

        if Path(args.out).is_dir():
            raise UsageError(f"--out {args.out} is a folder; give a file name such as run.csv")
        write_text_atomic(Path(args.out), response.to_csv(0))
    summary: dict[str, Any] = {
        "plant": str(plant),
        "structure": structure.key,
        "gains": dict(zip(structure.gain_names, map(float, g[0]), strict=True)),
        "derivative": structure.derivative,
        "scenario": scenario_content(scenario),
        "weights": {"w1": w1, "w2": w2},
        "F": cost,
        **metrics.at(0).to_dict(),
    }
    if args.json:
        print(json_text(summary, indent=2))
    else:
        state = f"DIVERGED at t = {metrics.diverged_at[0]:.2f} s" \
            if metrics.diverged[0] else "stable"
        print(f"{structure.describe()} on {plant}: {state}")
        print(f"  F = {cost:.6g}   IAE = {metrics.iae[0]:.6g}   ∫|u| = {metrics.iau[0]:.6g}   "
              f"overshoot = {metrics.overshoot[0]:.3g} %")
        if args.out is not None:
            print(f"  trajectory written to {args.out}")
    return 0


def tune(args: argparse.Namespace) -> int:
    from deadtime.cost.delay_range import delay_cases
    from deadtime.optimize import make_optimizer
    from deadtime.plant import get_plant
    from deadtime.report.tune import run_cases, write_tune_outputs
    from deadtime.tuning import tune

    out = Path(args.out)
    prepare_out_dir(out, args.force)
    plant = get_plant(args.plant)
    fixed = parse_assignments(args.fix, "--fix") if args.fix else {}
    bounds = parse_bounds(args.bounds) if args.bounds else {}
    structure = structure_from(args, plant, fixed=fixed, bounds=bounds)
    scenario = scenario_from(args)
    w1, w2 = parse_weights(args.weights)
    from deadtime.cost import Objective

    options: dict[str, Any] = {"pop_size": args.pop}
    if args.preset:
        options["preset"] = args.preset
    optimizer = make_optimizer(args.optimizer, **options)
    if args.budget is not None and args.iterations is not None:
        raise UsageError("give --iterations or --budget, not both")
    iterations = args.iterations if args.budget is None and args.iterations is not None else (
        30 if args.budget is None else None)
    from tqdm import tqdm

    total = iterations if iterations is not None else optimizer.iterations_for(args.budget)
    bar = tqdm(total=total, desc="iterations", disable=not sys.stderr.isatty(),
               dynamic_ncols=True)

    def progress(info: Any) -> None:
        bar.n = info.nit
        bar.set_postfix(F=f"{info.fun:.5g}")
        bar.refresh()

    deltas, profiles = parse_robust(args.robust) if args.robust else (None, ())
    robustness = _delay_robustness(args, plant)
    if robustness is not None and args.robust:
        raise UsageError("give --delay-range or --robust, not both")
    try:
        result = tune(plant, structure, optimizer, scenario=scenario,
                      objective=Objective.paper(w1, w2, robustness), max_iter=iterations,
                      budget=args.budget, seed=args.seed, callback=progress,
                      robust_deltas=deltas, robust_profiles=profiles,
                      aggregate=args.aggregate)
    finally:
        bar.close()
    from deadtime.analysis import loop_robustness

    robust = loop_robustness(plant, structure, result.gains)
    weights = {"iae": w1, "iau": w2}
    runs = run_cases(result, scenario, weights,
                     delay_cases(plant, scenario, robustness, deltas or (), profiles))
    paths = write_tune_outputs(result, scenario, out, seed=args.seed, robustness=robust,
                               delay_range=robustness, weights=weights, runs=runs,
                               aggregate=args.aggregate)
    gains = ", ".join(f"{k} = {v:.5g}" for k, v in result.gains.items())
    print(f"{structure.describe()} on {plant}, {optimizer.name}: F = {result.fun:.6g}"
          + _tuned_over(robustness, args))
    if len(runs) > 1:
        print("  " + "; ".join(f"{r.note()} at {r.label}" for r in runs))
    print(f"  gains: {gains}")
    print(f"  robustness: {robust.summary()}")
    print(f"  {result.optimization.message}")
    print(f"  written: {', '.join(str(p) for p in paths)}")
    for text in robust.warnings(_asked_delays(plant, scenario, robustness, deltas, profiles)):
        print(f"deadtime: warning: {text}", file=sys.stderr)
    return 0


def _tuned_over(robustness: Any, args: argparse.Namespace) -> str:
    """What F is of, beside it, for a tuning over delays ("" for a nominal one)."""
    what = "worst case" if args.aggregate == "max" else "mean"
    if robustness is not None:
        return f" ({what} over {robustness.describe()})"
    return f" ({what} over the --robust set)" if args.robust else ""


def _delay_robustness(args: argparse.Namespace, plant: Any) -> Any:
    """--delay-range LO:HI [--delay-profile ...] [--delay-grid N] → a DelayRobustness."""
    from deadtime.cost.delay_range import DelayRobustness

    if args.delay_range is None:
        if args.delay_profile:
            raise UsageError("--delay-profile needs --delay-range (or use --robust)")
        return None
    try:
        robustness = DelayRobustness.parse(args.delay_range, grid=args.delay_grid,
                                           profiles=tuple(args.delay_profile or ()),
                                           aggregate=args.aggregate)
        low, _ = robustness.bounds(plant.delay)
    except DeadtimeError as exc:
        raise UsageError(f"--delay-range: {exc}") from None
    if low <= 0.0:
        raise UsageError(f"--delay-range {args.delay_range} reaches a delay <= 0 for the "
                         f"plant's θ = {plant.delay:g} s")
    return robustness


def _asked_delays(plant: Any, scenario: Any, robustness: Any, deltas: Any,
                  profiles: Any) -> tuple[float, float] | None:
    """The true delays the user asked the controller to cope with, if any (seconds)."""
    import numpy as np

    theta = plant.delay
    spans: list[float] = []
    if robustness is not None:
        spans += list(robustness.bounds(theta))
        profiles = robustness.delay_profiles(theta)
    spans += [theta * (1.0 + d) for d in (deltas or ())]
    t = np.arange(0.0, scenario.t_final + scenario.dt / 2, scenario.dt)
    for p in (*profiles, *(() if scenario.plant_delay is None else (scenario.plant_delay,))):
        values = p.values(t)
        spans += [float(values.min()), float(values.max())]
    return (min(spans), max(spans)) if spans else None


def margins(args: argparse.Namespace) -> int:
    from deadtime.analysis import loop_robustness
    from deadtime.files import json_text
    from deadtime.plant import get_plant

    plant = get_plant(args.plant)
    structure = structure_from(args, plant)
    gains = parse_assignments(args.gains, "--gains")
    structure.gains_from_mapping(gains)  # names what is missing or unknown
    result = loop_robustness(plant, structure, gains)
    print(json_text({"plant": str(plant), "structure": structure.key,
                     "derivative": structure.derivative, "gains": gains,
                     **result.to_dict(), "summary": result.summary()}, indent=2))
    return 0
