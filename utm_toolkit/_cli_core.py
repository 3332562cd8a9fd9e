"""`utm plan`, `utm planners`, `utm reproduce-paper` (see cli.py). Handlers return the exit
status; everything they do is a call into the API."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from .errors import InputError

GRID_OPTION_FLAGS = ("heuristic", "paper_inflation", "reduce", "corner_cutting")


def add_plan_arguments(p: argparse.ArgumentParser) -> None:
    """The options shared by `utm plan` and `utm simulate`."""
    p.add_argument("--world", metavar="SRC",
                   help="map directory, .npy grid, SDF .world file or city:SEED[:SIZE_M] "
                        "(default: the paper's maps)")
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
    p.add_argument("--resolution", type=float, help=".npy grids: cell size (m)")
    p.add_argument("--origin", metavar="X,Y", help=".npy grids: world position of cell (0,0)")
    p.add_argument("--levels", metavar="A:B:STEP|A,B,..", help=".npy grids: level altitudes (m)")


def load_source(args: argparse.Namespace) -> tuple[Any, Any]:
    """``(grid, world)`` for the ``--world`` source; either may be None."""
    from .paper import paper_maps_dir

    src = args.world or getattr(args, "maps", None) or str(paper_maps_dir())
    p = Path(src)
    if not src.startswith("city:") and not p.exists():
        raise InputError(f"--world {src!r}: no such file or directory")
    is_grid = p.is_dir() or p.suffix in (".npy", ".yaml", ".yml")
    if is_grid:
        from .geometry.occupancy import load_grid

        origin = None
        if args.origin:
            try:
                origin = tuple(float(v) for v in args.origin.split(","))
            except ValueError:
                raise InputError(f"--origin {args.origin!r}: expected X,Y in metres") from None
        grid = load_grid(p, resolution=args.resolution, origin=origin, levels=args.levels)
        world = None
        try:
            from .geometry.world import world_from_grid  # geometry issue
        except ImportError:
            world_from_grid = None  # type: ignore[assignment]
        if world_from_grid is not None:
            world = world_from_grid(grid)
        return grid, world
    try:
        from .geometry.world import load_world
    except ImportError:
        raise InputError(f"--world {src!r}: not a map directory or .npy grid") from None
    return None, load_world(src)


def planner_options(args: argparse.Namespace) -> dict[str, Any]:
    """Options for the planner from the dedicated flags and ``-o KEY=VALUE``."""
    opts: dict[str, Any] = {}
    for flag in GRID_OPTION_FLAGS:
        v = getattr(args, flag, None)
        if v is not None:
            opts[flag] = v
    for item in args.option:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise InputError(f"--option {item!r}: expected KEY=VALUE")
        opts[key.strip().replace("-", "_")] = value.strip()
    return opts


def run_plan_from_args(args: argparse.Namespace) -> tuple[Any, Any]:
    """Plan (and certify) from parsed `utm plan` arguments: ``(PlanResult, Problem)``."""
    from .planners.base import Problem
    from .planners.registry import make_planner
    from .planners.run import plan

    planner = make_planner(args.planner, **planner_options(args))
    grid, world = load_source(args)
    margin = 0.0 if args.margin is None else args.margin
    if args.margin is not None and not (math.isfinite(args.margin) and args.margin >= 0):
        raise InputError(f"--margin {args.margin}: expected a finite number of metres >= 0")
    if args.time_budget is not None and not args.time_budget > 0:
        raise InputError(f"--time-budget {args.time_budget}: expected a number of seconds > 0")
    problem = Problem(args.start, args.goal, grid=grid, world=world, margin_m=margin,
                      regulation=args.regulation, time_budget_s=args.time_budget,
                      seed=args.seed)
    return plan(problem, planner), problem


def _cmd_plan(args: argparse.Namespace) -> int:
    result, problem = run_plan_from_args(args)
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
    else:
        print(format_result(result))
    if getattr(args, "view", False):
        from .viz import show

        where = show(world=problem.world, grid=problem.grid, routes=[result],
                     margin_m=problem.margin_m, serve=True)
        print(f"view: {where}", file=sys.stderr)
    return 0


def format_result(r: Any) -> str:
    """Plain-text summary of a PlanResult."""
    lines = [f"planner   {r.planner}", f"status    {r.status}"]
    if r.solved:
        lines.append(f"length    {r.length_m:.2f} m")
    lines.append(f"time      {r.time_ms:.3f} ms (planning)")
    if r.expansions is not None:
        lines.append(f"expanded  {r.expansions} nodes")
    lines.append(f"margin    {r.margin_m:g} m")
    if r.min_clearance_m is not None:
        lines.append(f"clearance {r.min_clearance_m:.2f} m (measured minimum)")
    if r.message:
        lines.append(f"note      {r.message}")
    if r.waypoints:
        lines.append(f"waypoints {len(r.waypoints)}:")
        lines += [f"  ({x:9.2f}, {y:9.2f}, {z:7.2f})" for x, y, z in r.waypoints]
    return "\n".join(lines)


def _cmd_planners(args: argparse.Namespace) -> int:
    from .planners.registry import available, registry_problems

    entries = available()
    if args.json:
        print(json.dumps([
            {"name": e.name, "distribution": e.distribution, "version": e.version,
             "summary": getattr(e.cls, "summary", ""),
             "options": [{"name": o.name, "type": o.type.__name__, "default": o.default,
                          "doc": o.doc} for o in getattr(e.cls, "options", ())]}
            for e in entries.values()]))
        return 0
    width = max((len(n) for n in entries), default=8)
    for e in entries.values():
        summ = getattr(e.cls, "summary", "") or (e.cls.__doc__ or "").strip().split("\n")[0]
        print(f"{e.name:<{width}}  {e.distribution} {e.version}  {summ}")
        if args.verbose:
            for o in getattr(e.cls, "options", ()):
                print(f"{'':<{width}}    {o.name} ({o.type.__name__}, default {o.default!r}): "
                      f"{o.doc}")
    try:
        from .planners.ompl_rrt import ompl_unavailable_reason  # issue 4
    except ImportError:
        ompl_unavailable_reason = None  # type: ignore[assignment]
    if ompl_unavailable_reason is not None:
        reason = ompl_unavailable_reason()
        if reason:
            print(f"(OMPL planners unavailable: {reason})")
    for prob in registry_problems():
        print(f"skipped {prob.entry_point} from {prob.distribution}: {prob.reason}")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from .paper import PAPER_GOALS, format_tables, parse_goals, reproduce_paper, write_figures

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


def add(sub: argparse._SubParsersAction) -> None:
    """Register the core subcommands."""
    p = sub.add_parser("plan", help="plan one route", description="Plan one route.")
    add_plan_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--view", action="store_true", help="show the result in the browser")
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("planners", help="list registered planners")
    p.add_argument("--json", action="store_true")
    p.add_argument("-v", "--verbose", action="store_true", help="show each planner's options")
    p.set_defaults(func=_cmd_planners)

    p = sub.add_parser("reproduce-paper", help="run the paper's protocol and print its tables")
    p.add_argument("--maps", metavar="DIR", help="the paper's map directory (default: shipped)")
    p.add_argument("--goals", metavar="A,B;A,B", help="goals (row, column) on the 40x40 grid")
    p.add_argument("--repeats", type=int, default=5, help="timing repeats per query (median)")
    p.add_argument("--figures", metavar="DIR", help="write the paper's figures as PNG here")
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.set_defaults(func=_cmd_reproduce)
