"""Theta* and Lazy Theta* planners for utm-toolkit, registered by entry point."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from utm_toolkit.errors import PlanningError
from utm_toolkit.planners.base import (
    NO_PATH,
    SOLVED,
    TIMEOUT,
    BasePlanner,
    Option,
    PlanResult,
    Problem,
    route_length,
)

_OPTIONS = (
    Option("mode", str, "3d", "2d: each flight level separately, best level wins (like "
           "astar2d); 3d: moves between levels too (like astar3d)", choices=("2d", "3d")),
    Option("reduce", int, 1, "k x k block reduction of the grid before planning (any "
           "occupied -> occupied); 1 = none", min=1, max=1000),
    Option("paper_inflation", int, 0, "the paper's square inflation in cells (and k // 10 "
           "levels up), applied before the reduction; 0 = off, then the margin inflation is "
           "used. The paper's protocol promises no clearance", min=0, max=10000),
    Option("resolution_m", float, 0.0, "cell size (m) when the problem has only a World and "
           "it is rasterised; 0 = the rasteriser's default", min=0.0),
    Option("landing_bound", bool, True, "heuristic: straight line to the lowest landing "
           "level above the goal plus the vertical landing leg (admissible, tighter than the "
           "plain straight line for ground goals: ~20x fewer expansions); false = the plain "
           "straight line"),
)




_RASTERS: dict[tuple[int, float, bool], tuple[Any, Any]] = {}


def _grid_for(problem: Problem, resolution_m: float, paper: bool) -> Any:
    """The problem's grid, or its world rasterised the way the toolkit's grid A* does it
    (`world_planning_grid`: with a margin every building reaching a level's band is in that
    level, low buildings included, which the margin inflation relies on). Cached per world
    object, so a comparison on one world rasterises it once."""
    if problem.grid is not None:
        return problem.grid
    from utm_toolkit.planners.astar_grid import world_planning_grid

    world = problem.world
    assert world is not None
    key = (id(world), float(resolution_m), paper)
    hit = _RASTERS.get(key)
    if hit is not None and hit[0] is world:
        return hit[1]
    grid = world_planning_grid(world, float(resolution_m), paper=paper)
    if len(_RASTERS) >= 4:
        _RASTERS.clear()
    _RASTERS[key] = (world, grid)
    return grid


def _margin(problem: Problem) -> float:
    """The margin (m); with a regulation profile the largest per-building margin, since
    the grid does not know which building a cell belongs to."""
    if problem.regulation and problem.world is not None:
        m = problem.world.building_margins(problem.margin_m, problem.regulation)
        return float(np.max(m)) if len(m) else problem.margin_m
    return problem.margin_m


@dataclass(frozen=True)
class _Prepared:
    """A source grid made ready for search: reduced/inflated grid, its blocked masks
    (``[L, iy, ix]`` per level and per slab between levels) and their padded flat copies."""

    source: Any
    grid: Any
    level_block: np.ndarray
    slab_block: np.ndarray
    level_padded: np.ndarray
    slab_padded: np.ndarray
    margin: float


_WARM = False


def _warm_up() -> None:
    """Compile (or load from numba's cache) the kernel on a tiny grid, once per process, so
    neither ``time_ms`` nor the time budget pays for it."""
    global _WARM
    if _WARM:
        return
    from ._core import Workspace, pad_mask, pad_slabs

    blocked = np.zeros((2, 2, 2), np.bool_)
    ws = Workspace((2, 2, 2))
    cost = np.zeros(2)
    for lazy in (False, True):
        ws.search(pad_mask(blocked), pad_slabs(blocked[:1], 2), np.array([1.0, 2.0]), 1.0,
                  0.5, 0.5, 1.5, 1.5, 1.0, cost, cost, True, lazy, math.inf)
    _WARM = True


class ThetaStar(BasePlanner):
    """Theta*: any-angle A* on the occupancy grid (Nash, Daniel, Koenig & Felner 2007)."""

    name: ClassVar[str] = "thetastar"
    summary: ClassVar[str] = "any-angle Theta* on the occupancy grid (2D per level or 3D)"
    options: ClassVar[tuple[Option, ...]] = _OPTIONS
    lazy: ClassVar[bool] = False

    def __init__(self, **opts: Any) -> None:
        super().__init__(**opts)
        # Prepared (reduced, inflated, padded) grids by source grid and margin: a comparison
        # plans many pairs on one grid with one planner instance.
        self._prepared: dict[tuple[int, float], _Prepared] = {}
        self._workspace: Any = None

    def _prepare(self, problem: Problem) -> _Prepared:
        cfg = self.config
        src = _grid_for(problem, cfg["resolution_m"], cfg["paper_inflation"] > 0)
        margin = _margin(problem)
        key = (id(src), margin)
        hit = self._prepared.get(key)
        if hit is None or hit.source is not src:
            from ._core import pad_mask, pad_slabs

            paper = cfg["paper_inflation"] > 0
            grid = src.inflate_paper(cfg["paper_inflation"]) if paper else src
            grid = grid.reduce(cfg["reduce"])
            level_block, slab_block = _block_masks(grid, margin, paper)
            if len(self._prepared) >= 4:
                self._prepared.clear()
            hit = self._prepared[key] = _Prepared(
                src, grid, level_block, slab_block, pad_mask(level_block),
                pad_slabs(slab_block, grid.n_levels), margin)
        return hit

    def _workspace_for(self, shape: tuple[int, int, int]) -> Any:
        from ._core import Workspace

        ws = self._workspace
        if ws is None or ws.shape != shape:
            _warm_up()  # compile (or load) the kernel before any clock starts
            ws = self._workspace = Workspace(shape)
        return ws

    def plan(self, problem: Problem) -> PlanResult:
        """Plan on the grid; see the package README for the margin argument.

        ``time_ms`` is the search time; grid preparation is ``info['prep_ms']``.

        Raises
        ------
        PlanningError
            Start or goal outside the grid, below the ground, or inside the margin on
            every level.
        """
        from ._core import NO_PATH_CODE, SOLVED_CODE, TIMEOUT_CODE

        _warm_up()
        t_prep = time.perf_counter()
        # The budget covers preparation and search; the kernel checks the clock itself.
        deadline = t_prep + problem.time_budget_s
        cfg = self.config
        paper = cfg["paper_inflation"] > 0
        prep = self._prepare(problem)
        grid, level_block, margin = prep.grid, prep.level_block, prep.margin
        for what, pt in (("start", problem.start), ("goal", problem.goal)):
            if pt[2] < -1e-6:
                raise PlanningError(f"{what} z = {pt[2]:g} m is below the ground (z >= 0 expected)")
        heights = np.asarray(grid.levels, dtype=float)
        nl = grid.n_levels
        s_cell = grid.locate(problem.start, "start")
        g_cell = grid.locate(problem.goal, "goal")
        start_cost = _column_costs(grid, level_block, margin, paper, problem.start, s_cell)
        goal_cost = _column_costs(grid, level_block, margin, paper, problem.goal, g_cell)
        for what, cost_m, pt in (("start", start_cost, problem.start),
                                 ("goal", goal_cost, problem.goal)):
            if not np.isfinite(cost_m).any():
                detail = (f"is in an obstacle (after the paper's {cfg['paper_inflation']}-cell "
                          "inflation) on every level" if paper else
                          f"is within the {margin:g} m margin of a building (plus the grid's "
                          f"{grid.resolution / math.sqrt(2):.2f} m cell slack) on every level")
                raise PlanningError(f"{what} ({pt[0]:g}, {pt[1]:g}, {pt[2]:g}) {detail}")
        ws = self._workspace_for(grid.shape)
        prep_ms = (time.perf_counter() - t_prep) * 1e3
        res = grid.resolution
        ox, oy = grid.origin
        sx, sy = (problem.start[0] - ox) / res, (problem.start[1] - oy) / res
        gx, gy = (problem.goal[0] - ox) / res, (problem.goal[1] - oy) / res
        gz = problem.goal[2]

        t0 = time.perf_counter()
        best: tuple[float, np.ndarray] | None = None
        expansions = 0
        timed_out = False
        if cfg["mode"] == "3d":
            runs = [(start_cost, goal_cost, True)]
        else:
            # each level on its own; the levels' costs outside it are inf
            runs = []
            for lv in range(nl):
                if not (math.isfinite(start_cost[lv]) and math.isfinite(goal_cost[lv])):
                    continue
                only = np.full(nl, np.inf)
                sc_l, gc_l = only.copy(), only.copy()
                sc_l[lv], gc_l[lv] = start_cost[lv], goal_cost[lv]
                runs.append((sc_l, gc_l, False))
        for sc_l, gc_l, vertical in runs:
            status, cost, exp, path = ws.search(
                prep.level_padded, prep.slab_padded, heights, res, sx, sy, gx, gy, gz,
                sc_l, gc_l, vertical, self.lazy, deadline,
                landing_bound=bool(cfg["landing_bound"]))
            expansions += exp
            if status == TIMEOUT_CODE:
                timed_out = True
                break
            if status == SOLVED_CODE and (best is None or cost < best[0]):
                best = (cost, path)
            assert status in (SOLVED_CODE, NO_PATH_CODE)
        elapsed = (time.perf_counter() - t0) * 1e3
        info: dict[str, Any] = {"prep_ms": prep_ms, "grid_shape": list(grid.shape),
                                "cell_m": res, "protocol": "paper" if paper else "margin"}
        if timed_out:
            return self.result(problem, TIMEOUT, time_ms=elapsed, expansions=int(expansions),
                               margin_m=margin, info=info,
                               message=f"the {problem.time_budget_s:g} s time budget ran out "
                               f"after {expansions} expansions")
        if best is None:
            return self.result(problem, NO_PATH, time_ms=elapsed, expansions=int(expansions),
                               margin_m=margin, info=info,
                               message="the goal is not reachable on this grid")
        _, path = best
        wps = _waypoints(path, 0, grid, problem)
        per = grid.shape[1] * grid.shape[2]
        info["levels_used"] = sorted({int(n) // per for n in path})
        return self.result(
            problem, SOLVED, waypoints=wps, length_m=route_length(wps), time_ms=elapsed,
            expansions=int(expansions), margin_m=margin, info=info,
        )


class LazyThetaStar(ThetaStar):
    """Lazy Theta*: line of sight checked at expansion only (Nash, Koenig & Tovey 2010)."""

    name: ClassVar[str] = "lazythetastar"
    summary: ClassVar[str] = "Lazy Theta* (fewer line-of-sight checks) on the occupancy grid"
    lazy: ClassVar[bool] = True


def _block_masks(grid: Any, margin: float, paper: bool) -> tuple[np.ndarray, np.ndarray]:
    """Blocked cells ``[L, iy, ix]`` on each level and in each slab between two levels."""
    nl, ny, nx = grid.shape
    lv = grid.levels
    slab = np.zeros((max(nl - 1, 1), ny, nx), dtype=np.bool_)
    if paper:
        level_block = np.array(grid.data, dtype=np.bool_)
        for k in range(nl - 1):
            slab[k] = level_block[k] | level_block[k + 1]
    else:
        level_block = np.stack([grid.clearance_mask(h, h, margin) for h in lv])
        for k in range(nl - 1):
            slab[k] = grid.clearance_mask(lv[k], lv[k + 1], margin)
    return np.ascontiguousarray(level_block), slab


def _column_costs(grid: Any, level_block: np.ndarray, margin: float, paper: bool,
                  point: tuple[float, float, float], cell: tuple[int, int]) -> np.ndarray:
    """Per level: the vertical leg's length (m) from the point's altitude to the level above
    its cell, inf when that column comes within the margin (paper protocol: when the cell is
    occupied on a level the leg passes)."""
    nl = grid.n_levels
    lv = grid.levels
    z = float(point[2])
    out = np.full(nl, np.inf)
    for L in range(nl):
        if level_block[L][cell]:
            continue
        lo, hi = min(z, lv[L]), max(z, lv[L])
        if paper:
            passes = [k for k in range(nl) if lo - 1e-9 <= lv[k] <= hi + 1e-9]
            ok = not any(level_block[k][cell] for k in passes)
        else:
            ok = hi - lo <= 1e-6 or not grid.clearance_mask(lo, hi, margin)[cell]
        if ok:
            out[L] = hi - lo
    return out


def _waypoints(path: np.ndarray, lv_off: int, grid: Any, problem: Problem
               ) -> list[tuple[float, float, float]]:
    """World waypoints: take-off column, the any-angle vertices, landing column."""
    _, ny, nx = grid.shape
    per = ny * nx
    sc = grid.cell_of(problem.start[0], problem.start[1])
    gc = grid.cell_of(problem.goal[0], problem.goal[1])
    sx, sy, sz = problem.start
    gx, gy, gz = problem.goal
    pts: list[tuple[float, float, float]] = [(sx, sy, sz)]
    for n in path:
        L = int(n) // per + lv_off
        c = int(n) % per
        iy, ix = c // nx, c % nx
        h = grid.levels[L]
        if (iy, ix) == sc:
            pts.append((sx, sy, h))
        elif (iy, ix) == gc:
            pts.append((gx, gy, h))
        else:
            x, y = grid.cell_center(iy, ix)
            pts.append((float(x), float(y), h))
    h_end = pts[-1][2]
    pts.append((gx, gy, h_end))
    pts.append((gx, gy, gz))
    out = [pts[0]]
    for p in pts[1:]:
        if math.dist(p, out[-1]) > 1e-9:
            out.append(p)
    return out
