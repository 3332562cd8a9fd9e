"""The planner contract, checked for every planner in the registry (built-in, OMPL, plugins).

Each planner gets the same box worlds (a World; grid planners rasterise it themselves):
a solvable one, and one whose goal is walled in up to the ceiling. What is expected of a
planner comes from its declared :class:`PlannerSpecs` (completeness, determinism), not from a
list of names here. Routes are checked with python-fcl objects built in this file, not with
the toolkit's own clearance code.
"""

from __future__ import annotations

import math
from functools import cache, lru_cache

import numpy as np
import pytest

from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.geometry.derived import clear as clear_derived
from utm_toolkit.geometry.world import World
from utm_toolkit.planners.base import NO_PATH, SOLVED, TIMEOUT, PlannerSpecs, PlanResult, Problem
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
    return World.from_boxes(SOLVABLE_BOXES, bounds=BOUNDS, levels=LEVELS)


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
    # a generous cap: the optimising planners stop on their work budget well before it
    # (AORRTC in about 0.7 s here), and a loaded CI machine must not turn that into a timeout
    return plan(problem(solvable_world(), budget=60.0), name)


def fcl_clearance(boxes: list[tuple[float, ...]], route: np.ndarray) -> float:
    """Minimum distance (m) of a polyline to axis-aligned boxes (xmin, ymin, zmin, xmax, ymax,
    zmax), with python-fcl objects made here: each segment a capsule of radius ~0."""
    import fcl

    objs = []
    for b in boxes:
        lo, hi = np.asarray(b[:3], float), np.asarray(b[3:], float)
        objs.append(fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform((lo + hi) / 2)))
    best = math.inf
    for a, c in zip(route[:-1], route[1:], strict=True):
        d = c - a
        length = float(np.linalg.norm(d))
        if length < 1e-12:
            seg = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform(a))
        else:
            z = d / length
            h = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
            x = np.cross(h, z)
            x /= np.linalg.norm(x)
            rot = np.stack([x, np.cross(z, x), z], axis=1)
            seg = fcl.CollisionObject(fcl.Capsule(1e-9, length), fcl.Transform(rot, (a + c) / 2))
        for o in objs:
            best = min(best, fcl.distance(o, seg, fcl.DistanceRequest(), fcl.DistanceResult()))
    return best


SOLVABLE_BOXES = [(40, 0, 0, 60, 70, 50), (20, 80, 0, 30, 90, 30)]

def test_registry_lists_planners() -> None:
    from utm_toolkit.planners.ompl import available_planners

    assert {"astar2d", "astar3d"} <= set(NAMES), NAMES
    assert {c.name for c in available_planners()} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_declares_its_capabilities(name: str) -> None:
    cls = available()[name].cls
    assert isinstance(cls.specs, PlannerSpecs)
    assert cls.specs.airspaces, name
    for meth in ("prepare", "plan", "clear"):
        assert callable(getattr(cls, meth))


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
    clearance = fcl_clearance(SOLVABLE_BOXES, r.path)  # independent of the toolkit's code
    assert clearance >= MARGIN - 1e-6
    assert r.min_clearance_m is not None
    assert r.min_clearance_m == pytest.approx(clearance, abs=1e-5)


@pytest.mark.parametrize("name", NAMES)
def test_walled_in_goal(name: str) -> None:
    r = plan(problem(walled_world(), budget=1.0), name)
    # a resolution-complete planner proves it; a probabilistic one may run out of time
    complete = available()[name].cls.specs.complete == "resolution"
    allowed = (NO_PATH,) if complete else (NO_PATH, TIMEOUT)
    assert r.status in allowed, (r.status, r.message)
    assert not r.solved


@pytest.mark.parametrize("name", NAMES)
def test_same_seed_same_route(name: str) -> None:
    cls = available()[name].cls
    if not cls.specs.deterministic:
        pytest.skip(f"{name} is declared non-deterministic (multi-threaded roadmap)")
    # A generous time budget: a reproducible run ends on its own (first solution or work
    # budget), and a loaded CI machine must not turn it into a time-limited run. Fresh
    # instances on fresh worlds (nothing prepared), then a third run with everything
    # prepared and another seed in between: the route depends on the problem and seed only.
    first = cls().plan(problem(solvable_world(), budget=60.0))
    clear_derived()
    solvable_world.cache_clear()
    other = cls()
    other.plan(problem(solvable_world(), seed=11, budget=60.0))
    again = other.plan(problem(solvable_world(), budget=60.0))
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
