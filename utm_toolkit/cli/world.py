"""`utm world info|raster|export` (inspect, rasterise and export worlds) and `utm regulations`
(the margin profiles)."""

from __future__ import annotations

import argparse
import json
import math
import os
from typing import Any

from ..io.limits import MAX_MARGIN_M, MAX_RESOLUTION_M, MIN_RESOLUTION_M
from ._common import WORLD_HELP, add_source_arguments, check_arg, parse_numbers, source_options

SRC_HELP = WORLD_HELP.replace(" (default: the paper's maps)", "")


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm world info|raster|export` and `utm regulations`."""
    w = sub.add_parser("world", help="inspect, rasterise and export worlds (SDF, city:SEED, "
                       "maps, OpenStreetMap, GeoJSON, GeoParquet)")
    wsub = w.add_subparsers(dest="world_command", metavar="WORLD_COMMAND")
    wsub.required = True
    info = wsub.add_parser("info", help="buildings, bounds, heights, kinds, height sources, "
                           "repairs and georeference of a world")
    info.add_argument("src", help=SRC_HELP)
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--levels", metavar="A:B:STEP|A,B,..", help="geodata: flight levels (m)")
    add_source_arguments(info)
    info.set_defaults(func=_world_info)
    exp = wsub.add_parser("export", help="write a world as Gazebo SDF, GeoJSON footprints "
                          "(WGS84) or a glTF binary scene")
    exp.add_argument("src", help=SRC_HELP)
    exp.add_argument("--sdf", metavar="FILE", help="Gazebo SDF world (loads back the same)")
    exp.add_argument("--geojson", metavar="FILE", help="footprints with heights and kinds "
                     "(needs a georeferenced world)")
    exp.add_argument("--glb", metavar="FILE", help="building meshes as glTF binary (y up)")
    exp.add_argument("--levels", metavar="A:B:STEP|A,B,..", help="geodata: flight levels (m)")
    add_source_arguments(exp)
    exp.set_defaults(func=_world_export)
    ras = wsub.add_parser("raster", help="write flight-level maps (map_server YAML/PGM pairs)")
    ras.add_argument("src", help=SRC_HELP)
    add_source_arguments(ras)
    ras.add_argument("--levels", default=None, help="START:STOP:STEP or a list, m "
                     "(default: the world's levels, 55:115:10)")
    ras.add_argument("--resolution", type=float, default=1.0, help="cell size, m (default 1)")
    ras.add_argument("--bounds", default=None, help="XMIN,YMIN,XMAX,YMAX in m")
    ras.add_argument("--rule", choices=("touch", "center"), default="touch")
    ras.add_argument("--vertical", choices=("section", "band"), default="section",
                     help="section: the plugin's cross-sections; band: what margin planning needs")
    ras.add_argument("--margin", type=float, default=0.0, help="inflate every building, m")
    ras.add_argument("--regulation", default=None, help="per-building margins from a profile")
    ras.add_argument("--out", required=True, help="output directory")
    ras.add_argument("--overwrite", action="store_true",
                     help="remove other maps already in --out (they would mix with these)")
    ras.set_defaults(func=_world_raster)
    reg = sub.add_parser("regulations", help="list regulation profiles or show one")
    reg.add_argument("profile", nargs="?", help="a profile name or a user regulations file")
    reg.add_argument("--json", action="store_true")
    reg.set_defaults(func=_regulations)


def _load(args: argparse.Namespace, with_levels: bool = True) -> Any:
    """The World of ``args.src`` with the load options the subcommand has (``utm world
    raster --levels`` are the output's levels, not the source's)."""
    from ..geometry.loaders import load_world

    opts = source_options(args)
    if not with_levels:
        opts["levels"] = None
    return load_world(args.src, **opts)


def _world_info(args: argparse.Namespace) -> int:
    import time

    t0 = time.perf_counter()
    world = _load(args)
    load_s = time.perf_counter() - t0
    info = world.info()
    if args.json:
        print(json.dumps({**info.to_json(), "load_s": round(load_s, 4)}, allow_nan=False))
        return 0
    print(format_info(info))
    print(f"loaded in  {load_s:.3f} s ({len(world.buildings) / max(load_s, 1e-9):,.0f} "
          "buildings/s)")
    return 0


def format_info(info: Any) -> str:
    """Plain-text `utm world info` of a :class:`~utm_toolkit.geometry.world.WorldSummary`."""
    b = info.bounds
    lines = [f"world      {info.source}",
             f"buildings  {info.buildings} ({info.boxes} boxes, {info.prisms} prisms); kinds: "
             + ", ".join(f"{k} {v}" for k, v in info.kinds.items())]
    if info.zones:
        lines.append(f"zones      {info.zones}: "
                     + ", ".join(f"{k} {v}" for k, v in info.zone_kinds.items()))
    if set(info.regulation_kinds) - {"building"}:
        lines.append("regulation " + ", ".join(f"{k} {v}" for k, v in
                                               sorted(info.regulation_kinds.items())))
    lines.append(f"bounds     x [{b[0]:g}, {b[3]:g}]  y [{b[1]:g}, {b[4]:g}]  "
                 f"z [{b[2]:g}, {b[5]:g}] m")
    if info.buildings:
        lines.append(f"heights    {info.height_min_m:g} .. {info.height_max_m:g} m "
                     f"(mean {info.height_mean_m:.1f} m)")
    if info.height_sources:
        lines.append("height by  " + ", ".join(f"{k} {v}" for k, v in
                                               info.height_sources.items()))
    lines.append(f"area       {info.area_m2:g} m^2, built {info.footprint_area_m2:g} m^2 "
                 f"({100 * info.built_fraction:.1f} %)")
    lines.append("levels     " + ", ".join(f"{h:g}" for h in info.levels) + " m")
    r = info.report
    if r is not None:
        lines.append("read       " + ", ".join(f"{k} {v}" for k, v in r.features.items())
                     + f"; {r.replaced_by_parts} outlines replaced by parts, {r.remainders} "
                     "remainders kept")
        if r.repairs:
            lines.append("repairs    " + ", ".join(f"{k} {v}" for k, v in r.repairs.items()))
        if r.invalid_values:
            lines.append("invalid    " + ", ".join(f"{k} {v}" for k, v in
                                                   r.invalid_values.items()))
        if r.defaults:
            lines.append("defaults   " + ", ".join(f"{k} {v}" for k, v in r.defaults.items())
                         + f" (level {r.level_height_m:g} m, default height "
                         f"{r.default_height_m:g} m)")
    g = info.georef
    if g is not None:
        lines.append(f"origin     lat {g.origin_lat:.9f}, lon {g.origin_lon:.9f} (WGS84)")
        lines.append(f"frame      {g.proj}")
    return "\n".join(lines)


def _world_export(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..geometry import export
    from ..io.outputs import check_output_file

    if args.sdf is None and args.geojson is None and args.glb is None:
        raise InputError("utm world export: give --sdf FILE, --geojson FILE and/or --glb FILE")
    for flag in ("sdf", "geojson", "glb"):  # every output before the (slow) world load
        if getattr(args, flag) is not None:
            check_output_file(getattr(args, flag), f"--{flag}", create_parent=True)
    world = _load(args)
    if args.geojson is not None:
        export._need_georef(world, "--geojson")
    for flag, path, write in (("sdf", args.sdf, export.write_sdf),
                              ("geojson", args.geojson, export.write_world_geojson),
                              ("glb", args.glb, export.write_glb)):
        if path is not None:
            out = write(path, world)
            print(f"{out}  ({flag}: {len(world.buildings)} buildings, {len(world.zones)} "
                  "zones)")
    return 0


def _world_raster(args: argparse.Namespace) -> int:
    from ..errors import InputError, OutputError
    from ..geometry.loaders.occupancy import save_map_stack
    from ..geometry.raster import parse_levels, rasterize
    from ..io.outputs import check_output_dir

    # Every number and the output folder before the (possibly slow) world load.
    out = check_output_dir(args.out, "--out")
    res = check_arg(args, "resolution", MIN_RESOLUTION_M, MAX_RESOLUTION_M, unit="m")
    check_arg(args, "margin", 0.0, MAX_MARGIN_M, unit="m")
    levels = parse_levels(args.levels, "--levels") if args.levels else None
    bounds = None
    if args.bounds:
        bounds = list(parse_numbers(args.bounds, "--bounds", "XMIN,YMIN,XMAX,YMAX in m", 4))
        if not (bounds[0] < bounds[2] and bounds[1] < bounds[3]):
            raise InputError(f"--bounds {args.bounds}: expected XMIN < XMAX and YMIN < YMAX")
        if levels is not None:
            _check_raster_size(levels, bounds, res)
    world = _load(args, with_levels=False)
    levels = levels or (world.levels or None)
    if not levels:
        raise InputError(f"{args.src}: the world has no flight levels; give --levels")
    # A folder holding maps of other levels would load as one stack with these: refuse it.
    names = {f"map{h:g}.{ext}".replace("-", "m") for h in levels for ext in ("yaml", "pgm")}
    stale = sorted(e.name for e in os.scandir(out) if e.name not in names
                   and e.name.endswith((".yaml", ".yml", ".pgm")))
    if stale and not args.overwrite:
        raise OutputError(f"--out {args.out}: holds other maps ({', '.join(stale[:3])}) that "
                          "would load as one stack with these; pass --overwrite to remove "
                          "them or choose another folder")
    for name in stale:
        os.unlink(out / name)
    margins = None
    if args.margin > 0 or args.regulation:
        from ..geometry.clearance import ClearanceModel

        margins = ClearanceModel.for_world(world, args.margin, args.regulation).margins
    grid = rasterize(world, levels, res, bounds, rule=args.rule, margins=margins,
                     vertical=args.vertical)
    paths = save_map_stack(grid, out)
    for L, p in enumerate(paths):
        print(f"{p}  level {grid.levels[L]:g} m  {int(grid.data[L].sum())} occupied cells")
    return 0


def _check_raster_size(levels: tuple[float, ...], bounds: list[float], res: float) -> None:
    """The raster's memory estimate when it is known before the world is loaded."""
    from ..io.limits import check_memory

    nx = math.ceil((bounds[2] - bounds[0]) / res)
    ny = math.ceil((bounds[3] - bounds[1]) / res)
    check_memory(float(len(levels)) * nx * ny, f"rasterising {len(levels)} levels of {ny} x "
                 f"{nx} cells")


def _regulations(args: argparse.Namespace) -> int:
    from ..geometry.regulations import get_profile, list_profiles

    names = [args.profile] if args.profile else list_profiles()
    profs = [get_profile(n) for n in names]
    if args.json:
        out = [{
            "name": p.name, "title": p.title, "region": p.region,
            "ceiling_m": p.ceiling.metres,
            "rules": [{"element": r.element, "kinds": list(r.kinds),
                       "altitude_m": [r.alt_from_m, r.alt_to_m], "band": r.published_band,
                       "distance": str(r.distance) if r.distance else None,
                       "distance_m": r.distance_m if r.distance else None,
                       "no_fly": r.no_fly} for r in p.rules],
        } for p in profs]
        print(json.dumps(out if not args.profile else out[0], allow_nan=False))
        return 0
    if not args.profile:
        for p in profs:
            kinds = ", ".join(p.kinds)
            print(f"{p.name:15s} {p.title} ({p.region}); {len(p.rules)} rules; kinds: {kinds}")
        return 0
    p = profs[0]
    print(f"{p.title} ({p.region}); ceiling {p.ceiling} = {p.ceiling.metres:g} m")
    for r in p.rules:
        dist = "no-fly zone" if r.no_fly else f"{r.distance} ({r.distance_m:g} m)"
        print(f"  {r.published_band:18s} {dist:22s} {r.element}  [{', '.join(r.kinds)}]")
    return 0
