"""Commands on many runs: ``campaign``, ``reproduce``, ``tradeoff``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from deadtime.cli.options import (
    Parser,
    UsageError,
    executor_text,
    open_store,
    parse_weights,
    prepare_out_dir,
    seeds,
)


def register(sub: Any) -> None:
    from deadtime.optimize import optimizer_names

    camp = sub.add_parser("campaign", help="many runs from a TOML spec, stored in SQLite",
                          description="Run, inspect and export campaigns of tuning runs.")
    csub = camp.add_subparsers(dest="action", parser_class=Parser, metavar="ACTION",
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
    camp.set_defaults(handler=cmd_campaign)

    tra = sub.add_parser("tradeoff", help="nominal F against the guaranteed delay range",
                         description="Tune each structure for guaranteed delay ranges "
                                     "θ0·[1 − w, 1 + w] (exactly stable over all of it) and "
                                     "plot its F at the nominal delay against w: what "
                                     "robustness costs, per structure.")
    tra.add_argument("--plant", required=True, help="catalog name or expression")
    tra.add_argument("--structures", default="pipd,sp-pipd,msp-pipd", metavar="S1,S2,...")
    tra.add_argument("--ranges", default="0,5,10,20,30", metavar="W1,W2,...",
                     help="half-widths w in %% of θ0 (0,5,10,20,30)")
    tra.add_argument("--optimizer", default="hbo", choices=optimizer_names())
    tra.add_argument("--preset", choices=("paper",), default=None)
    tra.add_argument("--pop", type=int, default=25, help="population size (25)")
    tra.add_argument("--iterations", type=int, default=30, help="iterations (30)")
    tra.add_argument("--seeds", type=int, default=5, help="seeds per point (5)")
    tra.add_argument("--weights", default="10,1", metavar="W1,W2",
                     help="F = W1·IAE + W2·∫|u| (10,1)")
    tra.add_argument("--derivative", choices=("ideal", "filtered"), default=None)
    tra.add_argument("--delay-profile", action="append", default=None, metavar="KIND:K=V,...",
                     help="a time-varying delay also in F (repeatable; delays may be %% of θ)")
    tra.add_argument("--executor", default=None, metavar="KIND",
                     help="serial | process[:N] (default: one per core) | dask:local | "
                          "dask:tcp://HOST:PORT")
    tra.add_argument("--store", default=None, metavar="FILE.sqlite",
                     help="keep the runs here (resumable)")
    tra.add_argument("--out", required=True, metavar="DIR")
    tra.add_argument("--force", action="store_true", help="write into a non-empty --out")
    tra.set_defaults(handler=cmd_tradeoff)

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
    rep.set_defaults(handler=cmd_reproduce)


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


def cmd_campaign(args: argparse.Namespace) -> int:
    from deadtime.campaign import load_campaign, open_executor, run_campaign

    if args.action == "run":
        campaign = load_campaign(args.spec)  # a bad spec fails before the store is touched
        with open_executor(args.executor) as executor, \
                open_store(args.store, create=True) as store:
            done = run_campaign(campaign, executor, store=store)
        print(f"{campaign.name}: {campaign.size} runs — {done.computed - done.failed} done now, "
              f"{done.failed} failed, {done.skipped} already stored")
        return 0
    with open_store(args.store, create=False) as store:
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
    prepare_out_dir(out, args.force)
    report = write_campaign_report(name, [(labels, r) for _, labels, r in planned], out)
    print(f"report: {report}")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    from deadtime.campaign import campaign_from_mapping, load_campaign, open_executor
    from deadtime.report import write_report
    from deadtime.study import paper_study, run_study

    out = Path(args.out)
    prepare_out_dir(out, args.force)
    if args.config:
        campaign = load_campaign(args.config)
        if args.seeds is not None:
            table = campaign.to_mapping()["campaign"]
            assert isinstance(table, dict)
            campaign = campaign_from_mapping({"campaign": table | {"seeds": seeds(args.seeds)}},
                                             where=args.config)
    else:
        campaign = paper_study(seeds=seeds(args.seeds) if args.seeds is not None else 5)
    shape = " × ".join(f"{n} {what}" for n, what in (
        (len(campaign.plants), "plants"), (len(campaign.structures), "structures"),
        (len(campaign.optimizers), "optimizers"), (len(campaign.objectives), "objectives"),
        (campaign.seeds, "seeds")))
    with open_executor(executor_text(args)) as executor:
        print(f"deadtime reproduce: {shape} = {campaign.size} runs", file=sys.stderr)
        if args.store is not None:
            with open_store(args.store, create=True) as store:
                result = run_study(campaign, executor, store=store)
        else:
            result = run_study(campaign, executor)
        files = write_report(result, out, executor)
    extra = f" and {len(result.tradeoff)} trade-off runs" if result.tradeoff else ""
    print(f"{len(result.records)} runs{extra} in {result.info['seconds']:.1f} s; report: "
          f"{files.report}")
    if result.infeasible:
        print(f"  {len(result.infeasible)} run(s) found no controller meeting their "
              "constraints (stable over the whole delay range): a result, counted per cell "
              "in the report")
    if result.failed:
        print(f"deadtime: warning: {len(result.failed)} run(s) failed (first: "
              f"{result.failed[0].error}); see {out / 'tables' / 'runs.csv'}", file=sys.stderr)
    for v in files.verdicts:
        print(f"  [{v.objective}] {v.verdict:>13}: {v.claim}")
    return 0


def cmd_tradeoff(args: argparse.Namespace) -> int:
    from deadtime.campaign import open_executor
    from deadtime.report.tradeoff import write_tradeoff
    from deadtime.study.tradeoff import robustness_tradeoff, summarize_tradeoff, tradeoff_campaign

    out = Path(args.out)
    prepare_out_dir(out, args.force)
    widths = []
    for item in filter(None, (p.strip() for p in args.ranges.split(","))):
        try:
            widths.append(abs(float(item.rstrip("%").lstrip("±"))) / 100.0)
        except ValueError:
            raise UsageError(f"--ranges: {item!r} is not a width such as 10 (for ±10 %)") from None
    w1, w2 = parse_weights(args.weights)
    options: dict[str, Any] = {"name": args.optimizer}
    if args.preset:
        options["preset"] = args.preset
    campaign = tradeoff_campaign(
        args.plant, [s.strip() for s in args.structures.split(",") if s.strip()], widths,
        optimizer=options, seeds=seeds(args.seeds), pop_size=args.pop,
        iterations=args.iterations, w1=w1, w2=w2, profiles=tuple(args.delay_profile or ()),
        derivative=args.derivative or "ideal")
    with open_executor(executor_text(args)) as executor:
        if args.store is not None:
            with open_store(args.store, create=True) as store:
                points = robustness_tradeoff(campaign, executor, store=store)
        else:
            points = robustness_tradeoff(campaign, executor)
    plant = campaign.plants[0].value
    paths = write_tradeoff(points, out, "tradeoff",
                           f"{plant}: nominal F against the guaranteed delay range "
                           f"({campaign.optimizers[0].value.name}, {campaign.seeds} seeds)")
    print(f"{'structure':<10} {'range':>6} {'best F':>10} {'median F':>10} {'price':>7}  seeds"
          "  (price: best F against the narrowest range)")
    for row in summarize_tradeoff(points):
        price = row["price"]
        print(f"{row['structure']:<10} ±{100 * float(row['width']):>4g}% "
              f"{float(row['best_nominal_F']):>10.5g} {float(row['median_nominal_F']):>10.5g} "
              f"{100 * float(price):>+6.1f}%  {row['seeds_found']}/{campaign.seeds}")
    print(f"  written: {', '.join(str(p) for p in paths)}")
    return 0
