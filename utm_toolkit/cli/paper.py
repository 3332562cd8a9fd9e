"""`utm reproduce-paper`: the paper's protocol, its tables beside ours, optionally its figures."""

from __future__ import annotations

import argparse
import json
import math
import sys

from ..io.outputs import check_output_dir
from ._common import check_arg


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm reproduce-paper`."""
    p = sub.add_parser("reproduce-paper", help="run the paper's protocol and print its tables")
    p.add_argument("--maps", metavar="DIR", help="the paper's map directory (default: shipped)")
    p.add_argument("--goals", metavar="A,B;A,B", help="goals (row, column) on the 40x40 grid")
    p.add_argument("--repeats", type=int, default=5, help="timing repeats per query (median)")
    p.add_argument("--figures", metavar="DIR", help="write the paper's figures as PNG here")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..paper import PAPER_GOALS, format_tables, parse_goals, reproduce_paper, write_figures

    if args.figures is not None:
        check_output_dir(args.figures, "--figures")  # before the protocol runs
    check_arg(args, "repeats", 1, 1000, integer=True)
    goals = parse_goals(args.goals) if args.goals else PAPER_GOALS
    rows = reproduce_paper(args.maps, goals, repeats=args.repeats)
    if args.json:
        print(json.dumps([
            {"goal": list(r.goal), "setting": r.setting, "heuristic": r.heuristic,
             "length_m": r.length_m if math.isfinite(r.length_m) else None,
             "time_ms": r.time_ms, "expansions": r.expansions,
             "published_length_m": r.published_length_m,
             "published_time_ms": r.published_time_ms} for r in rows]))
    else:
        print(format_tables(rows))
    if args.figures:
        for p in write_figures(rows, args.figures):
            print(f"figure: {p}", file=sys.stderr if args.json else sys.stdout)
    return 0
