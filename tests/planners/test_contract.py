"""The planner contract, checked for every planner in the registry (built-in, OMPL, plugins).

Each planner gets the same box worlds (a World; grid planners rasterise it themselves):
a solvable one, and one whose goal is walled in up to the ceiling. Routes are checked
independently of the planner with the World's exact clearance queries.
"""

from __future__ import annotations

import math
from functools import cache, lru_cache

import numpy as np
import pytest

from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.geometry.world import World
from utm_toolkit.planners.base import NO_PATH, SOLVED, TIMEOUT, PlanResult, Problem
from utm_toolkit.planners.registry import available
from utm_toolkit.planners.run import plan

NAMES = sorted(available())
MARGIN = 2.0
BOUNDS = (0.0, 0.0, 0.0, 100.0, 100.0, 60.0)
LEVELS = (20.0, 40.0)
START = (10.0, 20.0, 0.0)
GOAL = (85.0, 50.0, 0.0)


@lru_cache(maxsize=1)
def solvable_world() -> World:
    # A wall between start and goal, open to the north (and below the ceiling).
    return World.from_boxes([(40, 0, 0, 60, 70, 50), (20, 80, 0, 30, 90, 30)],
                            bounds=BOUNDS, levels=LEVELS)


@lru_cache(maxsize=1)
def walled_world() -> World:
    # The same wall plus a closed ring around the goal, as tall as the ceiling.
    ring = [(75, 40, 0, 95, 42, 60), (75, 58, 0, 95, 60, 60),
            (75, 40, 0, 77, 60, 60), (93, 40, 0, 95, 60, 60)]
    return World.from_boxes([(40, 0, 0, 60, 70, 50), *ring], bounds=BOUNDS, levels=LEVELS)


def problem(world: World, seed: int = 3, budget: float = 3.0) -> Problem:
    return Problem(start=START, goal=GOAL, world=world, margin_m=MARGIN,
                   time_budget_s=budget, seed=seed)


@cache
def solved(name: str) -> PlanResult:
    return plan(problem(solvable_world()), name)


def test_registry_lists_planners() -> None:
    from utm_toolkit.planners.ompl_rrt import available_planners

    assert {"astar2d", "astar3d"} <= set(NAMES), NAMES
    assert {c.name for c in available_planners()} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_solves_small_world(name: str) -> None:
    r = solved(name)
    assert r.status == SOLVED, r.message
    assert r.planner == name
    p = r.path
    assert np.allclose(p[0], START) and np.allclose(p[-1], GOAL)
    # Length is the contract's: sum of segment lengths, at least the straight line.
    seg = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
    assert r.length_m == pytest.approx(seg, rel=1e-9, abs=1e-6)
    assert r.length_m >= math.dist(START, GOAL) - 1e-9
    assert r.time_ms >= 0
    assert r.expansions is None or r.expansions > 0


@pytest.mark.parametrize("name", NAMES)
def test_route_is_certified(name: str) -> None:
    r = solved(name)
    assert r.status == SOLVED, r.message
    clearance = solvable_world().route_clearance(r.path)  # independent exact check
    assert clearance >= MARGIN - 1e-7
    assert r.min_clearance_m is not None
    assert r.min_clearance_m == pytest.approx(clearance, abs=1e-6)


@pytest.mark.parametrize("name", NAMES)
def test_walled_in_goal(name: str) -> None:
    r = plan(problem(walled_world(), budget=1.0), name)
    sampling = name not in ("astar2d", "astar3d", "thetastar", "lazythetastar")
    allowed = (NO_PATH, TIMEOUT) if sampling else (NO_PATH,)
    assert r.status in allowed, (r.status, r.message)
    assert not r.solved


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_route(name: str) -> None:
    cls = available()[name].cls
    if not getattr(cls, "deterministic", True):
        pytest.skip(f"{name} is declared non-deterministic (multi-threaded roadmap)")
    # A generous time budget: a reproducible run ends on its own (first solution or work
    # budget), and a loaded CI machine must not turn it into a time-limited run.
    first = plan(problem(solvable_world(), budget=60.0), name)
    again = plan(problem(solvable_world(), budget=60.0), name)
    assert again.status == first.status == SOLVED, (first.message, again.message)
    assert again.waypoints == first.waypoints


def _bad_values(opt) -> list[object]:  # type: ignore[no-untyped-def]
    bad: list[object] = []
    if opt.type is bool:
        bad.append("perhaps")
    elif opt.type in (int, float):
        bad.append("not-a-number")
        if opt.min is not None:
            bad.append(opt.min - 1)
        if opt.max is not None:
            bad.append(opt.max + 1)
        if opt.type is int:
            bad.append(1.5)
    elif opt.type is str:
        bad.append(12)
        if opt.choices:
            bad.append("no-such-choice")
    return bad


@pytest.mark.parametrize("name", NAMES)
def test_options_validated(name: str) -> None:
    cls = available()[name].cls
    prob = problem(solvable_world())
    with pytest.raises(UnknownNameError):
        plan(prob, name, no_such_option=1)
    checked = 0
    for opt in cls.options:
        for value in _bad_values(opt):
            with pytest.raises(InputError):
                plan(prob, name, **{opt.name: value})
            checked += 1
    assert checked > 0 or not cls.options
