"""`utm plan` (plan one route) and `utm planners` (list the registered planners)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from ._common import add_plan_arguments, run_plan_from_args


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm plan` and `utm planners`."""
    p = sub.add_parser("plan", help="plan one route", description="Plan one route.")
    add_plan_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--geojson", metavar="FILE", help="also write the route as GeoJSON "
                   "(WGS84 [lon, lat, z]; needs a georeferenced world, e.g. OpenStreetMap)")
    p.add_argument("--view", action="store_true", help="show the result in the browser")
    p.add_argument("--vehicle", default="ardrone2", metavar="NAME|FILE",
                   help="timed routes (--depart, --constraints): the vehicle whose speed "
                   "profile times the route (default ardrone2)")
    p.add_argument("--cruise-speed", type=float, default=None, metavar="M_S",
                   help="timed routes: horizontal cruise speed (m/s), default the vehicle's")
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser("planners", help="list registered planners")
    p.add_argument("--json", action="store_true")
    p.add_argument("-v", "--verbose", action="store_true", help="show each planner's options")
    p.set_defaults(func=_cmd_planners)


def _cmd_plan(args: argparse.Namespace) -> int:
    if args.geojson is not None:
        from ..io.outputs import check_output_file

        check_output_file(args.geojson, "--geojson", create_parent=True)  # before planning
    result, problem = run_plan_from_args(args)
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
    else:
        print(format_result(result))
    if args.geojson is not None:
        from ..geometry.export import _need_georef, write_route_geojson

        assert problem.world is not None
        georef = _need_georef(problem.world, "--geojson")
        out = write_route_geojson(args.geojson, result.to_json(), georef)
        print(f"route GeoJSON: {out}", file=sys.stderr)
    if getattr(args, "view", False):
        from ..viz import show

        where = show(world=problem.world, grid=problem.grid, routes=[result],
                     margin_m=problem.margin_m, serve=True,
                     constraints=getattr(args, "constraint_set", None))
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
    timing = r.info.get("timing") if isinstance(r.info, dict) else None
    if timing:
        cons = r.info.get("constraints") or {}
        mode = f" ({cons['mode']})" if cons.get("mode") else ""
        lines.append(f"timing    take-off {timing['takeoff_s']:.2f} s, arrival "
                     f"{timing['arrival_s']:.2f} s{mode}; ground wait "
                     f"{timing['ground_wait_s']:.2f} s, hover {timing['hover_s']:.2f} s")
    if cons_ := (r.info.get("constraints") if isinstance(r.info, dict) else None):
        lines.append(f"constraints {len(cons_.get('considered', []))} restricting, avoided "
                     f"{', '.join(cons_.get('avoided', [])) or 'none'}; "
                     f"{cons_.get('intrusions', 0)} intrusions (exact 4D check)")
    if r.waypoints:
        lines.append(f"waypoints {len(r.waypoints)}:")
        times = r.times_s or (None,) * len(r.waypoints)
        lines += [f"  ({x:9.2f}, {y:9.2f}, {z:7.2f})" + ("" if t is None else f"  t {t:9.2f} s")
                  for (x, y, z), t in zip(r.waypoints, times, strict=True)]
    return "\n".join(lines)


def _cmd_planners(args: argparse.Namespace) -> int:
    from ..planners.registry import available, registry_problems

    entries = available()
    if args.json:
        print(json.dumps([
            {"name": e.name, "distribution": e.distribution, "version": e.version,
             "summary": e.cls.summary, "specs": _specs_json(e.specs),
             "options": [{"name": o.name, "type": o.type.__name__, "default": o.default,
                          "doc": o.doc} for o in e.cls.options]}
            for e in entries.values()]))
        return 0
    width = max((len(n) for n in entries), default=8)
    for e in entries.values():
        summ = e.cls.summary or (e.cls.__doc__ or "").strip().split("\n")[0]
        print(f"{e.name:<{width}}  {e.distribution} {e.version}  {summ}")
        if args.verbose:
            sp = e.specs
            print(f"{'':<{width}}    specs: deterministic={sp.deterministic}, optimal="
                  f"{sp.optimal}, complete={sp.complete}, airspaces="
                  f"{','.join(sorted(sp.airspaces))}, needs_world={sp.needs_world}")
            for o in e.cls.options:
                print(f"{'':<{width}}    {o.name} ({o.type.__name__}, default {o.default!r}): "
                      f"{o.doc}")
    from ..planners.ompl import ompl_unavailable_reason

    reason = ompl_unavailable_reason()
    if reason:
        print(f"(OMPL planners unavailable: {reason})")
    for prob in registry_problems():
        print(f"skipped {prob.entry_point} from {prob.distribution}: {prob.reason}")
    return 0


def _specs_json(specs: Any) -> dict[str, Any]:
    return {"deterministic": specs.deterministic, "optimal": specs.optimal,
            "complete": specs.complete, "airspaces": sorted(specs.airspaces),
            "needs_world": specs.needs_world}
