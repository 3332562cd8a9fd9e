"""`utm world info|raster` (inspect and rasterise worlds) and `utm regulations` (the margin
profiles)."""

from __future__ import annotations

import argparse
import json
import math
import os

from ..io.limits import MAX_MARGIN_M, MAX_RESOLUTION_M, MIN_RESOLUTION_M
from ._common import check_arg, parse_numbers


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm world info|raster` and `utm regulations`."""
    w = sub.add_parser("world", help="inspect and rasterise worlds (SDF, city:SEED[:SIZE], maps)")
    wsub = w.add_subparsers(dest="world_command", metavar="WORLD_COMMAND")
    wsub.required = True
    info = wsub.add_parser("info", help="buildings, bounds, heights, area of a world")
    info.add_argument("src", help="a .world/.sdf file, city:SEED[:SIZE_M], a maps dir or .npy")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.set_defaults(func=_world_info)
    ras = wsub.add_parser("raster", help="write flight-level maps (map_server YAML/PGM pairs)")
    ras.add_argument("src")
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


def _world_info(args: argparse.Namespace) -> int:
    from ..geometry.loaders import load_world

    info = load_world(args.src).info()
    if args.json:
        print(json.dumps(info, allow_nan=False))
        return 0
    b = info["bounds"]
    print(f"world      {info['source']}")
    print(f"buildings  {info['buildings']} ({info['boxes']} boxes); kinds: "
          + ", ".join(f"{k} {v}" for k, v in info["kinds"].items()))
    print(f"bounds     x [{b[0]:g}, {b[3]:g}]  y [{b[1]:g}, {b[4]:g}]  z [{b[2]:g}, {b[5]:g}] m")
    if info["buildings"]:
        print(f"heights    {info['height_min_m']:g} .. {info['height_max_m']:g} m "
              f"(mean {info['height_mean_m']:.1f} m)")
    print(f"area       {info['area_m2']:g} m^2, built {info['footprint_area_m2']:g} m^2 "
          f"({100 * info['built_fraction']:.1f} %)")
    print("levels     " + ", ".join(f"{h:g}" for h in info["levels"]) + " m")
    return 0


def _world_raster(args: argparse.Namespace) -> int:
    from ..errors import InputError, OutputError
    from ..geometry.loaders import load_world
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
    world = load_world(args.src)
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
