"""The ``utm`` command: parses arguments, calls the API, prints. No logic of its own.

Each command group is a module of this package named after its commands (listed in
:data:`COMMANDS`) with an ``add(sub)`` function that adds its subparsers; a handler is stored
as ``func`` on its subparser and returns the exit status. What several groups share (the
plan arguments, loading ``--world`` through the world-loader registry, option parsing) is
in :mod:`._common`.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
from collections.abc import Sequence
from importlib import import_module

from ..errors import UTMError

#: The command-group modules, in the order `utm --help` lists their commands.
COMMANDS = ("plan", "paper", "world", "compare", "simulate", "view", "traffic", "sweep")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="utm", description="Plan and simulate drone routes through cities (UTM)."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        import_module(f"{__name__}.{name}").add(sub)
    return parser


def _glue_negative_values(argv: Sequence[str]) -> list[str]:
    """``--start -97.5,97.5,0`` -> ``--start=-97.5,97.5,0``: argparse would otherwise take a
    coordinate list starting with a minus sign for an option."""
    out: list[str] = []
    for tok in argv:
        if (out and out[-1].startswith("--") and "=" not in out[-1]
                and re.match(r"^-\.?\d", tok)):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(_glue_negative_values(sys.argv[1:] if argv is None else argv))
    try:
        status = int(args.func(args) or 0)
    except UTMError as exc:
        print(f"utm {args.command}: error: {exc}", file=sys.stderr)
        status = 2
    except KeyboardInterrupt:
        print(f"utm {args.command}: interrupted", file=sys.stderr)
        status = 130
    except BrokenPipeError:  # e.g. `utm regulations | head`: the reader left, not an error
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        status = 0
    return status


def entry() -> None:
    """Console-script entry: run, then leave without the nanobind leak report OMPL's
    bindings print at interpreter exit (it is noise, not a fault of the run)."""
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    if "ompl" in sys.modules:
        os._exit(status)
    sys.exit(status)
