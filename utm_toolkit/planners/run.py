"""Run a planner on a problem: instantiate from the registry, plan, certify the route."""

from __future__ import annotations

from typing import Any

from ..errors import InputError, PlanningError
from .base import Planner, PlanResult, Problem, Termination
from .registry import registry


def plan(problem: Problem, planner: str | Planner = "astar3d", *, smooth: bool = True,
         termination: Termination | None = None, **options: Any) -> PlanResult:
    """Plan ``problem`` with ``planner`` (a registered name, with ``options``, or an
    instance, already configured), until ``termination`` (default: the problem's time
    budget), shorten the route (``smooth``, see :mod:`.smooth`) and certify it.

    Preparation (rasters, distance fields) is cached on the problem's world or grid, so a new
    instance with the same settings reuses it; nothing is kept per instance.

    When the problem has a World, the route's exact minimum clearance is measured
    (``min_clearance_m``) and a route closer than its margin is not returned as solved.

    Raises
    ------
    UTMError
        For an unknown planner or option, options given with an instance, a planner that
        cannot honour the problem. A start or goal outside, in an obstacle or inside the
        margin is the status ``invalid_start`` / ``invalid_goal`` (a planner that raises
        instead raises here).

    Examples
    --------
    A 100 m square at 5 m cells with a wall in the middle, one flight level at 50 m:

    >>> import numpy as np
    >>> from utm_toolkit import OccupancyGrid, Problem, plan
    >>> data = np.zeros((1, 20, 20), dtype=bool)
    >>> data[0, 5:15, 8:12] = True
    >>> grid = OccupancyGrid(data, 5.0, (0.0, 0.0), (50.0,))
    >>> route = plan(Problem((2.5, 2.5, 0.0), (97.5, 97.5, 0.0), grid=grid), "astar2d")
    >>> route.status.value, round(route.length_m, 1)
    ('solved', 257.8)
    >>> route.waypoints[0], route.waypoints[-1]
    ((2.5, 2.5, 0.0), (97.5, 97.5, 0.0))
    """
    if isinstance(planner, str):
        inst = registry.make(planner, **options)
    elif options:
        raise InputError(
            f"options {sorted(options)} were given with a planner instance "
            f"({getattr(planner, 'name', planner)!r}); set them when constructing it")
    else:
        inst = planner
    if inst.specs.needs_world and problem.world is None:
        raise PlanningError(f"planner {inst.name!r} needs a world (buildings), not only an "
                            "occupancy grid")
    why = inst.specs.refuses(inst.name, problem.space)
    if why is not None:
        raise PlanningError(why)
    # a planner written before terminations takes the problem alone
    res = inst.plan(problem) if termination is None else inst.plan(problem, termination)
    return finish(res, problem, smooth and inst.specs.shortens)


def finish(result: PlanResult, problem: Problem, smooth: bool = True) -> PlanResult:
    """What every route goes through after its planner: shortening (when ``smooth`` and the
    problem has a world to certify shortcuts against) and certification."""
    if smooth:
        result = smooth_result(result, problem)
    return certify_result(result, problem)


def smooth_result(result: PlanResult, problem: Problem) -> PlanResult:
    """``result`` with its route shortened by exact-certified shortcuts (a solved route on a
    problem with a world; anything else unchanged). ``time_ms`` then includes the
    shortening; ``info['smoothing']`` has the raw length and its cost."""
    model = problem.clearance
    if model is None or not result.solved or len(result.waypoints) < 3:
        return result
    import dataclasses
    import time

    from ..geometry.freespace.lattice import grid_obstacles, known_lattices
    from .base import route_length
    from .certify import route_points
    from .smooth import shorten

    deadline = time.perf_counter() + 0.25 * problem.time_budget_s
    lattices = known_lattices(problem.world, problem.grid, model)
    # a World of the grid's own columns without a margin: its cells decide exactly
    columns = grid_obstacles(problem.world, problem.grid) if lattices and \
        model.max_margin_m == 0 else None
    pts, summary = shorten(route_points(result, problem), model, problem.space, deadline,
                           lattices, (problem.grid, columns)
                           if columns and problem.grid is not None else None)
    info = dict(result.info, smoothing=dict(summary, planner_ms=result.time_ms))
    return dataclasses.replace(result, waypoints=tuple(map(tuple, pts)),
                               length_m=route_length(pts), time_ms=result.time_ms + summary["ms"],
                               info=info)


def certify_result(result: PlanResult, problem: Problem) -> PlanResult:
    """Measure and enforce the margin on ``result`` (no-op without a world)."""
    if problem.world is None or not result.waypoints:
        return result
    from .certify import certify

    return certify(result, problem)
