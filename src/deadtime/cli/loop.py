"""Commands on one loop: ``simulate``, ``tune``, ``margins``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from deadtime.cli.options import (
    UsageError,
    add_loop_options,
    add_scenario_options,
    finite_float,
    from_spec,
    objective_from,
    parse_assignments,
    parse_bounds,
    parse_robust,
    prepare_out_dir,
    scenario_from,
    structure_from,
)
from deadtime.cost.loop import Loop
from deadtime.cost.objective import Objective
from deadtime.errors import DeadtimeError
from deadtime.optimize import IterationInfo
from deadtime.plant.model import Plant


def register(sub: Any) -> None:
    from deadtime.structures import structure_names

    names = structure_names()  # the registered ones, when the parser is built

    sim = sub.add_parser("simulate", help="simulate one controller and print its costs",
                         description="Simulate a control structure on a plant with exact "
                                     "dead time; write t,r,y,u as CSV and/or print the costs.")
    add_loop_options(sim, names)
    sim.add_argument("--gains", required=True, metavar="K=V,...",
                     help="every gain of the structure, e.g. Kp1=6.8,Ki=0.54,Kd=19.4,Kp2=1.2")
    sim.add_argument("--weights", default="1,1", metavar="W1,W2",
                     help="F = W1·IAE + W2·∫|u| (1,1)")
    add_scenario_options(sim)
    sim.add_argument("--out", default=None, metavar="FILE.csv", help="write t,r,y,u here")
    sim.add_argument("--json", action="store_true", help="print one JSON object of every cost")
    sim.set_defaults(handler=cmd_simulate)

    _add_tune(sub, names)

    mar = sub.add_parser("margins", help="gain, phase and delay margins and Ms (exact delay)",
                         description="Margins of the loop broken at the plant input, from the "
                                     "exact frequency response (no Padé); prints one JSON "
                                     "object.")
    add_loop_options(mar, names)
    mar.add_argument("--gains", required=True, metavar="K=V,...",
                     help="every gain of the structure")
    mar.set_defaults(handler=cmd_margins)


def _add_tune(sub: Any, names: Sequence[str]) -> None:
    from deadtime.optimize import optimizer_names

    tun = sub.add_parser("tune", help="tune a controller with an optimizer",
                         description="Tune the gains of a structure on a plant; write gains, "
                                     "cost, convergence history and figures under --out.")
    add_loop_options(tun, names)
    tun.add_argument("--optimizer", default=None, choices=optimizer_names(),
                     help="the optimizer that tunes the gains (or give --rule)")
    tun.add_argument("--rule", default=None, choices=("fsp", "ppi"),
                     help="design by a rule instead: fsp (Normey-Rico & Camacho's filtered "
                          "Smith predictor, --structure fsp-pi) or ppi (Hägglund's "
                          "predictive PI, --structure sp-pi), on the plant's FOPDT model")
    tun.add_argument("--t0", type=finite_float, default=None, metavar="T0",
                     help="--rule fsp: the closed-loop time constant [s] (default: the "
                          "model's delay)")
    tun.add_argument("--tf", type=finite_float, default=None, metavar="TF",
                     help="--rule fsp: the filter's time constant [s] (default: from "
                          "--delay-uncertainty, else half the delay)")
    tun.add_argument("--delay-uncertainty", default=None, metavar="DL",
                     help="--rule fsp: the delay error the filter must withstand, seconds or "
                          "%% of the model's delay, e.g. 20%%")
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
    tun.add_argument("--ms-max", type=finite_float, default=None, metavar="MS",
                     help="keep only controllers whose maximum sensitivity Ms (nominal "
                          "delay, exact) is at most MS, e.g. 1.4, 1.6 or 2.0; combines "
                          "with --delay-range and --robust")
    add_scenario_options(tun)
    tun.add_argument("--out", required=True, metavar="DIR")
    tun.add_argument("--force", action="store_true", help="write into a non-empty --out")
    tun.set_defaults(handler=cmd_tune)


def _plant(args: argparse.Namespace) -> Plant:
    from deadtime.spec import read_plant

    return from_spec(read_plant, args.plant)


def _loop(args: argparse.Namespace, objective: Objective | None = None) -> Loop:
    """The loop the options describe (--gains given every gain; the scenario options
    where the command has them)."""
    from deadtime.simulate import Scenario
    from deadtime.spec import read_gains

    plant = _plant(args)
    structure = structure_from(args)
    gains = from_spec(read_gains, parse_assignments(args.gains, "--gains"), structure)
    scenario = scenario_from(args, plant) if hasattr(args, "reference") else Scenario()
    return Loop(plant, structure, gains, scenario, objective or Objective())


def cmd_simulate(args: argparse.Namespace) -> int:
    from deadtime.campaign.keys import scenario_content
    from deadtime.files import json_text

    loop = _loop(args, objective=objective_from(args))
    run = loop.evaluate()
    if args.out is not None:
        from deadtime.files import write_text_atomic

        if Path(args.out).is_dir():
            raise UsageError(f"--out {args.out} is a folder; give a file name such as run.csv")
        write_text_atomic(Path(args.out), run.response.to_csv(0))
    w = loop.objective.weights
    summary: dict[str, object] = {
        "plant": str(loop.plant),
        "structure": loop.structure.key,
        "gains": dict(loop.gains),
        "derivative": loop.structure.derivative,
        "scenario": scenario_content(loop.scenario),
        "weights": {"w1": w.get("iae", 0.0), "w2": w.get("iau", 0.0)},
        "F": run.F,
        **run.metrics.to_dict(),
    }
    if args.json:
        print(json_text(summary, indent=2))
    else:
        m = run.metrics
        state = f"DIVERGED at t = {m.diverged_at:.2f} s" if m.diverged else "stable"
        print(f"{loop.structure.describe()} on {loop.plant}: {state}")
        print(f"  F = {run.F:.6g}   IAE = {m.iae:.6g}   ∫|u| = {m.iau:.6g}   "
              f"overshoot = {m.overshoot:.3g} %")
        if args.out is not None:
            print(f"  trajectory written to {args.out}")
    return 0


def cmd_tune(args: argparse.Namespace) -> int:
    from deadtime.optimize import make_optimizer
    from deadtime.precompile import compile_phase
    from deadtime.report.tune import write_tune_outputs
    from deadtime.tuning import tune

    out = Path(args.out)
    if (args.optimizer is None) == (args.rule is None):
        raise UsageError("give --optimizer (tune the gains) or --rule (design them), one of "
                         "the two")
    if args.rule is not None:
        return _designed(args, out)
    for option in ("t0", "tf", "delay_uncertainty"):
        if getattr(args, option) is not None:
            raise UsageError(f"--{option.replace('_', '-')} goes with --rule fsp")
    prepare_out_dir(out, args.force)
    plant = _plant(args)
    fixed = parse_assignments(args.fix, "--fix") if args.fix else {}
    bounds = parse_bounds(args.bounds) if args.bounds else {}
    structure = structure_from(args, fixed=fixed, bounds=bounds)
    scenario = scenario_from(args, plant)
    objective = objective_from(args)
    compile_phase([(plant, structure)], analysis=True)
    options: dict[str, object] = {"pop_size": args.pop}
    if args.preset:
        options["preset"] = args.preset
    optimizer = make_optimizer(args.optimizer, **options)
    if args.budget is not None and args.iterations is not None:
        raise UsageError("give --iterations or --budget, not both")
    iterations = args.iterations if args.budget is None and args.iterations is not None else (
        30 if args.budget is None else None)
    deltas, profiles = parse_robust(args.robust) if args.robust else (None, ())
    if objective.delay_range is not None and args.robust:
        raise UsageError("give --delay-range or --robust, not both")
    from tqdm import tqdm

    total = iterations if iterations is not None else optimizer.iterations_for(args.budget)
    bar = tqdm(total=total, desc="iterations", disable=not sys.stderr.isatty(),
               dynamic_ncols=True)

    def progress(info: IterationInfo) -> None:
        bar.n = info.nit
        bar.set_postfix(F=f"{info.fun:.5g}")
        bar.refresh()

    try:
        result = tune(plant, structure, optimizer, scenario=scenario, objective=objective,
                      max_iter=iterations, budget=args.budget, seed=args.seed,
                      callback=progress, robust_deltas=deltas, robust_profiles=profiles,
                      aggregate=args.aggregate)
    finally:
        bar.close()
    loop = result.loop
    robust = loop.margins()
    runs = loop.cases()
    paths = write_tune_outputs(result, out, margins=robust, runs=runs)
    gains = ", ".join(f"{k} = {v:.5g}" for k, v in result.gains.items())
    print(f"{structure.describe()} on {plant}, {optimizer.name}: F = {result.fun:.6g}"
          + _tuned_over(objective, args))
    if len(runs) > 1:
        print("  " + "; ".join(f"{r.note()} at {r.label}" for r in runs))
    print(f"  gains: {gains}")
    print(f"  robustness: {robust.summary()}")
    if objective.ms_max is not None:
        print(f"  Ms = {robust.margins.ms:.4g} <= {objective.ms_max:g}, the bound it was tuned "
              "for")
    print(f"  {result.optimization.message}")
    print(f"  written: {', '.join(str(p) for p in paths)}")
    for text in robust.warnings(loop.asked_delays()):
        print(f"deadtime: warning: {text}", file=sys.stderr)
    return 0


def _designed(args: argparse.Namespace, out: Path) -> int:
    """``tune --rule``: the rule's controller, written as a tuning's outputs."""
    from deadtime.report.tune import write_tune_outputs
    from deadtime.tuning.designed import RULES, describe, designed_result

    rule = RULES[args.rule]
    if args.structure != rule.structure:
        raise UsageError(f"--rule {args.rule} designs a {rule.structure}: give --structure "
                         f"{rule.structure}")
    tuning_only = {"--model": args.model, "--model-delay": args.model_delay, "--fr": args.fr,
                   "--fix": args.fix, "--bounds": args.bounds, "--robust": args.robust,
                   "--delay-range": args.delay_range, "--ms-max": args.ms_max,
                   "--iterations": args.iterations, "--budget": args.budget,
                   "--preset": args.preset}
    given = [name for name, value in tuning_only.items() if value is not None]
    given += [f"--{o.replace('_', '-')}" for o in ("t0", "tf", "delay_uncertainty")
              if getattr(args, o) is not None and o not in rule.takes]
    if given:
        raise UsageError(f"{given[0]} does not go with --rule {args.rule} (the rule sets the "
                         "model, the filter and the gains)")
    prepare_out_dir(out, args.force)
    plant = _plant(args)
    scenario = scenario_from(args, plant)
    objective = objective_from(args)
    delay_uncertainty = None
    if args.delay_uncertainty is not None:
        delay_uncertainty = _delay_uncertainty(args.delay_uncertainty, plant)
    try:
        design = rule.design(plant, args.t0, args.tf, delay_uncertainty)
    except DeadtimeError as exc:
        raise UsageError(f"--rule {args.rule}: {exc}") from None
    result = designed_result(plant, design, scenario=scenario, objective=objective)
    loop = result.loop
    robust = loop.margins()
    paths = write_tune_outputs(result, out, margins=robust)
    gains = ", ".join(f"{k} = {v:.5g}" for k, v in result.gains.items())
    print(f"{design.structure.describe()} on {plant}: F = {result.fun:.6g}")
    print(f"  designed by {describe(design)}")
    model = design.structure.model_for(plant)
    if model is not None:
        print(f"  model: {model}")
    print(f"  gains: {gains}")
    print(f"  robustness: {robust.summary()}")
    print(f"  written: {', '.join(str(p) for p in paths)}")
    asked = None
    if design.delay_uncertainty is not None:
        asked = (plant.delay - design.delay_uncertainty, plant.delay + design.delay_uncertainty)
    for text in robust.warnings(asked):
        print(f"deadtime: warning: {text}", file=sys.stderr)
    return 0


def _delay_uncertainty(text: str, plant: Plant) -> float:
    """--delay-uncertainty: seconds, or % of the plant's FOPDT model's delay."""
    from deadtime.tuning.rules import first_order

    raw = text.strip()
    try:
        if raw.endswith("%"):
            model_delay = first_order(plant, None)[2]
            value = float(raw[:-1]) / 100.0 * model_delay
        else:
            value = float(raw)
    except (ValueError, ArithmeticError):
        raise UsageError(f"--delay-uncertainty: expected seconds or a percentage such as "
                         f"20%, got {text!r}") from None
    except DeadtimeError as exc:
        raise UsageError(f"--rule fsp: {exc}") from None
    if not (value > 0.0 and value < float("inf")):
        raise UsageError(f"--delay-uncertainty: must be > 0, got {text!r}")
    return value


def _tuned_over(objective: Objective, args: argparse.Namespace) -> str:
    """What F is of, beside it, for a tuning over delays ("" for a nominal one)."""
    what = "worst case" if args.aggregate == "max" else "mean"
    if objective.delay_range is not None:
        return f" ({what} over {objective.delay_range.describe()})"
    return f" ({what} over the --robust set)" if args.robust else ""


def cmd_margins(args: argparse.Namespace) -> int:
    from deadtime.files import json_text

    loop = _loop(args)
    result = loop.margins()
    print(json_text({"plant": str(loop.plant), "structure": loop.structure.key,
                     "derivative": loop.structure.derivative,
                     "gains": parse_assignments(args.gains, "--gains"),
                     **result.to_dict(), "summary": result.summary()}, indent=2))
    return 0
