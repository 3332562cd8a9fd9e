"""The utm-thetastar plugin: registration, supercover line of sight, the margin, the length
contract, and what it recovers of the paper's 5x5 reduction."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from utm_toolkit.errors import InputError, PlanningError
from utm_toolkit.geometry.grid import OccupancyGrid
from utm_toolkit.planners.base import Problem, route_length
from utm_toolkit.planners.registry import available, make_planner

from .conftest import ROOT

PAPER_MAPS = ROOT / "utm_toolkit" / "data" / "paper" / "maps"
# The paper's goals on the reduced 40x40 grid (row from the top, column), start (0, 0).
PAPER_GOALS = [(0, 10), (0, 30), (10, 30), (20, 10), (20, 20), (20, 30), (30, 10), (30, 30),
               (30, 39), (39, 10), (39, 30), (39, 39)]


def test_registered_by_the_plugin_distribution() -> None:
    entries = available()
    for name in ("thetastar", "lazythetastar"):
        assert name in entries
        assert entries[name].distribution == "utm-thetastar"


def test_options_are_validated() -> None:
    with pytest.raises(InputError, match="mode"):
        make_planner("thetastar", mode="4d")
    with pytest.raises(InputError, match="reduce"):
        make_planner("thetastar", reduce=0)
    with pytest.raises(InputError, match="expected one of"):
        make_planner("thetastar", heuristic="manhattan")


# ---------------------------------------------------------------- supercover line of sight
def _touches_blocked(mask: np.ndarray, x1: float, y1: float, x2: float, y2: float,
                     tol: float) -> bool:
    """Reference (shapely, exact): does the segment come within ``tol`` of a blocked cell's
    closed square, or leave the grid?"""
    from shapely.geometry import LineString, box

    seg = LineString([(x1, y1), (x2, y2)]) if (x1, y1) != (x2, y2) else None
    if seg is None:
        from shapely.geometry import Point

        seg = Point(x1, y1)
    ny, nx = mask.shape
    if not box(0, 0, nx, ny).buffer(tol).contains(seg):
        return True
    return any(seg.distance(box(ix, iy, ix + 1, iy + 1)) <= tol
               for iy, ix in zip(*np.nonzero(mask), strict=True))


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1),
       st.one_of(st.floats(0.01, 11.99), st.integers(1, 11).map(float)),
       st.one_of(st.floats(0.01, 11.99), st.integers(1, 11).map(float)),
       st.one_of(st.floats(0.01, 11.99), st.integers(1, 11).map(float)),
       st.one_of(st.floats(0.01, 11.99), st.integers(1, 11).map(float)))
def test_segment_free_is_the_exact_supercover(seed: int, x1: float, y1: float, x2: float,
                                              y2: float) -> None:
    from utm_thetastar._core import segment_free

    rng = np.random.default_rng(seed)
    mask = rng.random((12, 12)) < 0.08
    free = segment_free(mask, x1, y1, x2, y2)
    # Sound: an accepted segment keeps off every blocked closed square (touching counts).
    if free:
        assert not _touches_blocked(mask, x1, y1, x2, y2, 0.0)
    # Tight: a rejected one touches a blocked square (up to the kernel's 1e-9 tolerance).
    else:
        assert _touches_blocked(mask, x1, y1, x2, y2, 1e-8)


def test_exact_corner_crossing_tests_both_cells() -> None:
    from utm_thetastar._core import segment_free

    # The diagonal from centre (0.5, 0.5) to (1.5, 1.5) crosses the corner (1, 1) exactly; it
    # touches cells (0, 1) and (1, 0) there, so either one blocked rejects it.
    for blocked in ((0, 1), (1, 0)):
        mask = np.zeros((2, 2), dtype=bool)
        mask[blocked] = True
        assert not segment_free(mask, 0.5, 0.5, 1.5, 1.5)
    assert segment_free(np.zeros((2, 2), dtype=bool), 0.5, 0.5, 1.5, 1.5)
    # Along a row between centres only that row is touched.
    mask = np.zeros((3, 3), dtype=bool)
    mask[0, :] = mask[2, :] = True
    assert segment_free(mask, 0.5, 1.5, 2.5, 1.5)


# ---------------------------------------------------------------- routes keep the margin
def _square_distance(points: np.ndarray, occ: np.ndarray, res: float,
                     origin: tuple[float, float]) -> np.ndarray:
    """Horizontal distance (m) from points to the union of occupied cell squares."""
    iy, ix = np.nonzero(occ)
    x0 = origin[0] + ix * res
    y0 = origin[1] + iy * res
    px, py = points[:, 0:1], points[:, 1:2]
    dx = np.maximum(np.maximum(x0[None] - px, px - x0[None] - res), 0)
    dy = np.maximum(np.maximum(y0[None] - py, py - y0[None] - res), 0)
    return np.hypot(dx, dy).min(axis=1)


def _densify(wps: np.ndarray, step: float = 0.05) -> np.ndarray:
    out = [wps[:1]]
    for a, b in zip(wps[:-1], wps[1:], strict=True):
        n = max(2, int(np.linalg.norm(b - a) / step) + 2)
        out.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    return np.concatenate(out)


@pytest.mark.parametrize("name", ["thetastar", "lazythetastar"])
@pytest.mark.parametrize("seed", range(6))
def test_routes_keep_the_margin_on_random_grids(name: str, seed: int) -> None:
    rng = np.random.default_rng(seed)
    res = 2.0
    occ = rng.random((30, 30)) < 0.12
    occ[:3, :3] = occ[-3:, -3:] = False
    # One level: its obstacles fill the whole vertical band (nothing above or below says
    # otherwise), so the 3D clearance is the horizontal distance to the occupied squares.
    grid = OccupancyGrid(occ[None], res, (10.0, -20.0), (40.0,))
    margin = float(rng.uniform(0.0, 2.5))
    problem = Problem(start=(11.0, -19.0, 0.0), goal=(69.0, 39.0, 0.0), grid=grid,
                      margin_m=margin)
    try:
        result = make_planner(name).plan(problem)
    except PlanningError:
        pytest.skip("endpoint inside the margin for this random grid")  # pragma: no cover
    if not result.solved:
        return
    pts = _densify(result.path)
    d = _square_distance(pts, occ, res, grid.origin)
    assert d.min() >= margin - 1e-9
    assert result.length_m == pytest.approx(route_length(result.path))


def test_three_d_route_between_levels_keeps_the_margin() -> None:
    # A wall on the lower level only: the 3D route climbs over it. Obstacles at level L fill
    # the band (levels[L-1], levels[L+1]), here z < 60 m.
    occ = np.zeros((3, 20, 40), dtype=bool)
    occ[0, :, 18:22] = True
    grid = OccupancyGrid(occ, 5.0, (0.0, 0.0), (50.0, 60.0, 70.0))
    problem = Problem(start=(12.0, 50.0, 0.0), goal=(188.0, 50.0, 0.0), grid=grid,
                      margin_m=3.0)
    result = make_planner("thetastar", mode="3d").plan(problem)
    assert result.solved
    pts = _densify(result.path)
    iy, ix = np.nonzero(occ[0])
    boxes_lo = np.stack([ix * 5.0, iy * 5.0, np.full(len(ix), -1e9)], axis=1)
    boxes_hi = np.stack([ix * 5.0 + 5.0, iy * 5.0 + 5.0, np.full(len(ix), 60.0)], axis=1)
    gap = np.maximum(np.maximum(boxes_lo[None] - pts[:, None], pts[:, None] - boxes_hi[None]), 0)
    assert np.linalg.norm(gap, axis=2).min() >= 3.0 - 1e-9
    assert max(p[2] for p in result.waypoints) == 70.0  # it did go over


# ---------------------------------------------------------------- the length contract
def test_straight_line_on_an_empty_grid_is_exact() -> None:
    grid = OccupancyGrid(np.zeros((3, 20, 20), dtype=bool), 5.0, (0.0, 0.0), (30.0, 40.0, 50.0))
    start, goal = (3.0, 4.0, 0.0), (91.0, 77.0, 0.0)
    for name in ("thetastar", "lazythetastar"):
        for mode in ("2d", "3d"):
            r = make_planner(name, mode=mode).plan(Problem(start=start, goal=goal, grid=grid))
            horizontal = math.hypot(goal[0] - start[0], goal[1] - start[1])
            assert r.length_m == pytest.approx(horizontal + 2 * 30.0)
            assert r.waypoints[0] == start and r.waypoints[-1] == goal
            assert r.waypoints[1] == (3.0, 4.0, 30.0)  # vertical take-off to the lowest level
            assert r.length_m == pytest.approx(route_length(r.path))


def test_walled_in_goal_is_no_path_and_start_in_margin_is_an_error() -> None:
    occ = np.zeros((1, 20, 20), dtype=bool)
    occ[0, 8:15, 8] = occ[0, 8:15, 14] = occ[0, 8, 8:15] = occ[0, 14, 8:15] = True
    grid = OccupancyGrid(occ, 1.0, (0.0, 0.0), (30.0,))
    for name in ("thetastar", "lazythetastar"):
        r = make_planner(name).plan(Problem(start=(1.5, 1.5, 0.0), goal=(11.5, 11.5, 0.0),
                                            grid=grid, margin_m=0.5))
        assert r.status == "no_path" and r.expansions and r.expansions > 0
        bad = make_planner(name).plan(Problem(start=(8.5, 3.6, 0.0), goal=(1.5, 1.5, 0.0),
                                              grid=occ_grid_wall()))
        assert bad.status == "invalid_start"
        assert re.search("start .*(margin|obstacle)", bad.message)


def occ_grid_wall() -> OccupancyGrid:
    occ = np.zeros((1, 10, 10), dtype=bool)
    occ[0, 3, :] = True
    return OccupancyGrid(occ, 1.0, (0.0, 0.0), (30.0,))


def test_same_problem_same_route() -> None:
    from utm_toolkit.geometry.loaders.occupancy import load_grid

    g = load_grid(PAPER_MAPS)
    p = Problem(start=(-97.5, 97.5, 0.0), goal=(97.5, -97.5, 0.0), grid=g, margin_m=1.0)
    a = make_planner("thetastar", reduce=5).plan(p)
    b = make_planner("thetastar", reduce=5).plan(p)
    assert a.solved and a.waypoints == b.waypoints


# ---------------------------------------------------------------- the paper's reduction
def _paper_point(grid_reduced: OccupancyGrid, row: int, col: int) -> tuple[float, float, float]:
    iy, ix = grid_reduced.row_col_to_cell(row, col)
    x, y = grid_reduced.cell_center(iy, ix)
    return (float(x), float(y), 0.0)


@pytest.fixture(scope="module")
def paper_lengths() -> dict[str, dict[str, np.ndarray]]:
    """Route lengths (m) over the paper's 12 goals with a 2 m margin: grid A* on the original
    1 m map stack and on the 5x5-reduced one, Theta* on the reduced one."""
    from utm_toolkit.geometry.loaders.occupancy import load_grid

    g = load_grid(PAPER_MAPS)
    red = g.reduce(5)
    out: dict[str, dict[str, np.ndarray]] = {}
    for mode in ("2d", "3d"):
        astar = f"astar{mode}"
        planners = {
            "original": make_planner(astar),
            "reduced": make_planner(astar, reduce=5),
            "theta_reduced": make_planner("thetastar", mode=mode, reduce=5),
        }
        rows: dict[str, list[float]] = {k: [] for k in planners}
        for goal in PAPER_GOALS:
            prob = Problem(start=_paper_point(red, 0, 0), goal=_paper_point(red, *goal),
                           grid=g, margin_m=2.0)
            for k, p in planners.items():
                r = p.plan(prob)
                assert r.solved, (mode, goal, k)
                rows[k].append(r.length_m)
        out[mode] = {k: np.asarray(v) for k, v in rows.items()}
    return out


def test_theta_recovers_most_of_the_reduction_cost_in_3d(paper_lengths: dict) -> None:
    L = paper_lengths["3d"]
    cost = L["reduced"] - L["original"]
    recovered = L["reduced"] - L["theta_reduced"]
    assert cost.sum() > 100.0  # the reduction does cost length here
    assert recovered.sum() / cost.sum() > 0.5
    assert np.all(L["theta_reduced"] <= L["reduced"] + 1e-9)


def test_theta_in_2d_is_never_longer_than_reduced_astar(paper_lengths: dict) -> None:
    # In 2D most of the reduction's cost is corridors the coarse cells close (any-angle
    # moves cannot reopen them); Theta* recovers the angular part only.
    L = paper_lengths["2d"]
    cost = L["reduced"] - L["original"]
    recovered = L["reduced"] - L["theta_reduced"]
    assert np.all(L["theta_reduced"] <= L["reduced"] + 1e-9)
    assert recovered.sum() / cost.sum() > 0.1


@pytest.mark.parametrize("name", ["thetastar", "lazythetastar"])
def test_world_raster_includes_buildings_below_the_lowest_level(name: str) -> None:
    """A 40 m building under the 55 m level, 20 m margin: flying straight over its roof
    (15 m above it) would break the margin; the planner must see it and go around/over."""
    from utm_toolkit.geometry.building import Building
    from utm_toolkit.geometry.world import World
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.run import plan

    w = World([Building.box("low", (40, 40, 40), (0, 0, 20))], (-100, -100, 0, 100, 100, 121.92),
              (55.0, 65.0, 75.0, 85.0))
    r = plan(Problem((-80, 0, 0), (80, 0, 0), world=w, margin_m=20.0), name)
    assert r.status == "solved", r.message
    assert r.min_clearance_m is not None and r.min_clearance_m >= 20.0 - 1e-9
    assert w.route_clearance(r.path) >= 20.0 - 1e-9
