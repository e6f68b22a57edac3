"""The two ends of the path data → model → tuning → code: ``identify`` and ``export``."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

import numpy as np

from deadtime.cli.options import UsageError, finite_float, positive_float, prepare_out_dir


def register(sub: Any) -> None:

    ide = sub.add_parser(
        "identify", help="fit a process model with an exact delay to test data",
        description="Fit a process model with an exact, continuous delay to a record of "
                    "process input and output (a bump test, PRBS, or a closed-loop record's "
                    "controller output), by output-error least squares with a global search "
                    "over the delay. The input is taken as held between samples and the "
                    "record as starting from a steady state.")
    ide.add_argument("data", metavar="DATA.csv", help="CSV with a header row")
    add_identification_options(ide)
    ide.add_argument("--out", default=None, metavar="DIR",
                     help="write identification.json, .csv and a figure here")
    ide.add_argument("--force", action="store_true", help="write into a non-empty --out")
    ide.set_defaults(handler=cmd_identify)
    register_export(sub)


def add_identification_options(p: Any) -> None:
    """The options of a fit (``deadtime identify``'s, and ``deadtime design``'s)."""
    from deadtime.identify import MODEL_NAMES

    p.add_argument("--model", choices=MODEL_NAMES, default="auto",
                   help="fopdt | sopdt | sopdt-zero | integrating | auto (fit all, pick by "
                        "AIC on the held-out tail; default)")
    p.add_argument("--time", default=None, metavar="COLUMN",
                   help="time column (default: t or time, else the first)")
    p.add_argument("--input", default=None, metavar="COLUMN",
                   help="process input column (default: u or input, else the second)")
    p.add_argument("--output", default=None, metavar="COLUMN",
                   help="process output column (default: y or output, else the third)")
    p.add_argument("--holdout", type=finite_float, default=0.25, metavar="SHARE",
                   help="the record's last share kept out of the fit to validate on (0.25)")
    p.add_argument("--u0", type=finite_float, default=None,
                   help="the input's steady value before the record (default: its first "
                        "sample)")
    p.add_argument("--y0", type=finite_float, default=None,
                   help="the output's steady value before the record (default: estimated)")
    p.add_argument("--initial", choices=("steady", "estimate"), default="steady",
                   help="steady: the process sat at (u0, y0) before the record (default); "
                        "estimate: the record may start in a transient, whose state is "
                        "fitted too")
    p.add_argument("--theta-max", type=positive_float, default=None, metavar="SECONDS",
                   help="largest delay searched (default: half the fitted part)")


def cmd_identify(args: argparse.Namespace) -> int:
    from deadtime.identify import delay_range_hint, identify_record, load_csv
    from deadtime.identify.fit import check_holdout

    check_holdout(args.holdout)
    out = Path(args.out) if args.out else None
    if out is not None:
        prepare_out_dir(out, args.force)
    path = Path(args.data)
    if not path.is_file():
        raise UsageError(f"{path}: no such file")
    record = load_csv(path, time=args.time, input=args.input, output=args.output)
    fit = identify_record(record, args.model, holdout=args.holdout, u0=args.u0, y0=args.y0,
                          theta_max=args.theta_max, initial=args.initial)
    print(fit.summary())
    lo, hi = delay_range_hint(fit.theta_interval, fit.parameters["theta"])
    if fit.doubts():
        print(f"warning: {fit.doubt_note()}.")
    after = " (once the model is checked)" if fit.doubts() else ""
    print(f"next{after}: deadtime tune --plant \"{fit.expression}\" --structure msp-pipd "
          f"--optimizer hbo --delay-range {lo:.4g}:{hi:.4g} --out tuned   (θ's 95 % interval, "
          "widened to at least ±10 %: it measures the fit, not how the delay varies)")
    if out is not None:
        from deadtime.report.identify import write_identification

        write_identification(fit, out, str(path))
        print(f"written: {out}/identification.json, identification.csv, identification.png")
    return 0


def register_export(sub: Any) -> None:
    from deadtime.structures import structure_names

    exp = sub.add_parser(
        "export", help="write a tuned controller as Python or C code for real-time use",
        description="Write the controller of a result.json from deadtime tune (or gains given "
                    "with --plant/--structure/--gains) as a discrete-time controller: a "
                    "dependency-free Python module or C99 header and source. The law is the "
                    "simulator's with the filtered derivative s/(1+s/N); a result tuned "
                    "with the ideal derivative is re-checked with the filtered one before "
                    "anything is written.")
    exp.add_argument("result", nargs="?", metavar="RESULT.json", default=None,
                     help="result.json written by deadtime tune")
    exp.add_argument("--format", required=True, choices=("python", "c"))
    exp.add_argument("--dt", type=positive_float, default=None, metavar="TS",
                     help="sample time [s] (default: the tuning's)")
    exp.add_argument("--name", default="controller",
                     help="module / C prefix (controller): NAME.py, or NAME.h and NAME.c")
    exp.add_argument("--out", required=True, metavar="DIR")
    exp.add_argument("--force", action="store_true", help="write into a non-empty --out")
    direct = exp.add_argument_group("gains given directly (instead of RESULT.json)")
    direct.add_argument("--plant", default=None, help="catalog name or expression")
    direct.add_argument("--structure", default=None, choices=structure_names())
    direct.add_argument("--gains", default=None, metavar="K=V,...", help="every gain")
    direct.add_argument("--model", default=None, metavar="EXPR",
                        help="predictor model (default: the plant)")
    direct.add_argument("--model-delay", type=finite_float, default=None, metavar="THETA",
                        help="predictor model delay θm [s] (default: the plant's)")
    direct.add_argument("--filter-n", type=positive_float, default=None, metavar="N",
                        help="derivative filter bandwidth N [rad/s] (100)")
    direct.add_argument("--u-min", type=finite_float, default=-math.inf,
                        help="actuator lower limit")
    direct.add_argument("--u-max", type=finite_float, default=math.inf,
                        help="actuator upper limit")
    exp.set_defaults(handler=cmd_export)


def _direct_controller(args: argparse.Namespace) -> Any:
    """--plant/--structure/--gains as the law to export (no tuned baseline to compare)."""
    from deadtime.cli.options import from_spec, parse_assignments, structure_from
    from deadtime.spec import read_plant

    missing = [o for o, v in (("--plant", args.plant), ("--structure", args.structure),
                              ("--gains", args.gains)) if v is None]
    if missing:
        raise UsageError(f"give RESULT.json, or {', '.join(missing)} with the others of "
                         "--plant/--structure/--gains")
    plant = from_spec(read_plant, args.plant)
    args.derivative = "filtered"
    structure = structure_from(args)
    gains = parse_assignments(args.gains, "--gains")
    unknown = sorted(set(gains) - set(structure.gain_names))
    if unknown:
        raise UsageError(f"--gains: {structure.key} has no gain {', '.join(unknown)} "
                         f"(its gains: {', '.join(structure.gain_names)})")
    return plant, structure, np.asarray(structure.gains_from_mapping(gains)).reshape(-1)


def cmd_export(args: argparse.Namespace) -> int:
    from deadtime.codegen.export import check_law, law_of, render, retune_command
    from deadtime.files import json_text, write_text_atomic
    from deadtime.tuning.record import load_tuned

    out = Path(args.out)
    prepare_out_dir(out, args.force)
    direct = (args.plant, args.structure, args.gains, args.model, args.model_delay,
              args.filter_n)
    limits = math.isfinite(args.u_min) or math.isfinite(args.u_max)
    if args.result is not None and (limits or any(v is not None for v in direct)):
        raise UsageError("give RESULT.json or --plant/--structure/--gains, not both (a "
                         "tuned result brings its own model, filter and actuator limits)")
    if args.result is None and limits and args.plant is None:
        raise UsageError("--u-min/--u-max go with --plant/--structure/--gains")
    if args.result is not None:
        tuned = load_tuned(Path(args.result))
        dt = args.dt if args.dt is not None else tuned.scenario.dt
        check = check_law(tuned, dt)
        if not check.ok:
            why = "; ".join(check.reasons)
            raise UsageError(
                f"{tuned.source}: not exported: with the filtered derivative (N = "
                f"{tuned.structure.filter_n:g}) at dt = {dt:g} s {why}. Retune for the law "
                f"that runs: {retune_command(tuned)}")
        law = law_of(tuned, dt)
        notes = [f"check: {check.summary()}"]
        if tuned.structure.derivative == "ideal":
            notes.insert(0, "tuned with the ideal derivative, which needs the plant's exact "
                            "dy/dt; exported with the filtered one")
        checked: dict[str, object] = check.to_dict()
    else:
        from deadtime.analysis import stability_interval
        from deadtime.codegen.law import discrete_law

        plant, structure, full = _direct_controller(args)
        gains = dict(zip(structure.gain_names, map(float, full), strict=True))
        dt = args.dt if args.dt is not None else 0.01
        interval = stability_interval(plant, structure, gains)
        if not interval.nominal_stable:
            raise UsageError(f"not exported: the loop with these gains is unstable on {plant} "
                             f"({interval.unstable_roots} right-half-plane roots)")
        law = discrete_law(plant, structure, gains, dt=dt, u_min=args.u_min, u_max=args.u_max)
        notes = [f"check: stable for delays in [{interval.lo:.4g}, {interval.hi:.4g}] s"]
        checked = {"delay_interval": [interval.lo, interval.hi]}
    files = render(law, args.format, args.name)
    for name, text in files.items():
        write_text_atomic(out / name, text)
    write_text_atomic(out / "export.json", json_text({
        "format": args.format, "files": list(files), "source": args.result,
        "law": law.to_dict(), "check": checked}, indent=1) + "\n")
    print(f"{law.title} on {law.plant}: exported for dt = {law.dt:g} s")
    for note in notes:
        print(f"  {note}")
    print(f"  written: {', '.join(str(out / n) for n in [*files, 'export.json'])}")
    if args.format == "python":
        print(f"  use: from {args.name} import Controller; c = Controller(); "
              "c.reset(u0, y0); u = c.step(r, y) every dt")
    else:
        print(f"  build: cc -std=c99 -O2 -ffp-contract=off -c {args.name}.c   (no fast-math: "
              "it changes the law's last bits)")
    return 0
