"""The planner contract, checked for every planner in the registry (built-in, OMPL, plugins)
and for the two templates of ``planners/_template.py`` (registered in-process here).

Each planner gets the same box worlds (a World; grid planners rasterise it themselves):
a solvable one, and one whose goal is walled in up to the ceiling. What is expected of a
planner comes from its declared :class:`PlannerSpecs` (completeness, determinism), not from a
list of names here: a planner that promises no completeness (``complete="none"``, such as the
straight-route template) is held to the solvable world without the wall, whose straight
route is free. Routes are checked with python-fcl objects built in this file, not with
the toolkit's own clearance code.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import cache, lru_cache

import numpy as np
import pytest

from tests.contract import bad_values, fcl_clearance, registered
from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.geometry.derived import clear as clear_derived
from utm_toolkit.geometry.world import World
from utm_toolkit.planners._template import DijkstraGrid, DirectRoute
from utm_toolkit.planners.base import NO_PATH, SOLVED, TIMEOUT, PlannerSpecs, PlanResult, Problem
from utm_toolkit.planners.registry import available, registry
from utm_toolkit.planners.run import plan

TEMPLATES = (DirectRoute, DijkstraGrid)
NAMES = sorted({*available(), *(c.name for c in TEMPLATES)})
MARGIN = 2.0
BOUNDS = (0.0, 0.0, 0.0, 100.0, 100.0, 60.0)
LEVELS = (20.0, 40.0)
START = (10.0, 20.0, 0.0)
GOAL = (85.0, 50.0, 0.0)


@pytest.fixture(autouse=True)
def _templates_registered() -> Iterator[None]:
    yield from registered(registry, TEMPLATES)


@lru_cache(maxsize=1)
def solvable_world() -> World:
    # A wall between start and goal, open to the north (and below the ceiling).
    return World.from_boxes(SOLVABLE_BOXES, bounds=BOUNDS, levels=LEVELS)


@lru_cache(maxsize=1)
def open_world() -> World:
    # The same without the wall: the straight route at any level is free.
    return World.from_boxes(OPEN_BOXES, bounds=BOUNDS, levels=LEVELS)


def world_for(name: str) -> tuple[World, list[tuple[float, ...]]]:
    """The solvable world planner ``name`` is held to (by its specs), and its boxes."""
    if available()[name].cls.specs.complete == "none":
        return open_world(), OPEN_BOXES
    return solvable_world(), SOLVABLE_BOXES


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
    return plan(problem(world_for(name)[0], budget=60.0), name)


SOLVABLE_BOXES = [(40, 0, 0, 60, 70, 50), (20, 80, 0, 30, 90, 30)]
OPEN_BOXES = SOLVABLE_BOXES[1:]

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
    clearance = fcl_clearance(world_for(name)[1], r.path)  # independent of the toolkit's code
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
    first = cls().plan(problem(world_for(name)[0], budget=60.0))
    clear_derived()
    solvable_world.cache_clear()
    open_world.cache_clear()
    other = cls()
    other.plan(problem(world_for(name)[0], seed=11, budget=60.0))
    again = other.plan(problem(world_for(name)[0], budget=60.0))
    assert again.status == first.status == SOLVED, (first.message, again.message)
    assert again.waypoints == first.waypoints


@pytest.mark.parametrize("name", NAMES)
def test_options_validated(name: str) -> None:
    cls = available()[name].cls
    prob = problem(solvable_world())
    with pytest.raises(UnknownNameError):
        plan(prob, name, no_such_option=1)
    checked = 0
    for opt in cls.options:
        for value in bad_values(opt):
            with pytest.raises(InputError):
                plan(prob, name, **{opt.name: value})
            checked += 1
    assert checked > 0 or not cls.options
