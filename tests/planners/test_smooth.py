"""Route shortening: never breaks a margin (checked with FCL objects built here), never
leaves the airspace, never lengthens, and straightens what a lattice bent."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.planners.test_contract import fcl_clearance
from tests.plugins.conftest import ensure_plugin
from utm_toolkit.geometry.world import World
from utm_toolkit.planners.base import Problem
from utm_toolkit.planners.run import plan

BOUNDS = (0.0, 0.0, 0.0, 120.0, 120.0, 80.0)


def random_boxes(seed: int) -> list[tuple[float, ...]]:
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < 9:
        x, y = rng.uniform(15, 100, 2)
        w, d = rng.uniform(6, 18, 2)
        h = float(rng.uniform(20, 70))
        if math.hypot(x - 8, y - 8) < 20 or math.hypot(x - 112, y - 112) < 20:
            continue
        out.append((x, y, 0.0, x + w, y + d, h))
    return out


@pytest.mark.parametrize("airspace", ["levels", "band:25,75"])
@pytest.mark.parametrize("name", ["astar3d", "astar2d", "thetastar", "rrtconnect"])
@pytest.mark.parametrize("seed", range(3))
def test_shortened_routes_keep_the_margin_and_the_airspace(name: str, seed: int,
                                                           airspace: str) -> None:
    ensure_plugin()
    boxes = random_boxes(seed)
    w = World.from_boxes(boxes, bounds=BOUNDS, levels=(30.0, 45.0, 60.0))
    prob = Problem((8.0, 8.0, 0.0), (112.0, 112.0, 0.0), world=w, margin_m=3.0, seed=1,
                   airspace=airspace)
    raw = plan(prob, name, smooth=False)
    short = plan(prob, name)
    assert raw.solved and short.solved, (raw.message, short.message)
    assert short.length_m <= raw.length_m + 1e-9
    assert short.info["smoothing"]["raw_length_m"] == pytest.approx(raw.length_m)
    assert fcl_clearance(boxes, short.path) >= 3.0 - 1e-6  # independent of the toolkit
    p = short.path
    cruise = p[1:-1, 2]
    if airspace == "levels":
        assert all(min(abs(z - h) for h in (30.0, 45.0, 60.0)) < 1e-9 for z in cruise)
    else:
        assert cruise.min() >= 25.0 - 1e-9 and cruise.max() <= 75.0 + 1e-9
    assert np.allclose(p[0], prob.start) and np.allclose(p[-1], prob.goal)


def test_a_lattice_zigzag_becomes_the_straight_line() -> None:
    # nothing in the way: the 8-connected route bends once (knight-like offset), the
    # shortened one is the straight line at the level: climb, cruise, land
    w = World.from_boxes([(100, 100, 0, 110, 110, 10)], bounds=BOUNDS, levels=(30.0,))
    prob = Problem((5.0, 5.0, 0.0), (60.0, 25.0, 0.0), world=w, margin_m=2.0)
    raw = plan(prob, "astar2d", smooth=False)
    short = plan(prob, "astar2d")
    straight = math.dist((5, 5), (60, 25)) + 2 * 30.0
    assert raw.length_m > straight + 0.5
    assert short.length_m == pytest.approx(straight, abs=1e-6)
    assert len(short.waypoints) == 4


def test_grid_only_problems_are_left_alone() -> None:
    from utm_toolkit.geometry.grid import OccupancyGrid

    grid = OccupancyGrid(np.zeros((1, 20, 20), bool), 1.0, (0.0, 0.0), (30.0,))
    prob = Problem((0.5, 0.5, 0.0), (19.5, 7.5, 0.0), grid=grid)
    a, b = plan(prob, "astar2d"), plan(prob, "astar2d", smooth=False)
    assert a.waypoints == b.waypoints and "smoothing" not in a.info


@pytest.mark.parametrize("airspace", ["levels", "band:40,100"])
def test_lattice_decided_shortening_is_the_exact_shortening(airspace: str) -> None:
    """On the problem's lattice most checks are decided without the exact model (free on the
    lattice, or a probe point closer than the margin), and the route is the one the exact
    checks alone give, to the last bit."""
    from utm_toolkit.compare import random_pairs
    from utm_toolkit.geometry.freespace.lattice import known_lattices
    from utm_toolkit.geometry.loaders.city import CityParams, generate_city
    from utm_toolkit.planners.certify import route_points
    from utm_toolkit.planners.smooth import shorten

    w = generate_city(5, CityParams(size_m=500))
    decided = 0
    for s, g in random_pairs(w, 3, 2, 3.0, min_distance_m=300.0, airspace=airspace):
        p = Problem(s, g, world=w, margin_m=3.0, airspace=airspace)
        r = plan(p, "astar3d", smooth=False)
        assert r.solved
        lats = known_lattices(w, None, p.clearance)
        assert lats  # astar3d prepared it
        pts = route_points(r, p)
        exact, s0 = shorten(pts, p.clearance, p.space, math.inf)
        fast, s1 = shorten(pts, p.clearance, p.space, math.inf, lats)
        assert np.array_equal(exact, fast)
        assert s1["exact_segments"] < s0["exact_segments"]
        decided += s1["lattice_segments"] + s1["probed_segments"]
        assert p.clearance.route_excess(fast) >= -1e-7
    assert decided > 0


def test_a_lattice_that_does_not_match_the_model_costs_time_not_the_margin() -> None:
    """A lattice claiming everything free: its shortcuts fail the exact certification of the
    survivors and the route is shortened again with exact checks only."""
    import dataclasses

    from utm_toolkit.geometry.freespace.lattice import known_lattices
    from utm_toolkit.planners.certify import route_points
    from utm_toolkit.planners.smooth import shorten

    w = World.from_boxes(random_boxes(1), bounds=BOUNDS, levels=(30.0, 45.0, 60.0))
    p = Problem((8.0, 8.0, 0.0), (112.0, 112.0, 0.0), world=w, margin_m=3.0)
    r = plan(p, "astar3d", smooth=False)
    (lat,) = known_lattices(w, None, p.clearance)
    liar = dataclasses.replace(lat, blocked=np.zeros_like(lat.blocked))
    pts = route_points(r, p)
    exact, _ = shorten(pts, p.clearance, p.space, math.inf)
    got, _ = shorten(pts, p.clearance, p.space, math.inf, (liar,))
    assert np.array_equal(exact, got)
    assert p.clearance.route_excess(got) >= -1e-7


def _simplify_reference(points: list[tuple[float, float, float]]) -> list[tuple[float, ...]]:
    """The route simplification as it was written in Python (the compiled one must agree)."""
    out: list[tuple[float, ...]] = []
    for p in points:
        if out and np.allclose(out[-1], p, atol=1e-9):
            continue
        if len(out) >= 2:
            a, b = np.subtract(out[-1], out[-2]), np.subtract(p, out[-1])
            scale = max(1.0, float(np.linalg.norm(a) * np.linalg.norm(b)))
            if np.linalg.norm(np.cross(a, b)) <= 1e-9 * scale and float(np.dot(a, b)) > 0:
                out[-1] = p
                continue
        out.append(p)
    return out


def test_route_simplification_drops_repeats_and_straight_interiors() -> None:
    from utm_toolkit.planners.grid import simplify_route

    rng = np.random.default_rng(4)
    for trial in range(150):
        n = int(rng.integers(1, 50))
        if trial % 3:
            steps = rng.integers(-1, 2, (n, 3)) * rng.choice([0, 1, 1], (n, 1))
            P = np.cumsum(steps, axis=0) * 0.5 + 100.0
        else:
            P = rng.normal(0, 10, (n, 3))
        pts = [tuple(map(float, v)) for v in P]
        assert simplify_route(pts) == _simplify_reference(pts)
    assert simplify_route([(0, 0, 0), (1, 0, 0), (2, 0, 0), (2, 0, 0), (2, 1, 0)]) == \
        [(0, 0, 0), (2, 0, 0), (2, 1, 0)]


def test_a_raw_grid_is_shortened_as_exactly_on_its_own_cells() -> None:
    """A grid and the World of its columns, no margin: the cells decide most checks (a
    candidate crossing no column's cell keeps the margin of 0, one with a point inside a
    cell does not) and the route is the exact shortening's."""
    from utm_toolkit.geometry.freespace.lattice import grid_obstacles, known_lattices
    from utm_toolkit.geometry.grid import OccupancyGrid
    from utm_toolkit.geometry.world import world_from_grid
    from utm_toolkit.planners.certify import route_points
    from utm_toolkit.planners.smooth import shorten

    rng = np.random.default_rng(3)
    data = np.zeros((2, 120, 120), bool)
    for _ in range(40):
        x, y = rng.integers(5, 105, 2)
        w, h = rng.integers(3, 14, 2)
        data[0, y:y + h, x:x + w] = True
        if rng.random() < 0.5:
            data[1, y:y + h, x:x + w] = True  # columns rise from the ground
    data[:, :6, :6] = data[:, -6:, -6:] = False
    g = OccupancyGrid(data, 1.0, (0.0, 0.0), (30.0, 40.0))
    w = world_from_grid(g)
    cols = grid_obstacles(w, g)
    assert cols is not None and np.array_equal(cols[0], data.any(axis=0))
    assert grid_obstacles(World.from_boxes([(50, 50, 0, 60, 60, 30)]), g) is None
    for airspace in ("levels", "band:25,45"):
        p = Problem((2.5, 2.5, 0.0), (117.5, 117.5, 0.0), grid=g, world=w, margin_m=0.0,
                    airspace=airspace)
        r = plan(p, "astar3d", smooth=False)
        assert r.solved
        model = p.clearance
        assert model is not None
        lats = known_lattices(w, g, model)
        pts = route_points(r, p)
        exact, s0 = shorten(pts, model, p.space, math.inf)
        fast, s1 = shorten(pts, model, p.space, math.inf, lats, (g, cols))
        assert np.array_equal(exact, fast)
        assert s1["exact_segments"] < s0["exact_segments"]
        assert plan(p, "astar3d").length_m == pytest.approx(s0["length_m"], abs=1e-9)
