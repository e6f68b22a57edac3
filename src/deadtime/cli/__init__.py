"""The ``deadtime`` command line: thin subcommands over the Python API.

Every user mistake ends with exit status 2 and one line on stderr, never a
traceback; an internal error (a bug) keeps its traceback.
"""

from __future__ import annotations

import argparse
import os
import sys
import warnings
from collections.abc import Sequence
from typing import Any, TextIO

from deadtime import __version__
from deadtime.cli import app, benchmark, compile, design, loop, studies, workflow
from deadtime.cli.options import Parser, UsageError
from deadtime.errors import DeadtimeError, WorkerDied

__all__ = ["UsageError", "build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="deadtime", description=(
        "Tune controllers for processes with dead time (exact delays, no Padé). A mistake "
        "in the input ends with exit status 2 and one line on stderr."))
    parser.add_argument("--version", action="version", version=f"deadtime {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=Parser, metavar="COMMAND")
    loop.register(sub)
    studies.register(sub)
    benchmark.register(sub)
    design.register(sub)
    workflow.register(sub)
    app.register(sub)
    compile.register(sub)
    return parser


# Options whose value may start with "-" (a delay range such as -20%:+20%), which
# argparse would otherwise take for an option of its own.
_SIGNED_VALUES = ("--delay-range", "--ranges")


def join_signed_values(argv: Sequence[str]) -> list[str]:
    out: list[str] = []
    items = list(argv)
    i = 0
    while i < len(items):
        if items[i] in _SIGNED_VALUES and i + 1 < len(items) and items[i + 1].startswith("-"):
            out.append(f"{items[i]}={items[i + 1]}")
            i += 2
            continue
        out.append(items[i])
        i += 1
    return out


def _warning_printer() -> Any:
    """``warnings.showwarning`` for a command: deadtime's own warnings as one
    "deadtime: warning: …" line each, once per distinct text (a loop built twice warns
    twice; the source line of a generated __init__ means nothing to a user); any
    other package's warnings as Python shows them."""
    seen: set[str] = set()
    default = warnings.showwarning

    def show(message: Warning | str, category: type[Warning], filename: str, lineno: int,
             file: TextIO | None = None, line: str | None = None) -> None:
        if not category.__module__.startswith("deadtime"):
            default(message, category, filename, lineno, file, line)
            return
        text = str(message)
        if text not in seen:
            seen.add(text)
            print(f"deadtime: warning: {text}", file=sys.stderr)

    return show


def main(argv: Sequence[str] | None = None) -> int:
    with warnings.catch_warnings():  # puts showwarning back when the command ends
        warnings.showwarning = _warning_printer()
        return _run(argv)


def _run(argv: Sequence[str] | None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(join_signed_values(sys.argv[1:] if argv is None else argv))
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
    except BrokenPipeError:
        # whoever read stdout has gone (`deadtime tune ... | head -1`): stop quietly, as
        # Unix tools do; stdout onto devnull, or the interpreter's last flush fails again
        _silence_stdout()
        return 1
    except KeyboardInterrupt:
        print("deadtime: interrupted", file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"deadtime: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(": "),
              file=sys.stderr)
        return 2


def _silence_stdout() -> None:
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor (stdout replaced in-process)
        pass
