"""``deadtime design``: from a step test (or a model) to the controller to run, ranked
with its evidence (docs/design.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from deadtime.cli.benchmark import add_search_options, search_settings
from deadtime.cli.options import (
    UsageError,
    finite_float,
    from_spec,
    prepare_out_dir,
)


def register(sub: Any) -> None:
    from deadtime.benchmark.optimal import STRUCTURES
    from deadtime.cli.workflow import add_identification_options

    des = sub.add_parser(
        "design", help="from test data (or a model) to the controller to run, ranked",
        description="Identify a model from the data (as deadtime identify does; a fit whose "
                    "residuals are not white stops here), tune every structure at the Ms "
                    "target with the certified benchmark's optimizer, check each across the "
                    "fit's confidence region and the delay range, rank them by a stated "
                    "rule, and write the recommended controller as Python and C code with "
                    "report.html and design.json under --out.")
    des.add_argument("data", nargs="?", metavar="DATA.csv", default=None,
                     help="CSV with a header row (or give --plant)")
    des.add_argument("--plant", default=None, metavar="EXPR",
                     help="a model instead of data (no parameter uncertainty then)")
    des.add_argument("--ms", type=finite_float, default=1.6, help="the Ms target (1.6)")
    des.add_argument("--delay-range", default=None, metavar="LOW:HIGH",
                     help="delays the controller must be stable over: seconds (3:4) or %% of "
                          "θ (-20%%:+20%%); default θ's 95 %% interval widened to at least "
                          "±10 %% (data) or ±10 %% (--plant)")
    des.add_argument("--structures", default=",".join(STRUCTURES), metavar="S1,S2,...",
                     help=f"the candidates ({','.join(STRUCTURES)})")
    des.add_argument("--objective", choices=("load", "combined"), default="load",
                     help="rank by the load IAE (default) or set-point + load IAE")
    des.add_argument("--draws", type=int, default=30,
                     help="draws from the fit's 95 %% confidence region (30)")
    des.add_argument("--seed", type=int, default=0, help="the draws' seed (0)")
    des.add_argument("--price-ms", default="1.2,1.4,1.6,2.0", metavar="B1,B2,...",
                     help="Ms targets of the price-of-robustness figure (1.2,1.4,1.6,2.0; "
                          "none: an empty value)")
    add_identification_options(des.add_argument_group("identification (as deadtime identify)"))
    add_search_options(des.add_argument_group("the global search (as deadtime benchmark)"),
                       "structure")
    des.add_argument("--executor", default="process", metavar="KIND",
                     help="serial | process[:N] | dask:local | dask:tcp://HOST:PORT")
    des.add_argument("--out", required=True, metavar="DIR")
    des.add_argument("--force", action="store_true", help="write into a non-empty --out")
    des.set_defaults(handler=cmd_design)


def _levels(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise UsageError(f"--price-ms: {text!r} is not a list of numbers such as 1.4,1.6") \
            from None


def _span(text: str | None, theta: float) -> tuple[float, float] | None:
    from deadtime.spec import read_delay_range

    if text is None:
        return None
    span = from_spec(read_delay_range, {"delay_range": text}, "--delay-range")
    assert span is not None
    return span.bounds(theta)


def cmd_design(args: argparse.Namespace) -> int:
    from deadtime.campaign import open_executor
    from deadtime.design import DesignSettings, design_fit, design_model
    from deadtime.report.design import write_design_report

    if (args.data is None) == (args.plant is None):
        raise UsageError("give DATA.csv or --plant EXPR (one of them)")
    optimal = search_settings(args)
    fit = None
    if args.plant is not None:
        from deadtime.spec import read_plant

        plant = from_spec(read_plant, args.plant)
        source = args.plant
    else:
        from deadtime.identify import identify_record, load_csv
        from deadtime.identify.fit import check_holdout

        check_holdout(args.holdout)
        path = Path(args.data)
        if not path.is_file():
            raise UsageError(f"{path}: no such file")
        source = str(path)
    settings = DesignSettings(ms=args.ms, structures=tuple(
        s.strip() for s in args.structures.split(",") if s.strip()),
        objective=args.objective, draws=args.draws, seed=args.seed,
        price_ms=_levels(args.price_ms), optimal=optimal)  # checked before the work starts
    out = Path(args.out)
    prepare_out_dir(out, args.force)
    if args.data is not None:
        record = load_csv(path, time=args.time, input=args.input, output=args.output)
        fit = identify_record(record, args.model, holdout=args.holdout, u0=args.u0,
                              y0=args.y0, theta_max=args.theta_max, initial=args.initial)
        print(fit.summary(), file=sys.stderr)
        plant = fit.plant
    import dataclasses

    settings = dataclasses.replace(settings, delay_range=_span(args.delay_range, plant.delay))
    print(f"deadtime design: {len(settings.structures)} structures at Ms <= {settings.ms:g} "
          f"on {fit.expression if fit is not None else args.plant}", file=sys.stderr)
    progress = sys.stderr.isatty()
    with open_executor(args.executor) as executor:
        if fit is not None:
            result = design_fit(fit, settings, source=source, executor=executor,
                                progress=progress)
        else:
            result = design_model(plant, settings, source=source, executor=executor,
                                  progress=progress)
    page = write_design_report(result, out)
    for line in result.words:
        print(line)
    print(f"written: {page}, {out}/design.json, candidates.csv"
          + (", controller.json, controller.py, controller.h, controller.c"
             if result.pick is not None else "") + f" ({result.info['seconds']:.1f} s)")
    return 0
