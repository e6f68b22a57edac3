"""``deadtime benchmark``: every structure and tuning method on a test batch, compared
at equal Ms (docs/benchmark.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from deadtime.cli.options import UsageError, open_store, prepare_out_dir, seeds


def register(sub: Any) -> None:
    from deadtime.benchmark.methods import RULES
    from deadtime.benchmark.optimal import STRUCTURES

    ben = sub.add_parser(
        "benchmark", help="every structure and rule on a test batch, at equal Ms",
        description="Identify each plant's FOPDT model, tune every rule at its published "
                    "setting and detuned to each Ms, tune every structure for load IAE at "
                    "Ms <= each target, measure them all on the true plant, and write "
                    "profiles, maps, tables and report.html under --out.")
    ben.add_argument("--batch", default="default", metavar="NAME|FILE",
                     help="default (8 representative plants) | "
                          "amigo (Åström & Hägglund's 133) | paper (G1–G3) | fopdt | a TOML "
                          "file of [[plant]] tables")
    ben.add_argument("--ms", default="1.4,1.6,2.0", metavar="B1,B2,...",
                     help="the Ms targets (1.4,1.6,2.0)")
    ben.add_argument("--methods", default=",".join(RULES), metavar="M1,M2,...",
                     help=f"the rules ({','.join(RULES)})")
    ben.add_argument("--structures", default=",".join(STRUCTURES), metavar="S1,S2,...",
                     help=f"the structures tuned at equal Ms ({','.join(STRUCTURES)}; "
                          "none: an empty value)")
    ben.add_argument("--objectives", default="load", metavar="O1,O2",
                     help="what the structures are tuned for: load (the load IAE) and/or "
                          "combined (a set-point step, then a load step: their IAE)")
    add_search_options(ben, "tuned controller")
    ben.add_argument("--store", default=None, metavar="FILE.sqlite",
                     help="keep every tuning run here: a killed benchmark resumes")
    ben.add_argument("--executor", default="process", metavar="KIND",
                     help="serial | process[:N] (default: one per core) | dask:local | "
                          "dask:tcp://HOST:PORT")
    ben.add_argument("--out", required=True, metavar="DIR")
    ben.add_argument("--force", action="store_true", help="write into a non-empty --out")
    ben.set_defaults(handler=cmd_benchmark)


def add_search_options(p: Any, per: str) -> None:
    """The global search's budget (``deadtime benchmark``'s, and ``deadtime design``'s)."""
    p.add_argument("--seeds", type=int, default=2, help=f"seeds per {per} (2)")
    p.add_argument("--pop", type=int, default=25, help="population size (25)")
    p.add_argument("--iterations", type=int, default=30, help="iterations (30)")


def search_settings(args: argparse.Namespace, objectives: tuple[str, ...] = ("load",)
                    ) -> Any:
    """--seeds, --pop and --iterations, checked, as ``OptimalSettings``."""
    from deadtime.benchmark.optimal import OptimalSettings
    from deadtime.campaign.spec import LIMITS

    for name, value in (("pop_size", args.pop), ("iterations", args.iterations)):
        low, high = LIMITS[name]
        if not low <= value <= high:
            raise UsageError(f"--{'pop' if name == 'pop_size' else name} must be in "
                             f"[{low}, {high}], got {value}")
    return OptimalSettings(pop_size=args.pop, iterations=args.iterations,
                           seeds=seeds(args.seeds), objectives=objectives)


def _list(text: str) -> tuple[str, ...]:
    return tuple(item.strip() for item in text.split(",") if item.strip())


def _levels(text: str) -> tuple[float, ...]:
    try:
        levels = tuple(float(item) for item in _list(text))
    except ValueError:
        raise UsageError(f"--ms: {text!r} is not a list of numbers such as 1.4,1.6,2.0") \
            from None
    if not levels:
        raise UsageError("--ms: give at least one Ms target")
    return levels


def cmd_benchmark(args: argparse.Namespace) -> int:
    from deadtime.benchmark.batches import load_batch
    from deadtime.benchmark.run import BenchmarkSettings, run_benchmark
    from deadtime.campaign import open_executor
    from deadtime.report.benchmark import write_benchmark_report

    settings = BenchmarkSettings(
        ms_levels=_levels(args.ms), methods=_list(args.methods),
        structures=_list(args.structures),
        optimal=search_settings(args, _list(args.objectives)))
    batch = load_batch(args.batch)
    out = Path(args.out)
    prepare_out_dir(out, args.force)
    print(f"deadtime benchmark: {len(batch)} plants, Ms <= "
          f"{', '.join(f'{b:g}' for b in settings.ms_levels)}, {len(settings.methods)} rules, "
          f"{len(settings.structures)} structures × {settings.optimal.seeds} seeds",
          file=sys.stderr)
    progress = sys.stderr.isatty()
    with open_executor(args.executor) as executor:
        if args.store is not None:
            with open_store(args.store, create=True) as store:
                result = run_benchmark(args.batch, batch, settings, executor, store=store,
                                       progress=progress)
        else:
            result = run_benchmark(args.batch, batch, settings, executor, progress=progress)
    page = write_benchmark_report(result, out)
    info = result.info
    print(f"{len(result.entries)} controllers on {len(result.cases)} plants in "
          f"{info['seconds']:.1f} s ({info['computed']} tuning runs computed, "
          f"{info['from_store']} from the store); report: {page}")
    from deadtime.benchmark.summary import certification, claim_checks, claim_verdict

    print(f"  {certification(result).describe()}")
    verdict, why = claim_verdict(claim_checks(result))
    print(f"  MSP + PI-PD beats the PI-PD at equal Ms: {verdict} ({why})")
    return 0
