"""``deadtime app``: the interactive tuner in a browser (``docs/app.md``)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from deadtime.cli.options import UsageError


def register(sub: Any) -> None:
    from deadtime.structures import STRUCTURE_NAMES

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
    app.add_argument("--structure", default="msp-pipd", choices=STRUCTURE_NAMES,
                     help="the structure the page starts with (msp-pipd)")
    app.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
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
    if args.host not in ("127.0.0.1", "localhost", "::1"):
        print(f"deadtime: warning: listening on {args.host}: anyone who can reach this "
              "machine can use the app (it has no authentication)", file=sys.stderr)
    from deadtime.app.server import serve

    print(f"deadtime app: http://{args.host}:{args.port}/  (Ctrl-C to stop)", flush=True)
    serve(args.host, args.port, args.plant, args.structure)
    return 0
