"""`utm network build|info`: generate an air-route network over a world, inspect one."""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..io.inputs import check_number, shown
from ..io.limits import MAX_MARGIN_M, MAX_SEED, MAX_SIZE_M, MAX_VERTIPORTS
from ..io.outputs import jsonable
from ._common import WORLD_HELP, add_source_arguments, check_arg, source_options

SRC_HELP = WORLD_HELP.replace(" (default: the paper's maps)", "")


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm network build|info`."""
    n = sub.add_parser("network", help="air-route networks: streets or lanes with "
                       "heading-allocated cruise layers, certified edges")
    nsub = n.add_subparsers(dest="network_command", metavar="NETWORK_COMMAND")
    nsub.required = True
    b = nsub.add_parser(
        "build", help="generate a network over a world and write it as GeoJSON",
        description="Build an air-route network: one-way cruise edges along the streets of "
        "an OpenStreetMap world (--style streets) or along lanes over any world (--style "
        "grid), each at the cruise layer of its heading, transition columns at the nodes, "
        "vertiport links; every edge certified by exact clearance against the margin (or "
        "the regulation's margins and zones). Written as a GeoJSON FeatureCollection of "
        "LineString edges (WGS84 for georeferenced worlds, the world frame otherwise).")
    b.add_argument("src", help=SRC_HELP)
    b.add_argument("--out", required=True, metavar="FILE.geojson", help="the network file")
    b.add_argument("--style", default="auto", choices=("auto", "streets", "grid"),
                   help="streets (OpenStreetMap highways), grid (lanes) or auto: streets "
                        "for an OpenStreetMap world, grid otherwise (default)")
    b.add_argument("--margin", type=float, default=2.0, metavar="M",
                   help="clearance every edge keeps from every building (m, default 2)")
    b.add_argument("--regulation", metavar="NAME|FILE",
                   help="regulation profile: per-building margins (at least --margin), "
                        "no-fly elements and zones (see `utm regulations`)")
    b.add_argument("--levels", metavar="A:B:STEP|A,B,..",
                   help="layer altitudes (m, default the world's flight levels); every other "
                        "one from the lowest is a cruise layer, the others transition layers")
    b.add_argument("--sectors", type=int, default=0, metavar="N",
                   help="heading sectors (default one per cruise layer)")
    b.add_argument("--spacing", type=float, default=0.0, metavar="M",
                   help="grid: distance between lanes (m, default automatic)")
    b.add_argument("--headway", type=float, default=30.0, metavar="M",
                   help="along-track spacing of drones on an edge: capacity = floor(length "
                        "/ headway), at least 1 (m, default 30)")
    b.add_argument("--min-width", type=float, default=2.0, metavar="M",
                   help="narrowest corridor kept around an edge (m, default 2)")
    b.add_argument("--vertiports", default="0", metavar="N|CSV",
                   help="vertiport links: N pads placed on free ground as `utm traffic "
                        "--vertiports N` places them (same --seed, --vertiport-spacing and "
                        "margin: the same pads), or a CSV name,x,y; default 0 (none: the "
                        "planner and the corridors strategy link their own ends)")
    b.add_argument("--vertiport-spacing", type=float, default=60.0, metavar="M",
                   help="minimum distance between placed vertiports (m, default 60)")
    b.add_argument("--seed", type=int, default=0, help="seed of the placed vertiports")
    b.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    add_source_arguments(b)
    b.set_defaults(func=_build)
    i = nsub.add_parser("info", help="validate a network file and summarise it")
    i.add_argument("file", help="a network GeoJSON file")
    i.add_argument("--world", metavar="SRC",
                   help="the world it was built for: needed for WGS84 files; every edge is "
                        "then checked against its bounds and buildings")
    i.add_argument("--json", action="store_true", help="print one JSON object")
    add_source_arguments(i)
    i.set_defaults(func=_info)


def _build(args: argparse.Namespace) -> int:
    from ..geometry.clearance import ClearanceModel
    from ..geometry.loaders import load_world
    from ..geometry.network import NetworkSpec, build_network, write_network
    from ..geometry.network import auto_style as _auto
    from ..io.outputs import check_output_file

    check_arg(args, "margin", 0.0, MAX_MARGIN_M, unit="m")
    check_arg(args, "vertiport_spacing", 0.0, MAX_SIZE_M, unit="m")
    check_arg(args, "seed", 0, MAX_SEED, integer=True)
    check_output_file(args.out, "--out", create_parent=True)
    levels: tuple[float, ...] = ()
    if args.levels:
        from ..geometry.raster import parse_levels

        levels = tuple(parse_levels(args.levels))
    spec_kw = dict(levels_m=levels, sectors=args.sectors, spacing_m=args.spacing,
                   headway_m=args.headway, min_width_m=args.min_width)
    NetworkSpec(**spec_kw)  # bad numbers fail before the world loads
    ports_arg = str(args.vertiports).strip()
    n_ports = 0
    if Path(ports_arg).suffix.lower() != ".csv":
        n_ports = int(check_number(ports_arg, "--vertiports", 0, MAX_VERTIPORTS, integer=True,
                                   error=lambda _m: InputError(
                                       f"--vertiports {shown(ports_arg)}: expected 0, a number "
                                       f"of vertiports from 2 to {MAX_VERTIPORTS}, or a .csv "
                                       "file")))
        if n_ports == 1:
            raise InputError("--vertiports 1: expected 0 or at least 2 vertiports")
    t0 = time.perf_counter()
    opts = source_options(args)
    opts["levels"] = None  # --levels are the network's layers, not the source's
    world = load_world(args.src, **opts)
    model = ClearanceModel.for_world(world, args.margin, args.regulation)
    style = _auto(world) if args.style == "auto" else args.style
    pads = _pads(args, world, ports_arg, n_ports)
    net = build_network(world, model, NetworkSpec(style=style, **spec_kw), pads)  # type: ignore[arg-type]
    total_s = time.perf_counter() - t0
    path = write_network(args.out, net, world.georef)
    summary = dict(net.summary(), file=str(path), total_s=total_s)
    if args.json:
        print(json.dumps(jsonable(summary), allow_nan=False))
    else:
        print(format_summary(summary))
        print(f"wrote      {path} in {total_s:.2f} s (network {summary['build_s']:.2f} s)")
    return 0


def _pads(args: argparse.Namespace, world: Any, ports_arg: str, n_ports: int
          ) -> list[tuple[str, float, float]]:
    """The vertiports to link: from the CSV, or placed as `utm traffic` places them."""
    from ..traffic.demand import Demand, place_vertiports, read_vertiports

    if Path(ports_arg).suffix.lower() == ".csv":
        ports = read_vertiports(ports_arg)
    elif n_ports:
        from ..traffic.lattice import build_lattice

        lattice = build_lattice(world, args.margin, regulation=args.regulation)
        ports = place_vertiports(lattice, n_ports, args.seed, args.vertiport_spacing)
    else:
        return []
    Demand((), tuple(ports)).check_world(world)
    return [(v.name, v.x, v.y) for v in ports]


def _info(args: argparse.Namespace) -> int:
    from ..geometry.network import read_network

    world = None
    if args.world is not None:
        from ..geometry.loaders import load_world

        world = load_world(args.world, **source_options(args))
    net = read_network(args.file, world)
    summary = dict(net.summary(), file=str(args.file),
                   checked_against=None if world is None else str(world.source))
    if args.json:
        print(json.dumps(jsonable(summary), allow_nan=False))
    else:
        print(format_summary(summary))
    return 0


def format_summary(s: dict[str, Any]) -> str:
    """Plain-text summary of a network (:meth:`Network.summary`)."""
    k = s["edges_by_kind"]
    km = s["length_km_by_kind"]
    lines = [
        f"network    {s.get('style', '?')} of {s.get('source', '?')} (margin "
        f"{s.get('margin_m', '?')} m{', ' + str(s['regulation']) if s.get('regulation') else ''})",
        f"edges      {s['edges']}: cruise {k['cruise']} ({km['cruise']:.1f} km), transition "
        f"{k['transition']}, vertiport {k['vertiport']}; nodes {s['nodes']}, pads {s['pads']}",
        "layers     cruise " + ", ".join(f"{z:g}" for z in s["cruise_levels_m"]) + " m"
        + (f", {s['sectors']} heading sectors of {s['sector_deg']:g} deg"
           if "sectors" in s else ""),
        f"connected  {100 * s['largest_scc_share']:.1f} % of {s['cruise_nodes']} cruise nodes "
        "in one strongly connected component",
        f"capacity   {s['capacity_total']} drones in all; width min "
        f"{s['width_m']['min']:.2f} m, mean {s['width_m']['mean']:.2f} m",
    ]
    if s.get("edges_refused") is not None:
        lines.append(f"certified  {s['edges_refused']} candidate edges refused by exact "
                     f"clearance, {s.get('edges_pruned', 0)} dangling edges pruned"
                     + (f"; pads without a link: {', '.join(s['pads_unlinked'])}"
                        if s.get("pads_unlinked") else ""))
    return "\n".join(lines)
