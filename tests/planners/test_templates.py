"""The planner templates are complete planners: registered in-process (no pip), they plan
through the same `plan()` as the built-ins, and the grid template's costs equal grid A*'s."""

from __future__ import annotations

import math

import numpy as np
import pytest

from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.geometry.grid import OccupancyGrid
from utm_toolkit.geometry.world import World
from utm_toolkit.planners._template import DijkstraGrid, DirectRoute
from utm_toolkit.planners.base import NO_PATH, SOLVED, TIMEOUT, BasePlanner, Problem
from utm_toolkit.planners.registry import PlannerRegistry, registry
from utm_toolkit.planners.run import plan


@pytest.fixture()
def registered():  # type: ignore[no-untyped-def]
    registry.register(DirectRoute)
    registry.register(DijkstraGrid)
    yield
    registry.unregister("direct")
    registry.unregister("dijkstragrid")


def test_direct_route_through_plan(registered: None) -> None:
    w = World.from_boxes([(40, 0, 0, 60, 70, 50)], bounds=(0, 0, 0, 100, 100, 120),
                         levels=(60.0,))
    # over the 50 m wall at 60 m: 10 m above its roof, more than the 3 m margin
    r = plan(Problem((10, 20, 0), (90, 20, 0), world=w, margin_m=3.0), "direct")
    assert r.status == SOLVED and r.length_m == pytest.approx(80 + 2 * 60)
    assert r.certification is not None and r.certification.passed
    assert r.min_clearance_m == pytest.approx(10.0)
    low = plan(Problem((10, 20, 0), (90, 20, 0), world=w, margin_m=3.0, airspace="band:50,60"),
               "direct", cruise_altitude_m=52.0)  # 2 m over the roof: inside the 3 m margin
    assert low.status == NO_PATH and "breaks a margin" in low.message
    assert "direct" in registry and registry.get("direct").distribution.startswith("(")


def test_grid_template_equals_astar_costs(registered: None) -> None:
    rng = np.random.default_rng(7)
    occ = rng.random((2, 30, 30)) < 0.15
    occ[:, :2, :2] = occ[:, -2:, -2:] = False
    grid = OccupancyGrid(occ, 1.0, (0.0, 0.0), (30.0, 40.0))
    prob = Problem((0.5, 0.5, 0.0), (29.5, 29.5, 0.0), grid=grid, margin_m=0.3)
    mine = plan(prob, "dijkstragrid")
    ref = plan(prob, "astar2d", heuristic="octile")
    assert mine.status == ref.status
    if ref.solved:
        assert mine.length_m == pytest.approx(ref.length_m, abs=1e-9)
    assert plan(prob, "dijkstragrid", paper_inflation=0).status == \
        plan(prob, "astar2d", paper_inflation=0).status


def test_grid_template_honours_the_time_budget(registered: None) -> None:
    grid = OccupancyGrid(np.zeros((1, 300, 300), bool), 1.0, (0.0, 0.0), (30.0,))
    r = plan(Problem((0.5, 0.5, 0.0), (299.5, 299.5, 0.0), grid=grid, time_budget_s=1e-3),
             "dijkstragrid")
    assert r.status == TIMEOUT


def test_registry_refuses_non_planners_and_duplicates() -> None:
    reg = PlannerRegistry(group="utm_toolkit.no_such_group")

    class NoSpecs:
        name = "nospecs"
        options = ()

        def plan(self, problem: Problem) -> None: ...

    with pytest.raises(InputError, match="declares no `specs`"):
        reg.register(NoSpecs)
    reg.register(DirectRoute)
    with pytest.raises(InputError, match="already registered"):
        reg.register(DirectRoute)
    reg.register(DirectRoute, replace=True)
    assert list(reg.entries()) == ["direct"]
    reg.unregister("direct")
    with pytest.raises(UnknownNameError):
        reg.get("direct")


def test_options_with_an_instance_are_refused() -> None:
    w = World.from_boxes([(40, 0, 0, 60, 70, 50)], bounds=(0, 0, 0, 100, 100, 120),
                         levels=(60.0,))
    with pytest.raises(InputError, match="given with a planner instance"):
        plan(Problem((10, 20, 0), (90, 20, 0), world=w), DirectRoute(), cruise_altitude_m=70)


@pytest.mark.parametrize("name", ["astar2d", "astar3d"])
def test_astar_honours_the_time_budget(name: str) -> None:
    occ = np.zeros((3, 800, 800), bool)
    occ[:, 400, 5:] = True  # a wall: the search has to go round it
    grid = OccupancyGrid(occ, 1.0, (0.0, 0.0), (30.0, 40.0, 50.0))
    tiny = Problem((795.5, 790.5, 0.0), (795.5, 5.5, 0.0), grid=grid, time_budget_s=1e-4,
                   margin_m=0.0)
    from utm_toolkit.planners.registry import make_planner

    planner = make_planner(name, paper_inflation=0)
    r = planner.plan(tiny)
    assert r.status == TIMEOUT and not r.waypoints
    assert r.expansions is not None and 0 < r.expansions < 3 * 800 * 800
    ok = planner.plan(Problem(tiny.start, tiny.goal, grid=grid, time_budget_s=60))
    assert ok.status == SOLVED and ok.length_m > 2 * 30 + 785 - 1e-9
    assert math.isfinite(ok.length_m)


def test_clear_is_per_instance_and_the_free_space_stays_with_the_world() -> None:
    """clear() forgets the instance's own workspace (the next query starts afresh and gives
    the same route); the lattice is the World's, shared by every instance, and forgotten
    with geometry.derived.clear."""
    from utm_toolkit.geometry import derived
    from utm_toolkit.planners.astar_grid import AStar3D

    w = World.from_boxes([(40, 0, 0, 60, 70, 50)], bounds=(0, 0, 0, 100, 100, 120),
                         levels=(60.0,))
    p = AStar3D(search="plain")
    prob = Problem((10, 20, 0), (90, 20, 0), world=w, margin_m=2.0)
    r1 = p.plan(prob)
    assert p._ws is not None
    other = AStar3D()  # a new instance finds the preparation made by the first
    lat = other.prepare(prob)
    assert lat is p.prepare(prob)
    p.clear()
    assert p._ws is None
    assert p.prepare(prob) is lat  # the World's free space stays
    assert p.plan(prob).waypoints == r1.waypoints
    derived.clear(w)
    assert p.prepare(prob) is not lat
    assert isinstance(p, BasePlanner)
