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
    # the plain A* needs far longer than this budget round the wall, and the budget is long
    # enough for the search to start on a busy machine (what runs before it is not searched)
    tiny = Problem((795.5, 790.5, 0.0), (795.5, 5.5, 0.0), grid=grid, time_budget_s=0.01,
                   margin_m=0.0)
    from utm_toolkit.planners.registry import make_planner

    planner = make_planner(name, paper_inflation=0, search="plain")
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


# ---------------------------------------------------------------- the grid template's terminals
def _lattice(occ: np.ndarray):  # type: ignore[no-untyped-def]
    """The template's lattice of a one-level grid, restricted exactly where ``occ`` is (the
    paper's protocol without inflation), and a problem on it."""
    grid = OccupancyGrid(occ[None], 1.0, (0.0, 0.0), (30.0,))
    prob = Problem((0.5, 0.5, 0.0), (occ.shape[1] - 0.5, occ.shape[0] - 0.5, 0.0), grid=grid)
    lat = DijkstraGrid(paper_inflation=0).prepare(prob)
    assert np.array_equal(lat.blocked[0].astype(bool), occ)
    return lat, prob


def _terminal(iy: int, ix: int, cost: float):  # type: ignore[no-untyped-def]
    from utm_toolkit.planners.grid import Terminal

    p = (ix + 0.5, iy + 0.5, 0.0)
    return Terminal((0, iy, ix), cost, (p, (p[0], p[1], 30.0)))


def _query(lat, prob, starts, goals):  # type: ignore[no-untyped-def]
    import time

    from utm_toolkit.planners.grid import GridQuery

    return GridQuery(lat, prob, tuple(starts), tuple(goals), False, time.perf_counter() + 60)


def test_grid_template_reaches_the_goal_from_any_start_terminal() -> None:
    occ = np.zeros((20, 20), bool)
    occ[4:7, 4:7] = True
    occ[5, 5] = False  # a free cell walled in on every side
    lat, prob = _lattice(occ)
    # the cheapest start terminal is the walled-in cell; the other one connects
    q = _query(lat, prob, [_terminal(5, 5, 0.5), _terminal(15, 2, 3.0)],
               [_terminal(15, 17, 1.0)])
    out = DijkstraGrid(paper_inflation=0).search(q)
    assert out.status == SOLVED and (out.start, out.goal) == (1, 0)
    assert np.allclose(out.points[0], (2.5, 15.5, 30.0))
    assert np.allclose(out.points[-1], (17.5, 15.5, 30.0))
    assert len(out.points) == 16  # straight along row 15: 15 moves of 1 m
    # and the same walled-in cell as the only goal is a proof that no route exists
    none = DijkstraGrid(paper_inflation=0).search(
        _query(lat, prob, [_terminal(15, 2, 3.0)], [_terminal(5, 5, 0.5)]))
    assert none.status == NO_PATH


def _reference_cost(blocked: np.ndarray, starts, goals) -> float:  # type: ignore[no-untyped-def]
    """Least leg + lattice + leg cost by scipy's Dijkstra on an explicit 8-connected graph
    with a source joined to every start node and a sink to every goal node (by leg costs)."""
    from scipy.sparse import lil_matrix
    from scipy.sparse.csgraph import dijkstra

    ny, nx = blocked.shape
    n = ny * nx
    g = lil_matrix((n + 2, n + 2))
    for y in range(ny):
        for x in range(nx):
            if blocked[y, x]:
                continue
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    y2, x2 = y + dy, x + dx
                    if (dy or dx) and 0 <= y2 < ny and 0 <= x2 < nx and not blocked[y2, x2]:
                        g[y * nx + x, y2 * nx + x2] = math.hypot(dx, dy)
    for t in starts:
        g[n, t.node[1] * nx + t.node[2]] = t.cost_m + 1e-300  # 0 would mean no edge
    for t in goals:
        g[t.node[1] * nx + t.node[2], n + 1] = t.cost_m + 1e-300
    return float(dijkstra(g.tocsr(), indices=n)[n + 1])


@pytest.mark.parametrize("seed", range(6))
def test_grid_template_minimises_over_terminals_and_their_costs(seed: int) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((24, 24)) < 0.25
    free = np.argwhere(~occ)
    pick = free[rng.choice(len(free), 8, replace=False)]
    # the first terminal of each end costs much more than the others: taking the first
    # one (or ignoring the costs) gives a dearer route than the least-cost one
    costs = [40.0, *rng.uniform(0.0, 6.0, 3)]
    starts = [_terminal(int(y), int(x), c) for (y, x), c in zip(pick[:4], costs, strict=True)]
    goals = [_terminal(int(y), int(x), c) for (y, x), c in zip(pick[4:], costs, strict=True)]
    lat, prob = _lattice(occ)
    out = DijkstraGrid(paper_inflation=0).search(_query(lat, prob, starts, goals))
    ref = _reference_cost(occ, starts, goals)
    if not math.isfinite(ref):
        assert out.status == NO_PATH
        return
    assert out.status == SOLVED
    pts = np.asarray(out.points)
    cells = np.column_stack([np.floor(pts[:, 1]), np.floor(pts[:, 0])]).astype(int)
    assert tuple(cells[0]) == starts[out.start].node[1:]
    assert tuple(cells[-1]) == goals[out.goal].node[1:]
    steps = np.abs(np.diff(cells, axis=0))
    assert steps.max(initial=0) <= 1 and not occ[cells[:, 0], cells[:, 1]].any()
    cost = starts[out.start].cost_m + route_length_2d(pts) + goals[out.goal].cost_m
    assert cost == pytest.approx(ref, abs=1e-9)


def route_length_2d(pts: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
