"""Grid planners accept every take-off and landing point whose exact column keeps the margin
(issue 10): where the grid's conservative cell-centred restriction refuses the point's own
cell, the point is joined to nearby nodes by legs certified against the World."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import pytest

from tests.plugins.conftest import ensure_plugin
from utm_toolkit.compare import random_pairs
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.world import World
from utm_toolkit.paper import paper_world_path
from utm_toolkit.planners.base import Problem
from utm_toolkit.planners.run import plan

GRID_PLANNERS = ["astar3d", "astar2d", "thetastar", "lazythetastar"]
GOAL = (65.0, -75.0, 0.0)


@lru_cache(maxsize=1)
def city2() -> World:
    return load_world(str(paper_world_path()))


def certified(world: World, path: np.ndarray, margin: float) -> float:
    """The route's minimum clearance, segment by segment (World's exact distances)."""
    d = world.segments_clearance(path[:-1], path[1:])
    return float(np.min(d))


@pytest.mark.parametrize("start", [(33.62, 20.93, 0.0), (34.09, 30.74, 0.0),
                                   (-31.27, -61.73, 0.0), (-31.38, -93.71, 0.0)])
@pytest.mark.parametrize("name", GRID_PLANNERS)
def test_the_points_the_grid_refused_are_accepted(name: str, start: tuple) -> None:
    """The issue's four points: their columns keep 6 m by exact distance, yet the cell that
    holds each was restricted at a 5 m margin."""
    ensure_plugin()
    w = city2()
    assert w.segment_clearance(start, (start[0], start[1], 120.0)) >= 6.0
    r = plan(Problem(start, GOAL, world=w, margin_m=5.0), name)
    assert r.solved, r.message
    assert certified(w, r.path, 5.0) >= 5.0 - 1e-7
    assert np.allclose(r.path[0], start) and np.allclose(r.path[-1], GOAL)


@pytest.mark.parametrize("margin", [3.0, 5.0])
def test_every_grid_planner_solves_twenty_random_pairs(margin: float) -> None:
    """Done-when of issue 10: 20 seeded pairs whose columns keep margin + 1 m."""
    ensure_plugin()
    w = city2()
    pairs = random_pairs(w, 20, seed=11, margin_m=margin, column_extra_m=1.0)
    for s, g in pairs:
        for p in (s, g):
            assert w.segment_clearance(p, (p[0], p[1], 55.0)) >= margin + 1.0 - 1e-9
    for name in GRID_PLANNERS:
        for s, g in pairs:
            r = plan(Problem(s, g, world=w, margin_m=margin), name)
            assert r.solved, (name, s, g, r.message)
            assert certified(w, r.path, margin) >= margin - 1e-7, (name, s, g)


@pytest.mark.slow  # a few flights with the quadrotor model, ~4 s each
@pytest.mark.parametrize("margin", [3.0, 5.0])
def test_routes_from_joined_endpoints_fly_and_land(margin: float) -> None:
    from utm_toolkit.sim import fly

    ensure_plugin()
    w = city2()
    pairs = random_pairs(w, 20, seed=11, margin_m=margin, column_extra_m=1.0)
    for name, (s, g) in zip(GRID_PLANNERS, pairs[:4], strict=True):
        r = plan(Problem(s, g, world=w, margin_m=margin), name)
        f = fly(r, "ardrone2", world=w, margin_m=margin)
        assert f.status == "landed" and f.landing_error_m < 0.05, (name, f.message)
        assert f.min_clearance_m is not None and f.min_clearance_m >= margin - 0.5


def test_refusal_says_which_exact_check_failed() -> None:
    w = World.from_boxes([(40, 40, 0, 60, 60, 30)], bounds=(0, 0, 0, 100, 100, 120),
                         levels=(55.0,))
    # 2 m beside the building: the take-off column itself is inside the 3 m margin
    r = plan(Problem((38.0, 50.0, 0.0), (90.0, 90.0, 0.0), world=w, margin_m=3.0), "astar3d")
    assert r.status == "invalid_start" and "vertical leg to 55 m comes 1.00 m inside" in r.message
    # inside it: the grid says so
    r = plan(Problem((90.0, 90.0, 0.0), (50.0, 50.0, 0.0), world=w, margin_m=3.0), "astar3d")
    assert r.status == "invalid_goal" and "inside an obstacle" in r.message


def test_airborne_points_are_joined_too() -> None:
    w = city2()
    s = (33.62, 20.93, 60.0)  # in the air beside a building, between two levels
    r = plan(Problem(s, GOAL, world=w, margin_m=5.0), "astar3d")
    assert r.solved, r.message
    assert certified(w, r.path, 5.0) >= 5.0 - 1e-7
