"""The padded, workspace-reusing (Lazy) Theta* kernel: same routes as the original kernel on
recorded problems, the padded line of sight equals the reference supercover, the time budget
is enforced inside the kernel, and any-angle routes are never longer than grid A*'s."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from utm_toolkit.geometry.grid import OccupancyGrid
from utm_toolkit.planners.base import NO_PATH, SOLVED, TIMEOUT, Problem
from utm_toolkit.planners.registry import make_planner

from .fixed_problems import BASELINE, PAPER_GOALS, fixed_problems, paper_grid, paper_point


@pytest.fixture(scope="module")
def baseline() -> dict[tuple[str, str], dict]:
    rows = json.loads(BASELINE.read_text())
    return {(r["key"], r["planner"]): r for r in rows}


def test_recorded_routes_are_unchanged(baseline: dict) -> None:
    """Every recorded case (paper maps at 1 m and 5 m, 2D/3D, both margins and the paper's
    inflation; random three-level stacks) gives the route recorded with the original
    heapq/np.full kernel: same status and length (to 1e-9) and the same waypoints. The
    lazythetastar rows whose route changed with the completeness fix of its fallback parent
    (see test_lazy_thetastar_complete.py) were re-recorded then; thetastar's are the
    originals."""
    planners: dict[tuple[str, str], object] = {}
    seen = 0
    for key, prob, name, opts in fixed_problems():
        ref = baseline[(key, name)]
        pk = (name, json.dumps(opts, sort_keys=True))
        planner = planners.setdefault(pk, make_planner(name, **opts))  # workspaces reused
        r = planner.plan(prob)  # type: ignore[attr-defined]
        assert r.status == ref["status"], (key, name)
        if r.solved:
            assert abs(r.length_m - ref["length_m"]) <= 1e-9, (key, name)
            assert np.allclose(r.path, np.asarray(ref["waypoints"]), rtol=0, atol=1e-9)
        seen += 1
    assert seen == len(baseline)
    assert sum(r["status"] == SOLVED for r in baseline.values()) > 80
    assert any(r["status"] == NO_PATH for r in baseline.values())


@settings(max_examples=300, deadline=None)
@given(st.integers(0, 2**32 - 1),
       st.one_of(st.floats(0.0, 12.0), st.integers(0, 12).map(float)),
       st.one_of(st.floats(0.0, 12.0), st.integers(0, 12).map(float)),
       st.one_of(st.floats(0.0, 12.0), st.integers(0, 12).map(float)),
       st.one_of(st.floats(0.0, 12.0), st.integers(0, 12).map(float)))
def test_padded_line_of_sight_equals_the_reference(seed: int, x1: float, y1: float, x2: float,
                                                   y2: float) -> None:
    # segment_free itself is checked against shapely in test_thetastar.py; the kernel's
    # padded walk must answer exactly the same, edges of the grid included.
    from utm_thetastar._core import pad_mask, segment_free, segment_free_padded

    rng = np.random.default_rng(seed)
    mask = rng.random((12, 12)) < 0.08
    padded = pad_mask(mask[None]).reshape(3, 14, 14)[1]
    assert segment_free_padded(padded, x1, y1, x2, y2) == segment_free(mask, x1, y1, x2, y2)


def test_workspace_reuse_does_not_leak_between_queries() -> None:
    # The same query before and after unrelated ones (other goals, a no-path query) gives
    # the same route and expansions: stamps, not leftovers, decide what is reached.
    g = paper_grid()
    p = make_planner("lazythetastar", reduce=5)
    q = Problem(start=paper_point(0, 0), goal=paper_point(30, 30), grid=g, margin_m=2.0)
    first = p.plan(q)
    for goal in PAPER_GOALS[:4]:
        p.plan(Problem(start=paper_point(0, 0), goal=paper_point(*goal), grid=g, margin_m=2.0))
    again = p.plan(q)
    fresh = make_planner("lazythetastar", reduce=5).plan(q)
    assert first.waypoints == again.waypoints == fresh.waypoints
    assert first.expansions == again.expansions == fresh.expansions


@pytest.mark.parametrize("name", ["thetastar", "lazythetastar"])
@pytest.mark.parametrize("seed", range(4))
def test_landing_bound_routes_keep_the_margin(name: str, seed: int) -> None:
    # The landing-bound heuristic changes the search order, never the line-of-sight test.
    rng = np.random.default_rng(100 + seed)
    occ = rng.random((3, 30, 30)) < 0.08
    occ[:, :3, :3] = occ[:, -3:, -3:] = False
    occ[1:] = occ[1:] & occ[:1]  # lower levels hold the upper ones' obstacles
    grid = OccupancyGrid(occ, 2.0, (0.0, 0.0), (40.0, 50.0, 60.0))
    prob = Problem(start=(1.0, 1.0, 0.0), goal=(59.0, 59.0, 0.0), grid=grid, margin_m=0.5)
    r = make_planner(name, landing_bound=True).plan(prob)
    if not r.solved:
        return
    from utm_toolkit.planners.base import route_length

    pts = r.path
    assert r.length_m == pytest.approx(route_length(pts))
    # densified route: every sample's horizontal distance to the level-0 obstacles (which
    # fill everything below 50 m) where the sample is below 50 m
    seg = [a + t * (b - a) for a, b in zip(pts[:-1], pts[1:], strict=True)
           for t in np.linspace(0, 1, 200)]
    iy, ix = np.nonzero(occ[0])
    for p in seg:
        if p[2] >= 50.0:
            continue
        dx = np.maximum(np.maximum(ix * 2.0 - p[0], p[0] - ix * 2.0 - 2.0), 0)
        dy = np.maximum(np.maximum(iy * 2.0 - p[1], p[1] - iy * 2.0 - 2.0), 0)
        assert np.hypot(dx, dy).min() >= 0.5 - 1e-9


@pytest.mark.parametrize("name", ["thetastar", "lazythetastar"])
def test_tiny_budget_on_a_large_grid_times_out(name: str) -> None:
    # 3 levels of 600 x 600 free cells, start and goal in opposite corners with a wall in
    # between: tens of thousands of expansions, far more than 1 microsecond allows.
    occ = np.zeros((3, 600, 600), dtype=bool)
    occ[:, 300, 5:] = True
    grid = OccupancyGrid(occ, 1.0, (0.0, 0.0), (30.0, 40.0, 50.0))
    tiny = Problem(start=(595.5, 590.5, 0.0), goal=(595.5, 5.5, 0.0), grid=grid,
                   time_budget_s=1e-6)
    planner = make_planner(name)
    r = planner.plan(tiny)
    assert r.status == TIMEOUT
    assert r.expansions is not None and r.expansions < 600 * 600
    assert not r.waypoints
    # The same planner (and workspace) then solves it with a real budget.
    ok = planner.plan(Problem(start=tiny.start, goal=tiny.goal, grid=grid, time_budget_s=60))
    assert ok.status == SOLVED and ok.expansions is not None and ok.expansions > r.expansions


@pytest.mark.parametrize("mode", ["2d", "3d"])
@pytest.mark.parametrize("reduce", [1, 5])
def test_any_angle_is_never_longer_than_grid_astar(mode: str, reduce: int) -> None:
    g = paper_grid()
    astar = make_planner(f"astar{mode}", reduce=reduce)
    thetas = [make_planner(n, mode=mode, reduce=reduce, landing_bound=lb)
              for n in ("thetastar", "lazythetastar") for lb in (False, True)]
    goals = PAPER_GOALS if reduce == 5 else PAPER_GOALS[::3]
    for goal in goals:
        prob = Problem(start=paper_point(0, 0), goal=paper_point(*goal), grid=g, margin_m=2.0)
        ref = astar.plan(prob)
        assert ref.solved
        for t in thetas:
            r = t.plan(prob)
            assert r.solved, (t.name, goal)
            assert r.length_m <= ref.length_m + 1e-9, (t.name, goal, r.length_m, ref.length_m)
