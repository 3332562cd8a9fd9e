"""Grid A* against an independent Dijkstra (scipy.sparse.csgraph over an explicit graph)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from utm_toolkit.geometry.freespace import prepare_lattice
from utm_toolkit.geometry.grid import OccupancyGrid
from utm_toolkit.planners.astar_grid import AStar2D, AStar3D
from utm_toolkit.planners.base import Problem


def reference_graph(blocked: np.ndarray, between: np.ndarray, res: float, levels: np.ndarray,
                    three_d: bool, corner_cut: bool):
    """Explicit sparse graph of the same move rules, built with numpy only."""
    nl, ny, nx = blocked.shape
    idx = np.arange(nl * ny * nx).reshape(nl, ny, nx)
    rows, cols, w = [], [], []
    dzs = (-1, 0, 1) if three_d else (0,)
    for dz, dy, dx in itertools.product(dzs, (-1, 0, 1), (-1, 0, 1)):
        if (dz, dy, dx) == (0, 0, 0):
            continue
        L, Y, X = np.meshgrid(np.arange(nl), np.arange(ny), np.arange(nx), indexing="ij")
        L2, Y2, X2 = L + dz, Y + dy, X + dx
        ok = (L2 >= 0) & (L2 < nl) & (Y2 >= 0) & (Y2 < ny) & (X2 >= 0) & (X2 < nx)
        L, Y, X, L2, Y2, X2 = (a[ok] for a in (L, Y, X, L2, Y2, X2))
        ok = (~blocked[L, Y, X]) & (~blocked[L2, Y2, X2])
        if dz != 0 and between.size:
            Lb = np.minimum(L, L2)
            ok &= (~between[Lb, Y, X]) & (~between[Lb, Y2, X2])
        if not corner_cut:
            for sz, sy, sx in itertools.product((0, 1), (0, 1), (0, 1)):
                if (sz and not dz) or (sy and not dy) or (sx and not dx):
                    continue
                ok &= ~blocked[L + sz * dz, Y + sy * dy, X + sx * dx]
        L, Y, X, L2, Y2, X2 = (a[ok] for a in (L, Y, X, L2, Y2, X2))
        vz = levels[L2] - levels[L]
        cost = np.sqrt((dx * res) ** 2 + (dy * res) ** 2 + vz**2)
        rows.append(idx[L, Y, X])
        cols.append(idx[L2, Y2, X2])
        w.append(cost)
    n = nl * ny * nx
    return coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n)).tocsr()


def random_grid(rng: np.random.Generator, nl: int, ny: int, nx: int, p: float) -> OccupancyGrid:
    data = rng.random((nl, ny, nx)) < p
    levels = np.cumsum(rng.uniform(4.0, 12.0, nl)) + 40.0
    return OccupancyGrid(data, float(rng.choice([1.0, 2.0, 5.0])), (0.0, 0.0), tuple(levels))


def free_cells(mask2d: np.ndarray, rng: np.random.Generator, k: int) -> list[tuple[int, int]]:
    ys, xs = np.nonzero(~mask2d)
    pick = rng.choice(len(ys), size=min(k, len(ys)), replace=False)
    return [(int(ys[i]), int(xs[i])) for i in pick]


@pytest.mark.parametrize("heuristic", ["euclidean", "octile"])
@pytest.mark.parametrize("corner_cut", [True, False])
def test_astar3d_paper_protocol_equals_dijkstra(heuristic: str, corner_cut: bool) -> None:
    rng = np.random.default_rng(7 + corner_cut)
    checked = 0
    for _ in range(12):
        grid = random_grid(rng, int(rng.integers(2, 5)), int(rng.integers(8, 25)),
                           int(rng.integers(8, 25)), float(rng.uniform(0.1, 0.35)))
        planner = AStar3D(heuristic=heuristic, corner_cutting=corner_cut, paper_inflation=0)
        blocked = grid.data
        G = reference_graph(blocked, np.zeros((0, 0, 0), bool), grid.resolution,
                            np.asarray(grid.levels), True, corner_cut)
        nl, ny, nx = grid.shape
        for (sy, sx), (gy, gx) in zip(free_cells(blocked[0], rng, 4), free_cells(blocked[0], rng, 4),
                                      strict=False):
            s = sy * nx + sx
            t = gy * nx + gx
            ref = dijkstra(G, indices=s)[t]
            sx_, sy_ = grid.cell_center(sy, sx)
            gx_, gy_ = grid.cell_center(gy, gx)
            h0 = grid.levels[0]
            r = planner.plan(Problem((sx_, sy_, h0), (gx_, gy_, h0), grid=grid))
            if math.isinf(ref):
                assert r.status == "no_path"
            else:
                assert r.status == "solved"
                assert r.info["grid_cost_m"] == pytest.approx(ref, abs=1e-9)
                assert r.length_m == pytest.approx(ref, abs=1e-9)
            checked += 1
    assert checked >= 40


@pytest.mark.parametrize("heuristic", ["euclidean", "octile"])
def test_astar2d_equals_dijkstra_per_level(heuristic: str) -> None:
    rng = np.random.default_rng(11)
    for _ in range(10):
        grid = random_grid(rng, 3, int(rng.integers(10, 30)), int(rng.integers(10, 30)),
                           float(rng.uniform(0.1, 0.3)))
        planner = AStar2D(heuristic=heuristic)
        nl, ny, nx = grid.shape
        # paper protocol with zero inflation: blocked = data
        planner = AStar2D(heuristic=heuristic, paper_inflation=0)
        union = grid.data.any(axis=0)
        for (sy, sx), (gy, gx) in zip(free_cells(union, rng, 3), free_cells(union, rng, 3),
                                      strict=False):
            best = math.inf
            for L, h in enumerate(grid.levels):
                G = reference_graph(grid.data[L:L + 1], np.zeros((0, 0, 0), bool),
                                    grid.resolution, np.array([h]), False, True)
                c = dijkstra(G, indices=sy * nx + sx)[gy * nx + gx]
                best = min(best, c + 2 * h)
            p0 = (*grid.cell_center(sy, sx), 0.0)
            p1 = (*grid.cell_center(gy, gx), 0.0)
            r = planner.plan(Problem(p0, p1, grid=grid))
            if math.isinf(best):
                assert r.status == "no_path"
            else:
                assert r.length_m == pytest.approx(best, abs=1e-9)


def test_margin_mode_equals_dijkstra_with_level_change_rules() -> None:
    rng = np.random.default_rng(3)
    n_checked = 0
    for _ in range(8):
        grid = random_grid(rng, 4, 24, 24, 0.04)
        margin = float(rng.uniform(0.0, 2.0)) * grid.resolution
        prep = prepare_lattice(grid, margin, three_d=True)
        blocked = prep.blocked.astype(bool)
        between = prep.between.astype(bool)
        G = reference_graph(blocked, between, grid.resolution, np.asarray(grid.levels), True, True)
        planner = AStar3D(heuristic="octile")
        nl, ny, nx = grid.shape
        for (sy, sx), (gy, gx) in zip(free_cells(blocked[1], rng, 3), free_cells(blocked[1], rng, 3),
                                      strict=False):
            h = grid.levels[1]
            s = (1 * ny + sy) * nx + sx
            t = (1 * ny + gy) * nx + gx
            ref = dijkstra(G, indices=s)[t]
            p0 = (*grid.cell_center(sy, sx), h)
            p1 = (*grid.cell_center(gy, gx), h)
            r = planner.plan(Problem(p0, p1, grid=grid, margin_m=margin))
            if math.isinf(ref):
                assert r.status == "no_path"
            else:
                assert r.info["grid_cost_m"] == pytest.approx(ref, abs=1e-9)
            n_checked += 1
    assert n_checked >= 16


def test_manhattan_never_below_optimum() -> None:
    rng = np.random.default_rng(5)
    for _ in range(10):
        grid = random_grid(rng, 3, 20, 20, 0.25)
        opt = AStar3D(heuristic="octile", paper_inflation=0)
        man = AStar3D(heuristic="manhattan", paper_inflation=0)
        for (sy, sx), (gy, gx) in zip(free_cells(grid.data[0], rng, 4),
                                      free_cells(grid.data[0], rng, 4), strict=False):
            h = grid.levels[0]
            pr = Problem((*grid.cell_center(sy, sx), h), (*grid.cell_center(gy, gx), h), grid=grid)
            a, b = opt.plan(pr), man.plan(pr)
            assert a.status == b.status
            if a.solved:
                assert b.length_m >= a.length_m - 1e-9


def test_unreachable_goal_is_no_path_not_an_exception() -> None:
    data = np.zeros((2, 20, 20), bool)
    data[:, 8:13, 8:13] = True
    data[:, 10, 10] = False  # a free cell walled in on every level
    grid = OccupancyGrid(data, 1.0, (0.0, 0.0), (55.0, 65.0))
    for cls in (AStar2D, AStar3D):
        r = cls(paper_inflation=0).plan(Problem((0.5, 0.5, 0), (10.5, 10.5, 0), grid=grid))
        assert r.status == "no_path"
        assert r.expansions is not None and r.expansions > 0
        assert r.waypoints == ()
