"""Run a planner on a problem: instantiate from the registry, plan, certify the route."""

from __future__ import annotations

from collections import OrderedDict
from typing import Any

from .base import Planner, PlanResult, Problem
from .registry import make_planner


def plan(problem: Problem, planner: str | Planner = "astar3d", **options: Any) -> PlanResult:
    """Plan ``problem`` with ``planner`` (a registered name or an instance) and certify it.

    When the problem has a World, the route's exact minimum clearance is measured with FCL
    (``min_clearance_m``) and a route closer than its margin is not returned as solved.

    Raises
    ------
    UTMError
        For an unknown planner or option, or an ill-posed problem (start/goal outside, in an
        obstacle or inside the margin).
    """
    inst = _instance(planner, options) if isinstance(planner, str) else planner
    result = inst.plan(problem)
    return certify_result(result, problem)


_INSTANCES: OrderedDict[tuple, Planner] = OrderedDict()


def _instance(name: str, options: dict[str, Any]) -> Planner:
    """A planner by name and options, reused across calls: planners cache their prepared
    grids, so repeated queries on one world or grid skip the preparation."""
    try:
        key = (name, tuple(sorted(options.items())))
        hash(key)
    except TypeError:
        return make_planner(name, **options)
    inst = _INSTANCES.get(key)
    if inst is None:
        inst = _INSTANCES[key] = make_planner(name, **options)
        while len(_INSTANCES) > 8:
            _INSTANCES.popitem(last=False)
    return inst


def certify_result(result: PlanResult, problem: Problem) -> PlanResult:
    """Measure and enforce the margin on ``result`` (no-op without a world)."""
    if problem.world is None or not result.waypoints:
        return result
    from .certify import certify

    return certify(result, problem)
