"""`utm view`: show a world, its margins, routes and a flight in meshcat (browser, HTML, PNG)."""

from __future__ import annotations

import argparse
from typing import Any

from ..errors import InputError
from ..io.limits import MAX_MARGIN_M
from ..io.outputs import check_output_file
from ._common import add_epoch_argument, check_arg


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm view`."""
    p = sub.add_parser(
        "view",
        help="show a world, its margins, routes and a flight in meshcat (browser, HTML, PNG)",
        description=(
            "Show the city, the margins, the routes of several planners and the flown drone. "
            "Without --html/--png (or with --serve) a meshcat server on 127.0.0.1 serves the "
            "scene until interrupted; --html writes a self-contained file, --png a top-down "
            "and side-on figure."
        ),
    )
    p.add_argument("--world", metavar="SRC",
                   help="world: .world/.sdf file, city:SEED[:SIZE_M], maps directory or .npy")
    p.add_argument("--grid", metavar="SRC",
                   help="occupancy grid to draw as voxels (maps directory, map .yaml, .npy)")
    p.add_argument("--routes", metavar="FILE", action="append", default=[],
                   help="routes: `utm plan --json` output (object or list) or a directory of "
                        "route.json files; repeatable")
    p.add_argument("--flight", metavar="CSV", help="trajectory CSV of `utm simulate`")
    p.add_argument("--margin", type=float, default=None, metavar="M",
                   help="regulatory margin (m) drawn as inflated volumes")
    p.add_argument("--regulation", default=None, help="regulation profile (per-building margins)")
    p.add_argument("--color-by", choices=("height", "kind"), default="height",
                   help="building colours (default: height)")
    p.add_argument("--no-levels", action="store_true", help="do not draw the flight levels")
    p.add_argument("--html", metavar="FILE", help="write a self-contained static HTML file")
    p.add_argument("--png", metavar="FILE", help="write top-down and side-on views as PNG")
    p.add_argument("--serve", action="store_true",
                   help="serve live even when --html/--png is given")
    p.add_argument("--port", type=int, default=None,
                   help="port for the live server (default: a free one)")
    p.add_argument("--max-faces", type=int, default=None, metavar="N",
                   help="triangle budget of the buildings before they become boxes")
    p.add_argument("--network", metavar="FILE",
                   help="an air-route network file (`utm network build`): its edges drawn, "
                        "cruise layers coloured (WGS84 files need --world)")
    p.add_argument("--constraints", metavar="FILE",
                   help="draw the airspace constraints of FILE (ED-269, F3548, GeoJSON, "
                   "utm-constraints/1): prohibited red, authorisation orange, conditional "
                   "yellow, none grey")
    p.add_argument("--at", metavar="TIME", help="with --constraints: only those active then "
                   "(seconds from the epoch or an ISO-8601/RFC3339 date-time)")
    add_epoch_argument(p)
    p.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from .. import viz
    from ..geometry.loaders import load_source, load_world

    if args.world is None and args.grid is None and not args.routes and args.flight is None \
            and args.constraints is None and args.network is None:
        raise InputError("utm view needs --world, --grid, --routes, --flight, --constraints "
                         "or --network")
    # Outputs and numbers before the scene is built.
    for flag in ("html", "png"):
        if getattr(args, flag) is not None:
            check_output_file(getattr(args, flag), f"--{flag}")
    check_arg(args, "margin", 0.0, MAX_MARGIN_M, unit="m")
    check_arg(args, "max_faces", 12, 100_000_000, integer=True)
    check_arg(args, "port", 0, 65535, integer=True)
    cs, at = None, None
    if args.constraints is not None:
        from ..geometry.constraints import parse_epoch, parse_instant, read_constraints

        epoch = parse_epoch(args.epoch)
        at = None if args.at is None else parse_instant(args.at, epoch, "--at")
        cs = read_constraints(args.constraints, epoch=epoch)
    elif args.at is not None:
        raise InputError("--at needs --constraints")
    world = load_world(args.world) if args.world is not None else None
    if cs is not None:
        cs = cs.place(world)
    grid = None
    if args.grid is not None:
        grid = load_source(args.grid).grid
        if grid is None:
            raise InputError(f"--grid {args.grid!r}: not an occupancy grid (expected a maps "
                             "directory, a map .yaml or a .npy stack)")
    routes: list[Any] = []
    for src in args.routes:
        routes.extend(viz.load_routes(src))
    flight = viz.load_flight(args.flight) if args.flight is not None else None
    kw: dict[str, Any] = {"regulation": args.regulation, "color_by": args.color_by,
                          "show_levels": not args.no_levels}
    if args.max_faces is not None:
        kw["max_faces"] = args.max_faces
    if cs is not None:
        kw.update(constraints=cs, constraints_at=at)
    if args.network is not None:
        from ..geometry.network import read_network

        kw["network"] = read_network(args.network, world)
    viz.show(world=world, grid=grid, routes=routes, flight=flight, margin_m=args.margin,
             html=args.html, png=args.png, serve=args.serve, port=args.port, block=True, **kw)
    return 0
