"""Jump-point search (the default kernel of astar2d/astar3d) against the plain A*.

The plain A* (``_astar_core``) is itself checked against scipy's Dijkstra on explicit graphs
(test_astar_reference.py); here the jump-point search must return the same optimal cost on
hundreds of random queries (several starts and goals with leg costs, 2D on one level and 3D
across levels), on generated cities at the planners' margin and on random noise grids (every
forced-neighbour and level-change case), and its jump points must form a valid lattice path
of that cost.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from utm_toolkit.geometry.freespace import planning_grid, prepare_lattice
from utm_toolkit.geometry.loaders.city import CityParams, generate_city
from utm_toolkit.planners import _jps_core as jps
from utm_toolkit.planners._astar_core import HEURISTICS, Workspace
from utm_toolkit.planners.base import Problem
from utm_toolkit.planners.registry import make_planner


def _path_cost(path: np.ndarray, blocked: np.ndarray, between: np.ndarray, res: float,
               levels: np.ndarray, three_d: bool) -> float:
    """The cost of a jump-point path, checking every cell it passes is an allowed move."""
    total = 0.0
    for a, b in zip(path[:-1], path[1:], strict=True):
        dL, dy, dx = (int(v) for v in b - a)
        if dL:
            assert three_d and abs(dL) == 1 and abs(dy) <= 1 and abs(dx) <= 1
            lb = min(a[0], b[0])
            assert not blocked[b[0], b[1], b[2]]
            assert not between[lb, a[1], a[2]] and not between[lb, b[1], b[2]]
            total += math.sqrt((dy * dy + dx * dx) * res * res
                               + (levels[b[0]] - levels[a[0]]) ** 2)
            continue
        k = max(abs(dy), abs(dx))
        assert k > 0 and (dy == 0 or dx == 0 or abs(dy) == abs(dx))  # a straight/diagonal run
        sy, sx = np.sign(dy), np.sign(dx)
        for i in range(1, k + 1):
            assert not blocked[a[0], a[1] + i * sy, a[2] + i * sx]
        total += k * res * (math.sqrt(2.0) if dy and dx else 1.0)
    return total


def _compare(blocked: np.ndarray, between: np.ndarray, res: float, levels: tuple[float, ...],
             n_queries: int, seed: int, heuristics: tuple[str, ...] = ("octile", "euclidean")
             ) -> int:
    """Random queries on one lattice; returns how many found a route (all must agree)."""
    nl = blocked.shape[0]
    ws = Workspace(blocked.shape)
    pb = np.pad(blocked, 1, constant_values=1).reshape(-1)
    full = np.ones(blocked.shape, np.uint8)
    full[:nl - 1] = between
    pbt = np.pad(full, 1, constant_values=1).reshape(-1)
    bits = {t: jps.build_bits(blocked, between, t) for t in (False, True)}
    lv = np.asarray(levels, float)
    rng = np.random.default_rng(seed)
    free = np.argwhere(blocked == 0)
    solved = 0
    for q in range(n_queries):
        three = bool(q % 2) and nl > 1
        heur = HEURISTICS[heuristics[q % len(heuristics)]]
        k_s, k_g = int(rng.integers(1, 4)), int(rng.integers(1, 4))
        if three:
            pool = free
        else:
            L = int(rng.integers(nl))
            pool = free[free[:, 0] == L]
        cells = pool[rng.integers(len(pool), size=k_s + k_g)]
        ends = [((int(c[0]), int(c[1]), int(c[2])), float(rng.uniform(0.0, 15.0)))
                for c in cells]
        S, G = ends[:k_s], ends[k_s:]
        ca, *_ = ws.search(pb, pbt if three else np.zeros(0, np.uint8), res, levels, S, G,
                           heur, 1.0, True, three)
        cj, _, path, si, gi, timed_out, _ = jps.search(bits[three], res, lv, S, G, heur, three)
        assert not timed_out
        if math.isinf(ca):
            assert math.isinf(cj), (q, S, G)
            continue
        solved += 1
        assert cj == pytest.approx(ca, rel=1e-12, abs=1e-9), (q, three, S, G)
        assert tuple(path[0]) == S[si][0] and tuple(path[-1]) == G[gi][0]
        grid_cost = _path_cost(path, blocked, between, res, lv, three)
        assert grid_cost + S[si][1] + G[gi][1] == pytest.approx(cj, rel=1e-12, abs=1e-9)
        if q % 5 == 0:  # a bound (astar2d: the best level so far) prunes exactly
            above = jps.search(bits[three], res, lv, S, G, heur, three, bound=cj + 1e-6)
            below = jps.search(bits[three], res, lv, S, G, heur, three, bound=cj - 1e-6)
            assert above[0] == pytest.approx(cj, rel=1e-12) and math.isinf(below[0])
    return solved


@pytest.mark.parametrize(("seed", "size", "res"), [(3, 300, 1.0), (11, 500, 2.0)])
def test_jps_matches_the_plain_astar_on_generated_cities(seed: int, size: int,
                                                         res: float) -> None:
    world = generate_city(seed, CityParams(size_m=size))
    lat = prepare_lattice(planning_grid(world, res), 3.0, three_d=True)
    assert 0.2 < (lat.blocked == 0).mean() < 0.9  # streets open, buildings in the way
    solved = _compare(lat.blocked, lat.between, res, lat.levels, 200, seed)
    assert solved >= 150


def test_jps_matches_the_plain_astar_on_noise() -> None:
    """Scattered single restricted cells and level-change restrictions: forced neighbours
    and rising edges everywhere, including at the grid's edges and across word borders."""
    rng = np.random.default_rng(7)
    total = 0
    for trial in range(6):
        nl, ny, nx = 3, int(rng.integers(5, 90)), int(rng.integers(5, 140))
        blocked = (rng.random((nl, ny, nx)) < (0.1 + 0.05 * trial)).astype(np.uint8)
        between = (rng.random((nl - 1, ny, nx)) < 0.3).astype(np.uint8)
        levels = (30.0, 37.0, 50.0)  # unevenly spaced
        total += _compare(blocked, between, 1.0 + 0.5 * (trial % 2), levels, 60, trial,
                          ("octile", "euclidean", "dijkstra"))
    assert total >= 200


def test_astar_planners_route_the_same_length_with_either_search() -> None:
    world = generate_city(5, CityParams(size_m=300))
    rng = np.random.default_rng(2)
    for name in ("astar3d", "astar2d"):
        fast, plain = make_planner(name, heuristic="octile"), \
            make_planner(name, heuristic="octile", search="plain")
        for _ in range(4):
            a, b = rng.uniform(-140, 140, 2), rng.uniform(-140, 140, 2)
            p = Problem((a[0], a[1], 0.0), (b[0], b[1], 0.0), world=world, margin_m=3.0)
            try:
                rj = fast.plan(p)
            except Exception:  # a start inside a building: both refuse it
                with pytest.raises(Exception):  # noqa: B017
                    plain.plan(p)
                continue
            rp = plain.plan(p)
            assert rj.status == rp.status
            if rj.solved:
                assert rj.length_m == pytest.approx(rp.length_m, rel=1e-9)
                assert rj.info["search"] == "jps" and "search" not in rp.info
                assert rj.expansions < rp.expansions
