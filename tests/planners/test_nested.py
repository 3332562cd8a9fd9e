"""astar3d's nested-levels search (planners/_nested.py) against the plain 3D A*.

On nested lattices (generated cities: ground-standing buildings) the 2D optima of the levels
must bound the exact 3D optimum from below (the theorem of the module docstring), the route
returned must be a valid lattice route whose cost lies between the exact optimum and the
allowed excess over the bound, and with no excess allowed it must be the exact optimum. The
exact optimum comes from the plain A* (itself checked against scipy's Dijkstra), on hundreds
of random queries with several starts and goals at random levels.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from utm_toolkit.geometry.freespace import Terminal, planning_grid, prepare_lattice
from utm_toolkit.geometry.loaders.city import CityParams, generate_city
from utm_toolkit.planners._astar_core import HEURISTICS, Workspace
from utm_toolkit.planners._nested import expand_run, gap_savings, nested, refine
from utm_toolkit.planners.base import Problem
from utm_toolkit.planners.grid import GridQuery
from utm_toolkit.planners.registry import make_planner
from utm_toolkit.planners.run import plan


def _node_path_cost(nodes: np.ndarray, lat) -> float:  # type: ignore[no-untyped-def]
    """Cost of consecutive lattice nodes, asserting each step is an allowed unit move."""
    b, bt, res, lv = lat.blocked, lat.between, lat.grid.resolution, lat.levels
    total = 0.0
    for a, c in zip(nodes[:-1], nodes[1:], strict=True):
        dL, dy, dx = (int(v) for v in c - a)
        assert abs(dL) <= 1 and abs(dy) <= 1 and abs(dx) <= 1 and (dL or dy or dx)
        assert not b[c[0], c[1], c[2]]
        if dL:
            lo = min(a[0], c[0])
            assert not bt[lo, a[1], a[2]] and not bt[lo, c[1], c[2]]
        total += math.sqrt((dy * dy + dx * dx) * res * res + (lv[c[0]] - lv[a[0]]) ** 2)
    return total


def _lattice(seed: int, size: int, res: float):  # type: ignore[no-untyped-def]
    world = generate_city(seed, CityParams(size_m=size))
    return prepare_lattice(planning_grid(world, res), 3.0, three_d=True)


@pytest.mark.parametrize(("seed", "size", "res"), [(3, 300, 1.0), (11, 500, 2.0), (4, 400, 1.0)])
def test_nested_bound_and_route_against_the_plain_astar(seed: int, size: int,
                                                        res: float) -> None:
    lat = _lattice(seed, size, res)
    assert nested(lat.blocked, lat.between)
    pl = make_planner("astar3d", heuristic="octile")
    nl = lat.shape[0]
    ws = Workspace(lat.shape)
    pb = lat.padded_blocked
    pbt = lat.padded_between
    free = np.argwhere(lat.blocked == 0)
    rng = np.random.default_rng(seed)
    lv = np.asarray(lat.levels, float)
    solved = bounded = 0
    for q in range(120):
        k_s, k_g = int(rng.integers(1, 3)), int(rng.integers(1, 3))
        # mostly the lowest level (ground endpoints' entry level), some at random levels
        pool = free if q % 3 == 0 else free[free[:, 0] == 0]
        cells = pool[rng.integers(len(pool), size=k_s + k_g)]
        ends = [Terminal((int(c[0]), int(c[1]), int(c[2])), float(rng.uniform(0.0, 60.0)), ())
                for c in cells]
        S, G = tuple(ends[:k_s]), tuple(ends[k_s:])
        exact, *_ = ws.search(pb, pbt, res, lat.levels, [(t.node, t.cost_m) for t in S],
                              [(t.node, t.cost_m) for t in G], HEURISTICS["octile"], 1.0, True,
                              True)
        query = GridQuery(lat, None, S, G, True, math.inf)  # type: ignore[arg-type]
        eps = 0.01 if q % 4 else 0.0005  # a tight gap forces the exact search
        out = pl._search_nested(query, eps)
        if math.isinf(exact):
            assert out.status.value == "no_path", (q, out.info)
            continue
        solved += 1
        assert out.status.value == "solved"
        info = out.info
        lower, cost = info["lower_bound_m"], info["lattice_cost_m"]
        assert lower <= exact + 1e-9, (q, lower, exact)  # the theorem
        assert exact - 1e-9 <= cost <= (1 + eps) * max(lower, 0.0) + 1e-9 + 1e-12 * cost
        assert cost <= (1 + eps) * exact + 1e-9
        if info["optimality"] == "exact":
            assert cost == pytest.approx(exact, rel=1e-12, abs=1e-9)
        else:
            bounded += 1
        # the route: its points are the centres of a valid node path of that cost
        pts = np.asarray(out.points)
        x0, y0 = lat.grid.origin
        ix = np.rint((pts[:, 0] - x0) / res - 0.5).astype(int)
        iy = np.rint((pts[:, 1] - y0) / res - 0.5).astype(int)
        L = np.array([int(np.argmin(np.abs(lv - z))) for z in pts[:, 2]])
        nodes = np.column_stack([L, iy, ix])
        if info["search"] == "jps-nested-levels":  # unit moves (the exact search: jump points)
            grid = _node_path_cost(nodes, lat)
            assert grid + S[out.start].cost_m + G[out.goal].cost_m == pytest.approx(
                cost, rel=1e-12, abs=1e-9)
        assert tuple(nodes[0]) == S[out.start].node and tuple(nodes[-1]) == G[out.goal].node
    assert solved >= 90
    assert bounded >= 1 and nl == 7


def test_refine_is_the_best_route_over_its_cells_and_never_worse() -> None:
    """A diagonal level route over a lattice whose lower levels are closed in the middle:
    the refined route climbs and descends carrying diagonal moves where the lower levels are
    open, each saving gap_savings(); where they are closed next to the ends, pure climbs."""
    nl, n = 4, 40
    blocked = np.zeros((nl, n, n), np.uint8)
    blocked[:3, 10:20, :] = 1  # only the top level crosses rows 10..19
    levels = np.array([55.0, 65.0, 75.0, 85.0])
    path = np.array([[3, 0, 0], [3, 30, 30]], np.int64)
    cells = expand_run(path)
    assert cells.shape == (31, 2) and tuple(cells[-1]) == (30, 30)
    cost, nodes = refine(cells, blocked, levels, 1.0, 0, 5.0, 0, 7.0)
    flat = 5.0 + 7.0 + 2 * 30.0 + 30 * math.sqrt(2.0)  # climb, fly at 85 m, descend
    s = gap_savings(levels, 1.0)
    assert s == pytest.approx(math.sqrt(2) + 10 - math.sqrt(102))
    assert cost == pytest.approx(flat - 6 * s[0], rel=1e-12)  # 3 climbs + 3 descents carry
    assert tuple(nodes[0]) == (0, 0, 0) and tuple(nodes[-1]) == (0, 30, 30)
    assert max(nodes[:, 0]) == 3
    # the lower levels closed right after the start and before the goal: pure level changes
    blocked[:3, 1:30, :] = 1
    c2, n2 = refine(cells, blocked, levels, 1.0, 0, 5.0, 0, 7.0)
    assert c2 == pytest.approx(flat, rel=1e-12)
    assert [tuple(v) for v in n2[:4]] == [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)]
    # no way onto the goal's level: no route
    blocked[0, 30, 30] = 1
    assert math.isinf(refine(cells, blocked, levels, 1.0, 0, 5.0, 0, 7.0)[0])


def test_not_nested_lattices_are_detected_and_searched_exactly() -> None:
    rng = np.random.default_rng(5)
    blocked = (rng.random((3, 20, 30)) < 0.2).astype(np.uint8)
    between = blocked[:-1].copy()
    assert not nested(blocked, between)  # free cells below blocked ones above
    b2 = np.maximum.accumulate(blocked[::-1], axis=0)[::-1].copy()  # nested by construction
    assert nested(b2, b2[:-1].copy())
    bt = b2[:-1].copy()
    bt[0, 3, 3] = 1 - bt[0, 3, 3]
    assert not nested(b2, bt)  # a level-change restriction unlike its level's


def test_astar3d_reports_its_bound_on_a_city() -> None:
    world = generate_city(8, CityParams(size_m=400))
    pl = make_planner("astar3d", heuristic="octile", suboptimality=0.01)
    exact = make_planner("astar3d", heuristic="octile", search="plain")
    from utm_toolkit.compare import random_pairs

    for a, b in random_pairs(world, 6, 3, 3.0, min_distance_m=250.0):
        p = Problem(a, b, world=world, margin_m=3.0)
        r = plan(p, pl, smooth=False)
        e = plan(p, exact, smooth=False)
        assert r.solved and e.solved
        assert r.min_clearance_m is not None and r.min_clearance_m >= 3.0 - 1e-9
        assert r.info["levels_nested"] is True
        assert r.info["lower_bound_m"] <= e.info["lattice_cost_m"] + 1e-9
        assert e.info["lattice_cost_m"] - 1e-9 <= r.info["lattice_cost_m"] <= \
            1.01 * e.info["lattice_cost_m"]
        assert plan(p, pl, smooth=False).waypoints == r.waypoints  # same query, same route
    # auto: a small lattice is searched exactly by the 3D jump-point search
    r = plan(Problem(a, b, world=world, margin_m=3.0), make_planner("astar3d"), smooth=False)
    assert r.info["search"] == "jps"


def _direct_between(lat) -> np.ndarray:  # type: ignore[no-untyped-def]
    from utm_toolkit.geometry.freespace.lattice import _restricted

    lv = lat.levels
    return np.stack([_restricted(lat.components, lv[L], lv[L + 1])
                     for L in range(len(lv) - 1)]).astype(np.uint8)


def test_level_change_restrictions_skip_their_transform_only_when_equal() -> None:
    """Ground-standing buildings: the level-change restrictions are the levels' own (taken
    without a distance transform) and equal the transform's; an elevated box (a bridge deck
    between two levels) makes them differ, and then they are computed."""
    from utm_toolkit.geometry.world import World

    lat = _lattice(6, 300, 1.0)
    assert np.array_equal(lat.between, _direct_between(lat))
    assert np.array_equal(lat.between, lat.blocked[:-1])
    levels = (55.0, 65.0, 75.0)
    deck = World.from_boxes([(-10, -30, 60.0, 10, 30, 62.0), (30, 30, 0.0, 40, 40, 70.0)],
                            bounds=(-60, -60, 0, 60, 60, 120), levels=levels)
    g = planning_grid(deck, 1.0)
    assert not g.same_clearance((55.0, 55.0), (55.0, 65.0), 3.0)
    lat2 = prepare_lattice(g, 3.0, three_d=True)
    direct = _direct_between(lat2)
    assert np.array_equal(lat2.between, direct)
    assert not np.array_equal(direct[0], lat2.blocked[0])  # the deck is 5 m above 55 m
    assert not nested(lat2.blocked, lat2.between)
    # the same check without obstacle extents (a stack of 2D maps): per level radii
    flat = g.with_data(g.data)  # extents dropped
    assert flat.z_lo is None
    lat3 = prepare_lattice(flat, 3.0, three_d=True)
    assert np.array_equal(lat3.between, _direct_between(lat3))
