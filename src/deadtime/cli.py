"""The ``deadtime`` command line: thin subcommands over the Python API.

Every user mistake ends with exit status 2 and one line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from deadtime import __version__
from deadtime.errors import DeadtimeError, WorkerDied


class UsageError(Exception):
    """A problem with what the user asked for (exit status 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def _parse_assignments(text: str, what: str) -> dict[str, float]:
    """``"Kp1=6.8,Ki=0.54"`` → {"Kp1": 6.8, "Ki": 0.54}."""
    out: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, value = part.partition("=")
        name = name.strip()
        if not sep or not name:
            raise UsageError(f"{what}: expected NAME=VALUE, got {part!r}")
        if name in out:
            raise UsageError(f"{what}: {name} given twice")
        try:
            number = float(value)
        except ValueError:
            raise UsageError(f"{what}: {name}={value!r} is not a number") from None
        if not math.isfinite(number):
            raise UsageError(f"{what}: {name} must be finite, got {value!r}")
        out[name] = number
    if not out:
        raise UsageError(f"{what}: nothing given")
    return out


def _parse_step(text: str, what: str) -> tuple[float, float]:
    """``"0.1@50"`` → (0.1, 50.0); ``"0.1"`` → (0.1, 0.0)."""
    amp_text, _, time_text = text.partition("@")
    try:
        amp = float(amp_text)
        time = float(time_text) if time_text else 0.0
    except ValueError:
        raise UsageError(f"{what}: expected AMPLITUDE@TIME, got {text!r}") from None
    if not (math.isfinite(amp) and math.isfinite(time)):
        raise UsageError(f"{what}: values must be finite, got {text!r}")
    return amp, time


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if math.isnan(value):
        raise argparse.ArgumentTypeError("NaN is not allowed")
    return value


def _add_scenario_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scenario")
    g.add_argument("--t-final", type=_positive_float, default=100.0, help="horizon [s] (100)")
    g.add_argument("--dt", type=_positive_float, default=0.01, help="sample time [s] (0.01)")
    g.add_argument("--reference", default="1@0", metavar="AMP@TIME",
                   help="reference step (1@0)")
    g.add_argument("--disturbance", default="0.1@50", metavar="AMP@TIME",
                   help="input-disturbance step (0.1@50; 0 for none)")
    g.add_argument("--u-min", type=_finite_float, default=-math.inf, help="actuator lower limit")
    g.add_argument("--u-max", type=_finite_float, default=math.inf, help="actuator upper limit")
    g.add_argument("--noise", type=_finite_float, default=0.0, metavar="STD",
                   help="measurement-noise standard deviation (0)")
    g.add_argument("--noise-seed", type=int, default=0, help="seed of the noise (0)")
    g.add_argument("--plant-delay-profile", default=None, metavar="KIND:K=V,...",
                   help="time-varying true plant delay, e.g. sine:mean=5,amplitude=0.5,"
                        "period=30 | steps:times=0;30,values=5;6 | "
                        "walk:start=5,step=0.1,low=4,high=6,seed=1")


def _scenario_from(args: argparse.Namespace) -> Any:
    from deadtime.delay import parse_profile
    from deadtime.simulate import Scenario

    r_amp, r_time = _parse_step(args.reference, "--reference")
    d_amp, d_time = _parse_step(args.disturbance, "--disturbance")
    profile = None
    if args.plant_delay_profile:
        try:
            profile = parse_profile(args.plant_delay_profile)
        except ValueError as exc:
            raise UsageError(f"--plant-delay-profile: {exc}") from None
    return Scenario(
        t_final=args.t_final, dt=args.dt, reference=r_amp, reference_time=r_time,
        disturbance=d_amp, disturbance_time=d_time, u_min=args.u_min, u_max=args.u_max,
        noise_std=args.noise, noise_seed=args.noise_seed, plant_delay=profile,
    )


def _parse_robust(text: str) -> tuple[tuple[float, ...], tuple[Any, ...]]:
    """``"delays=-20%,-10%,0,10%,20%"`` [``";profile=sine:..."``] → deltas, profiles."""
    from deadtime.delay import parse_profile

    deltas: list[float] = []
    profiles = []
    for part in filter(None, (p.strip() for p in text.split(";profile="))):
        if part.startswith("delays="):
            for item in part[len("delays="):].split(","):
                item = item.strip()
                try:
                    value = float(item[:-1]) / 100.0 if item.endswith("%") else float(item)
                except ValueError:
                    raise UsageError(f"--robust: {item!r} is not a delay error such as "
                                     "-10% or 0.1") from None
                if not (math.isfinite(value) and value > -1.0):
                    raise UsageError(f"--robust: delay error {item} must be finite and > -100%")
                deltas.append(value)
        elif part.startswith(("sine:", "steps:", "walk:", "constant:")):
            try:
                profiles.append(parse_profile(part))
            except ValueError as exc:
                raise UsageError(f"--robust: {exc}") from None
        else:
            raise UsageError(f"--robust: expected delays=... or profile=KIND:..., got {part!r}")
    if not deltas and not profiles:
        raise UsageError("--robust: nothing given")
    return tuple(deltas), tuple(profiles)


def _structure_from(args: argparse.Namespace, plant: Any, *,
                    fixed: dict[str, float] | None = None,
                    bounds: dict[str, tuple[float, float]] | None = None) -> Any:
    from deadtime.plant import get_plant
    from deadtime.structures import make_structure

    model = None
    if args.model is not None:
        model = get_plant(args.model)
    if args.model_delay is not None:
        if not (math.isfinite(args.model_delay) and args.model_delay >= 0.0):
            raise UsageError(f"--model-delay must be finite and >= 0, got {args.model_delay}")
        model = (model or plant).with_delay(args.model_delay)
    options: dict[str, Any] = {"model_plant": model}
    if fixed:
        options["fixed"] = fixed
    if bounds:
        options["bounds_override"] = bounds
    if args.derivative is not None:
        options["derivative"] = args.derivative
    if args.filter_n is not None:
        options["filter_n"] = args.filter_n
    return make_structure(args.structure, **options)


def _cmd_simulate(args: argparse.Namespace) -> int:
    from deadtime.campaign.keys import scenario_content
    from deadtime.cost import Metrics, Objective
    from deadtime.files import json_text
    from deadtime.plant import get_plant
    from deadtime.simulate import Response, Simulator

    plant = get_plant(args.plant)
    structure = _structure_from(args, plant)
    scenario = _scenario_from(args)
    gains = _parse_assignments(args.gains, "--gains")
    w1, w2 = _parse_weights(args.weights)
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
        columns = response.to_columns(0)
        lines = [",".join(columns)]
        rows = zip(*columns.values(), strict=True)
        lines += [",".join(repr(float(v)) for v in row) for row in rows]
        write_text_atomic(Path(args.out), "\n".join(lines) + "\n")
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


def _parse_weights(text: str) -> tuple[float, float]:
    parts = text.split(",")
    try:
        w1, w2 = (float(p) for p in parts)
    except ValueError:
        raise UsageError(f"--weights: expected W1,W2 such as 1,1, got {text!r}") from None
    if not all(math.isfinite(w) and w >= 0 for w in (w1, w2)) or w1 + w2 == 0:
        raise UsageError(f"--weights must be finite, >= 0 and not both 0, got {text!r}")
    return w1, w2


def _prepare_out_dir(path: Path, force: bool) -> None:
    """Refuse to write into a non-empty folder unless --force."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out {path} exists and is not a folder")
    if path.is_dir() and any(path.iterdir()) and not force:
        raise UsageError(f"--out {path} is not empty; pass --force to overwrite its files")


def _parse_bounds(text: str) -> dict[str, tuple[float, float]]:
    """``"Kp1=0:10,Ki=0:2"`` → {"Kp1": (0, 10), "Ki": (0, 2)}."""
    out: dict[str, tuple[float, float]] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, span = part.partition("=")
        low_text, colon, high_text = span.partition(":")
        try:
            low, high = float(low_text), float(high_text)
        except ValueError:
            raise UsageError(f"--bounds: expected NAME=LOW:HIGH, got {part!r}") from None
        if not sep or not colon or not name.strip():
            raise UsageError(f"--bounds: expected NAME=LOW:HIGH, got {part!r}")
        out[name.strip()] = (low, high)
    return out


def _cmd_tune(args: argparse.Namespace) -> int:
    from deadtime.optimize import make_optimizer
    from deadtime.plant import get_plant
    from deadtime.report.tune import write_tune_outputs
    from deadtime.tuning import tune

    out = Path(args.out)
    _prepare_out_dir(out, args.force)
    plant = get_plant(args.plant)
    fixed = _parse_assignments(args.fix, "--fix") if args.fix else {}
    bounds = _parse_bounds(args.bounds) if args.bounds else {}
    structure = _structure_from(args, plant, fixed=fixed, bounds=bounds)
    scenario = _scenario_from(args)
    w1, w2 = _parse_weights(args.weights)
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

    deltas, profiles = _parse_robust(args.robust) if args.robust else (None, ())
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
    paths = write_tune_outputs(result, scenario, out, seed=args.seed, robustness=robust,
                               delay_range=robustness)
    gains = ", ".join(f"{k} = {v:.5g}" for k, v in result.gains.items())
    print(f"{structure.describe()} on {plant}, {optimizer.name}: F = {result.fun:.6g}"
          + (f" (worst case over {robustness.describe()})" if robustness else ""))
    print(f"  gains: {gains}")
    print(f"  robustness: {robust.summary()}")
    print(f"  {result.optimization.message}")
    print(f"  written: {', '.join(str(p) for p in paths)}")
    for text in robust.warnings(_asked_delays(plant, scenario, robustness, deltas, profiles)):
        print(f"deadtime: warning: {text}", file=sys.stderr)
    return 0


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


def _cmd_margins(args: argparse.Namespace) -> int:
    from deadtime.analysis import loop_robustness
    from deadtime.files import json_text
    from deadtime.plant import get_plant

    plant = get_plant(args.plant)
    structure = _structure_from(args, plant)
    gains = _parse_assignments(args.gains, "--gains")
    structure.gains_from_mapping(gains)  # names what is missing or unknown
    result = loop_robustness(plant, structure, gains)
    print(json_text({"plant": str(plant), "structure": structure.key,
                     "derivative": structure.derivative, "gains": gains,
                     **result.to_dict(), "summary": result.summary()}, indent=2))
    return 0


def _executor_text(args: argparse.Namespace) -> str:
    """--executor, or --workers N as process:N (reproduce's older spelling)."""
    workers = getattr(args, "workers", None)
    if workers is not None:
        if args.executor is not None:
            raise UsageError("give --executor or --workers, not both")
        if workers < 1:
            raise UsageError(f"--workers must be >= 1, got {workers}")
        return "serial" if workers == 1 else f"process:{workers}"
    return str(args.executor or "process")


def _open_store(path: str, *, create: bool) -> Any:
    from deadtime.campaign import Store

    if not create and not Path(path).exists():
        raise UsageError(f"{path}: no such store")
    return Store(path)


def _spec_id(store: Any, args: argparse.Namespace) -> int:
    """The stored spec that status/export/report speak of: --spec FILE, else the latest."""
    from deadtime.campaign import load_campaign

    if getattr(args, "spec", None) is None:
        return int(store.latest_spec()[0])
    spec_id = store.spec_id(load_campaign(args.spec))
    if spec_id is None:
        raise UsageError(f"{args.spec} has not been run against {store.path}; run it first "
                         "(deadtime campaign run)")
    return int(spec_id)


def _cmd_campaign(args: argparse.Namespace) -> int:
    from deadtime.campaign import load_campaign, open_executor, run_campaign

    if args.action == "run":
        campaign = load_campaign(args.spec)  # a bad spec fails before the store is touched
        with open_executor(args.executor) as executor, \
                _open_store(args.store, create=True) as store:
            done = run_campaign(campaign, executor, store=store)
        print(f"{campaign.name}: {campaign.size} runs — {done.computed - done.failed} done now, "
              f"{done.failed} failed, {done.skipped} already stored")
        return 0
    with _open_store(args.store, create=False) as store:
        spec_id = _spec_id(store, args)
        if args.action == "status":
            status = store.status(spec_id)
            width = max((len(g.group) for g in status.groups), default=5)
            print(f"spec {status.name!r}")
            print(f"{'group':<{width}}  done  failed  pending")
            for g in status.groups:
                print(f"{g.group:<{width}}  {g.done:>4}  {g.failed:>6}  {g.pending:>7}")
            total = [sum(getattr(g, k) for g in status.groups)
                     for k in ("done", "failed", "pending")]
            print(f"{'total':<{width}}  {total[0]:>4}  {total[1]:>6}  {total[2]:>7}")
            if status.not_in_spec:
                print(f"{status.not_in_spec} stored run(s) not in this spec (from other "
                      "specs or earlier versions of it)")
            return 0
        planned = store.spec_records(spec_id)
        everything = store.all_records() if getattr(args, "all", False) else None
        name = store.status(spec_id).name
    if args.action == "export":
        from deadtime.files import write_csv
        from deadtime.report.tables import run_row

        rows = ([run_row(r) for r in everything] if everything is not None else
                [run_row(r) if r is not None else {"run_id": run_id, "status": "pending",
                                                    "objective": labels.objective,
                                                    "plant": labels.plant,
                                                    "structure": labels.structure,
                                                    "optimizer": labels.optimizer,
                                                    "scenario": labels.scenario,
                                                    "seed_index": labels.seed_index}
                 for run_id, labels, r in planned])
        write_csv(Path(args.csv), rows)
        print(f"{len(rows)} rows written to {args.csv}")
        return 0
    from deadtime.report.campaign import write_campaign_report

    out = Path(args.out)
    _prepare_out_dir(out, args.force)
    report = write_campaign_report(name, [(labels, r) for _, labels, r in planned], out)
    print(f"report: {report}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from deadtime.campaign import campaign_from_mapping, load_campaign, open_executor
    from deadtime.report import write_report
    from deadtime.study import paper_study, run_study

    out = Path(args.out)
    _prepare_out_dir(out, args.force)
    if args.config:
        campaign = load_campaign(args.config)
        if args.seeds is not None:
            mapping = campaign.to_mapping()
            mapping["campaign"]["seeds"] = _seeds(args.seeds)
            campaign = campaign_from_mapping(mapping, where=args.config)
    else:
        campaign = paper_study(seeds=_seeds(args.seeds) if args.seeds is not None else 5)
    shape = " × ".join(f"{n} {what}" for n, what in (
        (len(campaign.plants), "plants"), (len(campaign.structures), "structures"),
        (len(campaign.optimizers), "optimizers"), (len(campaign.objectives), "objectives"),
        (campaign.seeds, "seeds")))
    with open_executor(_executor_text(args)) as executor:
        print(f"deadtime reproduce: {shape} = {campaign.size} runs", file=sys.stderr)
        if args.store is not None:
            with _open_store(args.store, create=True) as store:
                result = run_study(campaign, executor, store=store)
        else:
            result = run_study(campaign, executor)
    files = write_report(result, out)
    print(f"{len(result.records)} runs in {result.info['seconds']:.1f} s; report: "
          f"{files.report}")
    if result.failed:
        print(f"deadtime: warning: {len(result.failed)} run(s) failed (first: "
              f"{result.failed[0].error}); see {out / 'tables' / 'runs.csv'}", file=sys.stderr)
    for v in files.verdicts:
        print(f"  [{v.objective}] {v.verdict:>13}: {v.claim}")
    return 0


def _seeds(value: int) -> int:
    from deadtime.campaign.spec import LIMITS

    low, high = LIMITS["seeds"]
    if not low <= value <= high:
        raise UsageError(f"--seeds must be in [{low}, {high}], got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    from deadtime.structures import STRUCTURE_NAMES

    parser = _Parser(prog="deadtime", description=__doc__)
    parser.add_argument("--version", action="version", version=f"deadtime {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")

    sim = sub.add_parser("simulate", help="simulate one controller and print its costs",
                         description="Simulate a control structure on a plant with exact "
                                     "dead time; write t,r,y,u as CSV and/or print the costs.")
    _add_loop_options(sim, STRUCTURE_NAMES)
    sim.add_argument("--gains", required=True, metavar="K=V,...",
                     help="every gain of the structure, e.g. Kp1=6.8,Ki=0.54,Kd=19.4,Kp2=1.2")
    sim.add_argument("--weights", default="1,1", metavar="W1,W2",
                     help="F = W1·IAE + W2·∫|u| (1,1)")
    _add_scenario_options(sim)
    sim.add_argument("--out", default=None, metavar="FILE.csv", help="write t,r,y,u here")
    sim.add_argument("--json", action="store_true", help="print one JSON object of every cost")
    sim.set_defaults(handler=_cmd_simulate)

    from deadtime.optimize import optimizer_names

    tun = sub.add_parser("tune", help="tune a controller with an optimizer",
                         description="Tune the gains of a structure on a plant; write gains, "
                                     "cost, convergence history and figures under --out.")
    _add_loop_options(tun, STRUCTURE_NAMES)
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
    _add_scenario_options(tun)
    tun.add_argument("--out", required=True, metavar="DIR")
    tun.add_argument("--force", action="store_true", help="write into a non-empty --out")
    tun.set_defaults(handler=_cmd_tune)

    mar = sub.add_parser("margins", help="gain, phase and delay margins and Ms (exact delay)",
                         description="Margins of the loop broken at the plant input, from the "
                                     "exact frequency response (no Padé); prints one JSON "
                                     "object.")
    _add_loop_options(mar, STRUCTURE_NAMES)
    mar.add_argument("--gains", required=True, metavar="K=V,...",
                     help="every gain of the structure")
    mar.set_defaults(handler=_cmd_margins)

    camp = sub.add_parser("campaign", help="many runs from a TOML spec, stored in SQLite",
                          description="Run, inspect and export campaigns of tuning runs.")
    csub = camp.add_subparsers(dest="action", parser_class=_Parser, metavar="ACTION",
                               required=True)
    crun = csub.add_parser("run", help="run what the store does not have yet")
    crun.add_argument("spec", metavar="SPEC.toml")
    crun.add_argument("--store", required=True, metavar="FILE.sqlite")
    crun.add_argument("--executor", default="process", metavar="KIND",
                      help="serial | process[:N] (default: one per core) | dask:local | "
                           "dask:tcp://HOST:PORT")
    spec_help = "the spec to speak of (default: the one run last against the store)"
    cstat = csub.add_parser("status", help="done / failed / pending per group of a spec")
    cstat.add_argument("store", metavar="FILE.sqlite")
    cstat.add_argument("--spec", default=None, metavar="SPEC.toml", help=spec_help)
    cexp = csub.add_parser("export", help="a spec's runs (or every stored run) as CSV")
    cexp.add_argument("store", metavar="FILE.sqlite")
    cexp.add_argument("--csv", required=True, metavar="FILE.csv")
    which = cexp.add_mutually_exclusive_group()
    which.add_argument("--spec", default=None, metavar="SPEC.toml", help=spec_help)
    which.add_argument("--all", action="store_true", help="every stored run, of any spec")
    crep = csub.add_parser("report", help="statistics per group of a spec, as CSV and HTML")
    crep.add_argument("store", metavar="FILE.sqlite")
    crep.add_argument("--out", required=True, metavar="DIR")
    crep.add_argument("--spec", default=None, metavar="SPEC.toml", help=spec_help)
    crep.add_argument("--force", action="store_true")
    camp.set_defaults(handler=_cmd_campaign)

    rep = sub.add_parser("reproduce", help="run the seed paper's study and write a report",
                         description="G1–G3 × {PI-PD, SP + PI-PD, MSP + PI-PD} × {HBO, FPA, "
                                     "PSO, DE, random search}, several seeds per cell, then "
                                     "tables, figures, verdicts and report.html under --out.")
    rep.add_argument("--out", default="deadtime-report", metavar="DIR",
                     help="output folder (deadtime-report)")
    rep.add_argument("--seeds", type=int, default=None, help="seeds per cell (5; 30 for the "
                     "full statistics)")
    rep.add_argument("--config", default=None, metavar="SPEC.toml",
                     help="a study's spec, a [campaign] table (see config.toml in a report)")
    rep.add_argument("--store", default=None, metavar="FILE.sqlite",
                     help="keep every finished run here: a killed study resumes where it "
                          "stopped, a grown one computes only its new runs")
    rep.add_argument("--executor", default=None, metavar="KIND",
                     help="serial | process[:N] (default: one per core) | dask:local | "
                          "dask:tcp://HOST:PORT")
    rep.add_argument("--workers", type=int, default=None,
                     help="local worker processes, the same as --executor process:N")
    rep.add_argument("--force", action="store_true", help="write into a non-empty --out")
    rep.set_defaults(handler=_cmd_reproduce)
    return parser


def _add_loop_options(p: argparse.ArgumentParser, structures: Sequence[str]) -> None:
    p.add_argument("--plant", required=True,
                   help='catalog name (G1, G2, G3) or expression, e.g. "exp(-5s)/(s+1)^3"')
    p.add_argument("--structure", required=True, choices=structures)
    p.add_argument("--model", default=None, metavar="EXPR",
                   help="predictor model (default: the plant itself)")
    p.add_argument("--model-delay", type=_finite_float, default=None, metavar="THETA",
                   help="predictor model delay θm [s] (default: the plant's)")
    p.add_argument("--derivative", choices=("ideal", "filtered"), default=None,
                   help="ideal (the paper's law; default for PI-PD and predictors) or "
                        "filtered s/(1+s/N) (default for pid)")
    p.add_argument("--filter-n", type=_positive_float, default=None, metavar="N",
                   help="derivative filter bandwidth N [rad/s] (100)")


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        if args.command is None:
            parser.print_help()
            return 2
        code: int = args.handler(args)
        return code
    except (UsageError, DeadtimeError) as exc:
        print(f"deadtime: error: {exc}", file=sys.stderr)
        return 2
    except WorkerDied as exc:
        print(f"deadtime: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("deadtime: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"deadtime: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "),
              file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
