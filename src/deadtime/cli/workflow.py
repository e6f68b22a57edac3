"""The two ends of the path data → model → tuning → code: ``identify`` and ``export``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from deadtime.cli.options import UsageError, finite_float, positive_float, prepare_out_dir


def register(sub: Any) -> None:
    from deadtime.identify import MODEL_NAMES

    ide = sub.add_parser(
        "identify", help="fit a process model with an exact delay to test data",
        description="Fit a process model with an exact, continuous delay to a record of "
                    "process input and output (a bump test, PRBS, or a closed-loop record's "
                    "controller output), by output-error least squares with a global search "
                    "over the delay. The input is taken as held between samples and the "
                    "record as starting from a steady state.")
    ide.add_argument("data", metavar="DATA.csv", help="CSV with a header row")
    ide.add_argument("--model", choices=MODEL_NAMES, default="auto",
                     help="fopdt | sopdt | sopdt-zero | integrating | auto (fit all, pick by "
                          "AIC on the held-out tail; default)")
    ide.add_argument("--time", default=None, metavar="COLUMN",
                     help="time column (default: t or time, else the first)")
    ide.add_argument("--input", default=None, metavar="COLUMN",
                     help="process input column (default: u or input, else the second)")
    ide.add_argument("--output", default=None, metavar="COLUMN",
                     help="process output column (default: y or output, else the third)")
    ide.add_argument("--holdout", type=finite_float, default=0.25, metavar="SHARE",
                     help="the record's last share kept out of the fit to validate on (0.25)")
    ide.add_argument("--u0", type=finite_float, default=None,
                     help="the input's steady value before the record (default: its first "
                          "sample)")
    ide.add_argument("--y0", type=finite_float, default=None,
                     help="the output's steady value before the record (default: estimated)")
    ide.add_argument("--theta-max", type=positive_float, default=None, metavar="SECONDS",
                     help="largest delay searched (default: half the fitted part)")
    ide.add_argument("--out", default=None, metavar="DIR",
                     help="write identification.json, .csv and a figure here")
    ide.add_argument("--force", action="store_true", help="write into a non-empty --out")
    ide.set_defaults(handler=identify)


def identify(args: argparse.Namespace) -> int:
    from deadtime.identify import identify_record, load_csv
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
                          theta_max=args.theta_max)
    print(fit.summary())
    lo, hi = fit.theta_interval
    lo = lo if lo > 0.0 else hi / 100.0  # a delay range must stay above 0
    print(f"next: deadtime tune --plant \"{fit.expression}\" --structure msp-pipd "
          f"--optimizer hbo --delay-range {lo:.4g}:{hi:.4g} --out tuned   "
          "(the delay's 95 % interval as the range to be robust over)")
    if out is not None:
        from deadtime.report.identify import write_identification

        write_identification(fit, out, str(path))
        print(f"written: {out}/identification.json, identification.csv, identification.png")
    return 0
