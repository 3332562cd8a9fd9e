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
from typing import NoReturn

from ..errors import Terminated, UTMError, interruption
from . import _signals

#: The command-group modules, in the order `utm --help` lists their commands.
COMMANDS = ("plan", "paper", "world", "constraints", "compare", "simulate", "vehicle", "view",
            "traffic", "network", "sweep")


def build_parser() -> argparse.ArgumentParser:
    """The ``utm`` argument parser: one subcommand per module named in :data:`COMMANDS`."""
    parser = _Parser(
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


class _Parser(argparse.ArgumentParser):
    """argparse with bounded error messages: an invalid value is quoted, not echoed in
    full (a 5000-digit number would make a 5000-character line)."""

    def error(self, message: str) -> NoReturn:
        if len(message) > 300:
            message = message[:300] + "..."
        super().error(message)


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``utm`` with ``argv``; returns the exit status (0 done, 2 bad input or a failed
    write, 130/143 interrupted by SIGINT/SIGTERM). Every error is one line on stderr."""
    with _signals.handled():
        command = "?"
        try:
            parser = build_parser()
            args = parser.parse_args(_glue_negative_values(sys.argv[1:] if argv is None
                                                           else argv))
            command = args.command
            return int(args.func(args) or 0)
        except UTMError as exc:
            print(f"utm {command}: error: {_one_line(exc)}", file=sys.stderr)
            return 2
        except (KeyboardInterrupt, Terminated) as exc:
            return _interrupted(command, exc)
        except BrokenPipeError:  # e.g. `utm regulations | head`: the reader left, not an error
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
            return 0
        except MemoryError as exc:  # an allocation the estimates did not foresee
            print(f"utm {command}: error: out of memory ({_one_line(exc) or 'MemoryError'})"
                  "; use smaller inputs or a coarser resolution", file=sys.stderr)
            return 2
        except OSError as exc:  # the environment failed (a disk filled up under a library)
            if interruption(exc) is not None:
                return _interrupted(command, exc)
            where = f" ({exc.filename})" if exc.filename else ""
            print(f"utm {command}: error: {exc.strerror or _one_line(exc)}{where}",
                  file=sys.stderr)
            return 2
        except Exception as exc:
            if interruption(exc) is None:
                raise  # a bug: its traceback is what a report needs
            return _interrupted(command, exc)  # native code wrapped the signal's exception


def _interrupted(command: str, exc: BaseException) -> int:
    """One line saying which signal ended the command (and what was kept); 130/143."""
    _signals.acknowledge()
    _signals.stop_children()
    intr = interruption(exc) or exc
    notes = [n for e in (exc, intr) for n in getattr(e, "__notes__", ())]
    kept = "".join(f"; {n}" for n in dict.fromkeys(notes))
    print(f"utm {command}: interrupted by {_signals.signal_name(intr)}{kept}", file=sys.stderr)
    return _signals.exit_status(intr)


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= 500 else text[:500] + "..."


def entry() -> None:
    """Console-script entry: run, then leave without the nanobind leak report OMPL's
    bindings print at interpreter exit (it is noise, not a fault of the run)."""
    status = main()
    sys.stdout.flush()
    sys.stderr.flush()
    if "ompl" in sys.modules:
        os._exit(status)
    sys.exit(status)
