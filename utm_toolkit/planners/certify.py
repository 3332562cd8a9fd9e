"""Certification: measure a route's exact clearance against the World and enforce margins.

Every segment of the route counts, including the vertical take-off and landing columns
(and the hop from ``problem.start`` to the first waypoint, or from the last to
``problem.goal``, when the planner left them out). Distances are 3D to the buildings'
surfaces, so roofs count. With a regulation profile each building has its own margin and the
check is ``d_i >= margin_i`` per building; elements the profile makes no-fly zones are
checked as columns from their base to the ceiling (they may not be overflown).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import SOLVED, PlanResult, Problem

#: Slack (m) for floating-point round-off when a route runs exactly at its margin.
TOL_M = 1e-7


def route_points(result: PlanResult, problem: Problem) -> np.ndarray:
    """The route as flown: waypoints, with start and goal added when they are missing."""
    p = result.path
    if len(p) == 0:
        return p
    s, g = np.asarray(problem.start, float), np.asarray(problem.goal, float)
    if np.linalg.norm(p[0] - s) > 1e-9:
        p = np.vstack([s, p])
    if np.linalg.norm(p[-1] - g) > 1e-9:
        p = np.vstack([p, g])
    return p


def certify(result: PlanResult, problem: Problem) -> PlanResult:
    """Measure ``result``'s minimum clearance against ``problem.world`` and reject a solved
    route that comes closer to a building than its margin.

    Returns
    -------
    PlanResult
        With ``min_clearance_m`` set (m, the exact minimum over the whole route) and
        ``info['certification']``; a violating solved route gets status ``"no_path"`` and a
        message naming the building, the measured clearance and the margin.
    """
    world = problem.world
    if world is None or not result.waypoints:
        return result
    pts = route_points(result, problem)
    if len(world.buildings) == 0:
        info = dict(result.info)
        info["certification"] = {"passed": True, "buildings": 0}
        return dataclasses.replace(result, min_clearance_m=math.inf, info=info)
    clearance = world.route_clearance(pts)
    margins = world.building_margins(problem.margin_m, problem.regulation)
    cert: dict[str, object] = {"margin_min_m": float(margins.min()),
                               "margin_max_m": float(margins.max())}
    if problem.regulation:
        cert["regulation"] = str(problem.regulation)
    worst: tuple[float, int, float] | None = None  # (shortfall, building, distance)
    if np.all(margins == margins[0]):
        if clearance < margins[0] - TOL_M:
            d_seg, idx = world.segments_clearance(pts[:-1], pts[1:], return_index=True)
            k = int(np.argmin(d_seg))
            worst = (margins[0] - clearance, int(idx[k]), clearance)
    else:
        d = world.route_building_clearance(pts, cutoff_m=float(margins.max()) + 1.0)
        short = margins - d
        j = int(np.argmax(short))
        if short[j] > TOL_M:
            worst = (float(short[j]), j, float(d[j]))
    nofly = _no_fly_violation(world, problem, pts)
    if nofly is not None and worst is None:
        worst = nofly
    info = dict(result.info)
    cert["passed"] = worst is None
    if worst is None or result.status != SOLVED:
        info["certification"] = cert
        return dataclasses.replace(result, min_clearance_m=float(clearance), info=info)
    _, j, dist = worst
    b = world.buildings[j]
    cert.update(building=b.name, kind=b.kind, clearance_m=dist, margin_m=float(margins[j]))
    info["certification"] = cert
    what = ("overflies no-fly element" if worst is nofly else
            f"comes within {dist:.3f} m of")
    msg = (f"route rejected by certification: it {what} {b.kind} {b.name!r} "
           f"(margin {margins[j]:g} m); measured minimum clearance {clearance:.3f} m")
    return dataclasses.replace(result, status="no_path", min_clearance_m=float(clearance),
                               message=msg, info=info)


def _no_fly_violation(world, problem: Problem, pts: np.ndarray):  # type: ignore[no-untyped-def]
    """(shortfall, building, distance) for the first no-fly element the route overflies."""
    if not problem.regulation:
        return None
    from ..geometry.regulations import get_profile

    prof = get_profile(problem.regulation)
    mask = [prof.is_no_fly(b.kind) for b in world.buildings]
    if not any(mask):
        return None
    from ..geometry.world import no_fly_columns

    cols = no_fly_columns(world, [int(i) for i in np.flatnonzero(mask)])
    d = cols.route_building_clearance(pts, cutoff_m=1.0)
    j = int(np.argmin(d))
    if d[j] < -TOL_M:  # strictly inside the column: flying over (or through) it
        return (float(-d[j]), int(np.flatnonzero(mask)[j]), float(d[j]))
    return None
