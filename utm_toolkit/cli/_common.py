"""What several `utm` commands share: the plan arguments (`utm plan`, `utm simulate`), loading
``--world`` through the world-loader registry, and option parsing."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..io.inputs import check_number, shown
from ..io.limits import (
    MAX_COORD_M,
    MAX_MARGIN_M,
    MAX_RESOLUTION_M,
    MAX_SEED,
    MAX_TIME_BUDGET_S,
    MIN_RESOLUTION_M,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.loaders import Source
    from ..planners.base import PlanResult, Problem

GRID_OPTION_FLAGS = ("heuristic", "paper_inflation", "reduce", "corner_cutting")
WORLD_HELP = ("map directory, .npy grid, SDF .world file, city:SEED[:SIZE_M], an "
              "OpenStreetMap .osm.pbf/.osm, .geojson or Overture .parquet file, or a shipped "
              "city (helsinki) (default: the paper's maps)")


def add_source_arguments(p: argparse.ArgumentParser) -> None:
    """The options of geodata world sources (OSM, GeoJSON, GeoParquet)."""
    p.add_argument("--bbox", metavar="LON_MIN,LAT_MIN,LON_MAX,LAT_MAX",
                   help="geodata: clip to this WGS84 box (degrees); it sets the world's "
                   "bounds and origin")
    p.add_argument("--level-height", type=float, metavar="M",
                   help="geodata: storey height for building:levels (m, default 3)")
    p.add_argument("--default-height", type=float, metavar="M",
                   help="geodata: height of buildings without height or levels tags "
                   "(m, default 20)")


def add_airspace_argument(p: argparse.ArgumentParser) -> None:
    """``--airspace levels | band:MIN,MAX`` and ``--no-smooth`` (plan, simulate, compare)."""
    p.add_argument("--airspace", default="levels", metavar="levels|band:MIN,MAX",
                   help="where routes cruise: on the flight levels (default) or at any "
                        "altitude between MIN and MAX metres; every planner honours it")
    p.add_argument("--no-smooth", dest="smooth", action="store_false",
                   help="keep the planner's own route (default: shorten it by exact-"
                        "certified shortcuts, the same for every planner)")


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    """The options shared by `utm plan` and `utm simulate`."""
    p.add_argument("--world", metavar="SRC", help=WORLD_HELP)
    add_airspace_argument(p)
    p.add_argument("--maps", metavar="DIR", help="alias of --world for a map directory")
    p.add_argument("--start", required=True, metavar="X,Y,Z", help="start point (m); z=0: ground")
    p.add_argument("--goal", required=True, metavar="X,Y,Z", help="goal point (m); z=0: ground")
    p.add_argument("--planner", default="astar3d", help="planner name (see `utm planners`)")
    p.add_argument("--heuristic", help="grid A*: euclidean, manhattan or octile")
    p.add_argument("--margin", type=float, default=None, metavar="M",
                   help="minimum clearance from buildings (m, default 0)")
    p.add_argument("--regulation", metavar="NAME|FILE",
                   help="regulation profile giving per-building margins (see `utm regulations`)")
    p.add_argument("--paper-inflation", type=int, metavar="K",
                   help="grid A*: the paper's square inflation of K cells instead of the margin")
    p.add_argument("--reduce", type=int, metavar="K", help="grid A*: K x K block reduction")
    p.add_argument("--no-corner-cutting", dest="corner_cutting", action="store_const",
                   const=False, default=None, help="grid A*: diagonal moves need free side cells")
    p.add_argument("--option", "-o", action="append", default=[], metavar="KEY=VALUE",
                   help="any planner option (repeatable), e.g. -o weight=1.5")
    p.add_argument("--time-budget", type=float, default=10.0, metavar="S",
                   help="planning time budget (s, default 10)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--resolution", type=float, metavar="M",
                   help="cell size (m) of the grid planners' raster of any world and of the "
                   "OMPL planners' lattice validity (default 1); .npy grids: their cell size")
    p.add_argument("--origin", metavar="X,Y", help=".npy grids: world position of cell (0,0)")
    p.add_argument("--levels", metavar="A:B:STEP|A,B,..",
                   help=".npy grids and geodata: level altitudes (m)")
    add_source_arguments(p)
    add_constraint_arguments(p)


def add_constraint_arguments(p: argparse.ArgumentParser) -> None:
    """``--constraints``, ``--depart``, ``--epoch``, ``--authorised``, ``--max-wait``: a
    timed route (`utm plan`, `utm simulate`)."""
    g = p.add_argument_group("constraints and time")
    g.add_argument("--constraints", metavar="FILE",
                   help="airspace constraints (ED-269 zones, F3548 constraint details, GeoJSON "
                   "with times, utm-constraints/1): the timed route never enters an active "
                   "prohibited volume, nor an authorisation one unless --authorised")
    g.add_argument("--depart", metavar="TIME",
                   help="requested departure: seconds from the epoch or an ISO-8601/RFC3339 "
                   "date-time (default 0); the route gets times_s beside its waypoints")
    add_epoch_argument(g)
    g.add_argument("--authorised", metavar="ID,...", default="",
                   help="ids of the authorisation-requiring constraints the flight holds")
    g.add_argument("--max-wait", type=float, default=None, metavar="S",
                   help="longest wait on the ground and hovering together (s, default 3600)")


def add_epoch_argument(p: Any) -> None:
    """``--epoch RFC3339``: what the seconds of times count from."""
    from ..geometry.constraints.timeutil import DEFAULT_EPOCH

    p.add_argument("--epoch", metavar="RFC3339", default=None,
                   help=f"the time the seconds count from (default {DEFAULT_EPOCH}); "
                   "schedules and date-times are read against it")


def timed_args(args: argparse.Namespace) -> dict[str, Any] | None:
    """The checked time and constraint options of a plan command (None when the route is
    not timed): the epoch, the departure, the constraints read (not yet placed), the
    authorised ids and the longest wait; before any world is loaded."""
    from ..geometry.constraints import parse_epoch, parse_instant, read_constraints
    from ..io.limits import MAX_DURATION_S

    if getattr(args, "constraints", None) is None and getattr(args, "depart", None) is None:
        return None
    check_arg(args, "max_wait", 0.0, MAX_DURATION_S, unit="s")
    epoch = parse_epoch(args.epoch)
    depart = 0.0 if args.depart is None else parse_instant(args.depart, epoch, "--depart")
    cs = None if args.constraints is None else read_constraints(args.constraints, epoch=epoch)
    ids = [a.strip() for a in (args.authorised or "").split(",") if a.strip()]
    return {"epoch": epoch, "depart": depart, "constraints": cs, "authorised": ids,
            "max_wait": 3600.0 if args.max_wait is None else args.max_wait}


def route_timing(vehicle: Any, cruise_m_s: float | None) -> Any:
    """The route follower's timing of a vehicle (route -> rest-to-rest legs), as `utm
    simulate` flies it."""
    import functools

    from ..sim.flight import check_flight_options
    from ..traffic.profile import Speeds, legs_of

    cruise = check_flight_options(vehicle, cruise_speed_m_s=cruise_m_s)[3]
    return functools.partial(legs_of, speeds=Speeds.of_vehicle(vehicle, cruise))


def parse_numbers(text: str, flag: str, expected: str, count: int | None = None,
                  limit: float = MAX_COORD_M) -> tuple[float, ...]:
    """``"1,2.5"`` -> ``(1.0, 2.5)``; an InputError naming ``flag`` and ``expected`` (e.g.
    ``"X,Y in metres"``) when a value is not a finite number within ``+-limit`` or there are
    not ``count`` of them."""
    parts = text.split(",")
    if count is not None and len(parts) != count:
        raise InputError(f"{flag} {shown(text)}: expected {count} numbers ({expected})")
    return tuple(check_number(v, flag, -limit, limit,
                              error=lambda m: InputError(f"{flag} {shown(text)}: expected "
                                                         f"{expected}, each within "
                                                         f"+-{limit:g}"))
                 for v in parts)


def check_arg(args: argparse.Namespace, dest: str, lo: float | None = None,
              hi: float | None = None, *, integer: bool = False, lo_open: bool = False,
              unit: str = "") -> Any:
    """Check the option ``dest`` (when given) against its documented limits; returns it.

    Raises
    ------
    InputError
        ``"--flag VALUE: expected a number of m >= 0 and <= 10000"``.
    """
    value = getattr(args, dest, None)
    if value is None:
        return None
    flag = "--" + dest.replace("_", "-")
    return check_number(value, flag, lo, hi, integer=integer, lo_open=lo_open, unit=unit)


def check_plan_args(args: argparse.Namespace) -> None:
    """The numbers `utm plan` and `utm simulate` take, against the limits of
    :mod:`utm_toolkit.io.limits`, before anything is loaded."""
    check_arg(args, "margin", 0.0, MAX_MARGIN_M, unit="m")
    check_arg(args, "time_budget", 0.0, MAX_TIME_BUDGET_S, lo_open=True, unit="s")
    check_arg(args, "seed", 0, MAX_SEED, integer=True)
    check_arg(args, "resolution", MIN_RESOLUTION_M, MAX_RESOLUTION_M, unit="m")
    # --reduce and --paper-inflation are planner options: the planner's option specs check
    # them, and the grid estimates (reduce) or clamps (inflation) what they cost.


def source_options(args: argparse.Namespace) -> dict[str, Any]:
    """The load options a command's arguments give (those it has)."""
    from ..geometry.georef import parse_bbox

    text = getattr(args, "origin", None)
    # The loader checks the origin's length (a map_server [x, y, yaw] origin is accepted).
    origin = parse_numbers(text, "--origin", "X,Y in metres") if text else None
    bbox = getattr(args, "bbox", None)
    return {"resolution_m": getattr(args, "resolution", None), "origin": origin,
            "levels": getattr(args, "levels", None),
            "bbox": parse_bbox(bbox) if bbox else None,
            "level_height_m": getattr(args, "level_height", None),
            "default_height_m": getattr(args, "default_height", None)}


def load_source(args: argparse.Namespace, src: str | None = None) -> Source:
    """The ``--world`` source (default: the paper's maps), or ``src``, loaded through the
    world-loader registry with the load options the command has."""
    from ..geometry.loaders import load_source as load
    from ..paper import paper_maps_dir

    if src is None:
        src = args.world or getattr(args, "maps", None) or str(paper_maps_dir())
    return load(src, **source_options(args))


def split_option(item: str) -> tuple[str, str] | None:
    """``"max-time=2"`` -> ``("max_time", "2")``; None when it is not KEY=VALUE."""
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        return None
    return key.strip().replace("-", "_"), value.strip()


def planner_options(args: argparse.Namespace) -> dict[str, Any]:
    """Options for the planner from the dedicated flags and ``-o KEY=VALUE``."""
    opts: dict[str, Any] = {}
    for flag in GRID_OPTION_FLAGS:
        v = getattr(args, flag, None)
        if v is not None:
            opts[flag] = v
    for item in args.option:
        kv = split_option(item)
        if kv is None:
            raise InputError(f"--option {item!r}: expected KEY=VALUE")
        opts[kv[0]] = kv[1]
    return opts


def run_plan_from_args(args: argparse.Namespace) -> tuple[PlanResult, Problem]:
    """Plan (and certify) from parsed `utm plan` arguments: ``(PlanResult, Problem)``."""
    from ..errors import InvalidEndpointError
    from ..planners.base import Airspace, Problem, Status, parse_point
    from ..planners.registry import make_planner
    from ..planners.run import plan

    check_plan_args(args)
    start = parse_point(args.start, "--start")
    goal = parse_point(args.goal, "--goal")
    opts = planner_options(args)
    res = getattr(args, "resolution", None)
    grid_planner = is_grid_planner(args.planner)
    res_option = resolution_option(args.planner)
    if res is not None and res_option is not None:
        opts.setdefault(res_option, res)
    planner = make_planner(args.planner, **opts)
    airspace = Airspace.parse(args.airspace)  # before the (slow) world load
    timed = timed_args(args)
    timing = None if timed is None else route_timing(getattr(args, "vehicle", "ardrone2"),
                                                     getattr(args, "cruise_speed", None))
    source = load_source(args)
    if grid_planner:
        check_grid_resolution(source, res)
    margin = 0.0 if args.margin is None else args.margin
    if getattr(args, "geojson", None) and (source.world is None or source.world.georef is None):
        from ..geometry.export import _need_georef

        _need_georef(source.world or source.grid, "--geojson")  # type: ignore[arg-type]
    problem = Problem(start, goal, grid=source.grid, world=source.world,
                      margin_m=margin, regulation=args.regulation,
                      time_budget_s=args.time_budget, seed=args.seed, airspace=airspace)
    if timed is None:
        result = plan(problem, planner, smooth=args.smooth)
    else:
        from ..planners.timed import plan_timed

        assert timing is not None
        cs = timed["constraints"]
        if cs is not None:
            if source.world is None:
                raise InputError(f"--constraints needs a world with buildings; {source.name} "
                                 "is an occupancy grid only")
            cs = cs.place(source.world)
            args.constraint_set = cs  # the viewers draw it
        result = plan_timed(problem, cs, timed["depart"], timing, planner, smooth=args.smooth,
                            authorised=timed["authorised"], max_wait_s=timed["max_wait"])
    if result.status in (Status.INVALID_START, Status.INVALID_GOAL):
        # a start or goal that cannot be planned from is bad input: one line, exit 2
        raise InvalidEndpointError(result.status.value.removeprefix("invalid_"),
                                   result.message)
    return result, problem


def add_engine_arguments(p: argparse.ArgumentParser, default: str = "one per core") -> None:
    """``--workers N`` and ``--scheduler ADDR``: run on the study engine (`utm sweep`,
    `utm compare`); see :mod:`utm_toolkit.studies.engine`."""
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"local worker processes on 127.0.0.1 (default: {default})")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT",
                   help="use the running Dask cluster of this scheduler instead (start one "
                        "with `dask scheduler --host 127.0.0.1` and `dask worker ADDR`)")


def check_grid_resolution(source: Any, res: float | None) -> None:
    """``--resolution`` against a grid source's own cell size (a map stack or .npy grid keeps
    its cells: a different value is refused, not resampled)."""
    if res is not None and source.grid is not None and \
            abs(source.grid.resolution - res) > 1e-9:
        raise InputError(f"--resolution {res:g}: {source.name} is a grid of "
                         f"{source.grid.resolution:g} m cells (its own metadata); omit "
                         "--resolution or give that value")


def resolution_option(name: str) -> str | None:
    """The option of planner ``name`` that ``--resolution`` sets: a grid planner's cell size
    (``resolution_m``), an OMPL planner's lattice cell size (``lattice_resolution_m``, used
    by its lattice validity), or None."""
    from ..planners.registry import get_planner_class

    if is_grid_planner(name):
        return "resolution_m"
    try:
        cls = get_planner_class(name)
    except Exception:  # an unknown name: make_planner reports it
        return None
    names = {o.name for o in getattr(cls, "options", ())}
    return "lattice_resolution_m" if "lattice_resolution_m" in names else None


def is_grid_planner(name: str) -> bool:
    """Whether the planner ``name`` rasterises the world (``--resolution`` is its cell size)."""
    from ..planners.grid import GridPlanner
    from ..planners.registry import get_planner_class

    try:
        cls = get_planner_class(name)
    except Exception:  # an unknown name: make_planner reports it
        return False
    return isinstance(cls, type) and issubclass(cls, GridPlanner)
