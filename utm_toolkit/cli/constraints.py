"""`utm constraints info`: read a constraints file (ED-269, F3548, GeoJSON, utm-constraints/1)
and show its constraints, their limits in metres and whether each is active at a time."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from ._common import WORLD_HELP, add_epoch_argument, add_source_arguments, load_source


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm constraints info`."""
    p = sub.add_parser("constraints", help="read airspace constraints (ED-269 zones, F3548)",
                       description="Airspace constraints: UAS geographical zones (EUROCAE "
                       "ED-269), F3548 constraint details, GeoJSON with time properties, and "
                       "world-frame utm-constraints/1 files.")
    cmds = p.add_subparsers(dest="constraints_command", metavar="COMMAND")
    cmds.required = True
    q = cmds.add_parser("info", help="list the constraints of a file",
                        description="List the constraints of FILE: restriction, limits in "
                        "metres with their references, outlines, and whether each is active at "
                        "--at. One line naming the feature and exit 2 for bad input.")
    q.add_argument("file", metavar="FILE", help="the constraints file (.json, .geojson)")
    q.add_argument("--world", metavar="SRC", help="place the constraints in this world "
                   "(needed to report those outside it; its ground elevation for AMSL "
                   f"limits): {WORLD_HELP}")
    add_source_arguments(q)
    q.add_argument("--at", metavar="TIME", help="report which constraints are active then: "
                   "seconds from the epoch or an ISO-8601/RFC3339 date-time")
    add_epoch_argument(q)
    q.add_argument("--skip-bad", action="store_true", help="keep the good features of a file "
                   "with bad ones and list the bad ones (default: refuse the file)")
    q.add_argument("--json", action="store_true", help="print one JSON object")
    q.set_defaults(func=_cmd_info)


def _cmd_info(args: argparse.Namespace) -> int:
    from ..geometry.constraints import parse_epoch, parse_instant, read_constraints

    epoch = parse_epoch(args.epoch)
    at = None if args.at is None else parse_instant(args.at, epoch, "--at")
    cs = read_constraints(args.file, epoch=epoch, skip_bad=args.skip_bad)
    if args.world is not None:
        cs = cs.place(load_source(args, args.world).world)
    info = cs.info(at)
    if args.json:
        print(json.dumps(info, allow_nan=False))
    else:
        print(format_info(info))
    return 0


def format_info(info: dict[str, Any]) -> str:
    """The table of ``utm constraints info`` without ``--json``."""
    at = info.get("at_s")
    head = (f"constraints  {info['file']}  ({info['format']}, {len(info['constraints'])} "
            f"constraint(s); epoch {info['epoch']}"
            + (f"; active at {at:g} s" if at is not None else "") + ")")
    rows = [("id", "restriction", "active", "published", "volumes", "limits (m)", "name")]
    for c in info["constraints"]:
        act = "-" if c["active"] is None else ("yes" if c["active"] else "no")
        if c.get("outside_world"):
            act += " (outside)"
        limits = sorted({f"{_m(v['lower_m'])} {v['lower_reference']} .. "
                         f"{_m(v['upper_m'])} {v['upper_reference']}" for v in c["volumes"]})
        rows.append((c["id"], c["restriction"], act, f"{c['published_s']:g} s",
                     str(len(c["volumes"])), "; ".join(limits), c["name"]))
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]) - 1)]
    lines = [head] + ["  ".join(f"{r[k]:<{widths[k]}}" for k in range(len(widths)))
                      + "  " + r[-1] for r in rows]
    lines += [f"warning: {w}" for w in info.get("warnings", [])]
    lines += [f"skipped: {s}" for s in info.get("skipped", [])]
    return "\n".join(lines)


def _m(v: float | None) -> str:
    return "unlimited" if v is None or not math.isfinite(v) else f"{v:g}"
