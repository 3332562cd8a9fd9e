"""`utm` subcommands of the viz group (see cli.py). Handlers return the exit status."""

from __future__ import annotations

import argparse


def add(sub: argparse._SubParsersAction) -> None:
    """Register this group's subcommands on the `utm` parser."""
