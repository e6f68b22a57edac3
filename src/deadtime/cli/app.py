"""``deadtime app``: the interactive tuner in a browser (``docs/app.md``)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from deadtime.app.limits import Limits
from deadtime.cli.options import UsageError
from deadtime.errors import DeadtimeError


def register(sub: Any) -> None:
    from deadtime.structures import structure_names

    app = sub.add_parser("app", help="an interactive tuner in the browser",
                         description="Start a local web app: move gains and watch the "
                                     "response, costs, margins and delay-stability interval "
                                     "move; tune in the background; download result.json, "
                                     "the response and the controller's code. Needs "
                                     'pip install -e ".[app]".')
    app.add_argument("--port", type=int, default=8050, help="port (8050)")
    app.add_argument("--host", default="127.0.0.1",
                     help="address to listen on (127.0.0.1: this machine only)")
    app.add_argument("--plant", default="G2", help="the plant the page starts with (G2)")
    app.add_argument("--structure", default="msp-pipd", choices=structure_names(),
                     help="the structure the page starts with (msp-pipd)")
    sec = app.add_argument_group("security (docs/app.md, \"Security\")")
    sec.add_argument("--token", default=None, metavar="VALUE",
                     help="the token the page and its socket must carry (default: a new "
                          "random one, printed in the URL)")
    sec.add_argument("--no-token", action="store_true",
                     help="no token (loopback only; any program of this machine's users "
                          "can then use the app)")
    sec.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                     help="also accept requests from this origin, e.g. "
                          "http://tuner.example:8050 (repeatable)")
    lim = app.add_argument_group("limits")
    defaults = Limits()
    lim.add_argument("--max-sessions", type=int, default=defaults.max_sessions, metavar="N",
                     help=f"open tabs at once ({defaults.max_sessions})")
    lim.add_argument("--max-tuning", type=int, default=None, metavar="M",
                     help="tuning processes at once, the warm one included (the core "
                          f"count, {defaults.max_tuning} here)")
    lim.add_argument("--idle-minutes", type=float, default=defaults.idle_minutes,
                     metavar="MIN", help="stop a warm tuning process unused this long "
                                         f"({defaults.idle_minutes:g})")
    lim.add_argument("--max-upload-mb", type=float, default=defaults.max_upload_mb,
                     metavar="MB", help="largest CSV record to identify "
                                        f"({defaults.max_upload_mb:g} MB)")
    lim.add_argument("--max-evaluations", type=int, default=defaults.max_evaluations,
                     metavar="N", help="largest tuning budget, iterations × population "
                                       f"({defaults.max_evaluations})")
    app.set_defaults(handler=cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    try:
        import fastapi  # noqa: F401
        import uvicorn  # noqa: F401
        import websockets  # noqa: F401
    except ImportError as exc:
        raise UsageError(f"the app needs its extras ({exc.name} is missing): "
                         'pip install -e ".[app]"') from None
    if not 0 < args.port < 65536:
        raise UsageError(f"--port must be in 1..65535, got {args.port}")
    from deadtime.plant import get_plant

    get_plant(args.plant)  # a bad --plant is a usage error, before the server starts
    from deadtime.app.guard import Access, is_loopback, new_token
    from deadtime.app.server import serve

    if args.no_token and args.token is not None:
        raise UsageError("give --token or --no-token, not both")
    try:
        limits = Limits(args.max_sessions, args.max_tuning or Limits().max_tuning,
                        args.idle_minutes, args.max_upload_mb, args.max_evaluations)
        access = Access(args.port, args.host, None if args.no_token else (
            args.token or new_token()), tuple(args.allow_origin))
    except (DeadtimeError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    if args.no_token:
        print("deadtime: warning: --no-token: any program run by any user of this machine "
              "can drive the app", file=sys.stderr)
    if not is_loopback(args.host):
        print(f"deadtime: warning: listening on {args.host}: whoever has the URL below "
              "(with its token) can run tunings, which run code on this machine",
              file=sys.stderr)
    print(f"deadtime app: {access.url()}  (Ctrl-C to stop)", flush=True)
    if args.host.strip("[]") in ("0.0.0.0", "::"):
        import socket

        print(f"  from other machines: {access.url(socket.gethostname())}", flush=True)
    serve(access, limits, args.plant, args.structure)
    return 0
