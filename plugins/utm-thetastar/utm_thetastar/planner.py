"""Theta* and Lazy Theta* planners for utm-toolkit, registered by entry point.

Built on the toolkit's grid-planner base (:mod:`utm_toolkit.planners.grid`): rasters,
margins (per-building regulation margins included), the paper's protocol, endpoints and
routes are the base's; this module supplies the any-angle search kernel and nothing else.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import numpy as np

from utm_toolkit.planners.base import NO_PATH, SOLVED, TIMEOUT, Option, PlannerSpecs
from utm_toolkit.planners.grid import GRID_OPTIONS, GridPlanner, GridQuery, SearchOutcome

_OPTIONS = (
    Option("mode", str, "3d", "2d: each flight level separately, best level wins (like "
           "astar2d); 3d: moves between levels too (like astar3d)", choices=("2d", "3d")),
    *GRID_OPTIONS,
    Option("landing_bound", bool, True, "heuristic: straight line to the lowest landing "
           "level above the goal plus the vertical landing leg (admissible, tighter than the "
           "plain straight line for ground goals: ~20x fewer expansions); false = the plain "
           "straight line"),
)


class ThetaStar(GridPlanner):
    """Theta*: any-angle A* on the occupancy grid (Nash, Daniel, Koenig & Felner 2007)."""

    name: ClassVar[str] = "thetastar"
    summary: ClassVar[str] = "any-angle Theta* on the occupancy grid (2D per level or 3D)"
    options: ClassVar[tuple[Option, ...]] = _OPTIONS
    specs: ClassVar[PlannerSpecs] = PlannerSpecs(
        deterministic=True, optimal="none", complete="resolution",
        airspaces=frozenset({"levels", "band"}))
    #: a 3D route may take off to, and land from, any level its column reaches
    terminal_levels: ClassVar[str] = "all"
    lazy: ClassVar[bool] = False

    def __init__(self, **opts: Any) -> None:
        super().__init__(**opts)
        self._ws: Any = None

    def clear(self) -> None:
        super().clear()
        self._ws = None

    def warm_up(self) -> None:
        _warm_up()

    def search(self, query: GridQuery) -> SearchOutcome:
        from ._core import SOLVED_CODE, TIMEOUT_CODE, Workspace

        lat = query.lattice
        grid = lat.grid
        if self._ws is None or self._ws.shape != lat.shape:
            self._ws = Workspace(lat.shape)
        res = grid.resolution
        ox, oy = grid.origin
        s, g = query.problem.start, query.problem.goal
        sx, sy = (s[0] - ox) / res, (s[1] - oy) / res
        gx, gy = (g[0] - ox) / res, (g[1] - oy) / res
        t0 = time.perf_counter()
        status, _cost, exp, path = self._ws.search(
            lat.padded_blocked, lat.padded_between, np.asarray(grid.levels, float), res, sx,
            sy, gx, gy, g[2], [(t.node, t.cost_m) for t in query.starts],
            [(t.node, t.cost_m) for t in query.goals], query.three_d, self.lazy,
            query.deadline, landing_bound=bool(self.config["landing_bound"]))
        ms = (time.perf_counter() - t0) * 1e3
        if status == TIMEOUT_CODE:
            return SearchOutcome(TIMEOUT, expansions=exp, search_ms=ms)
        if status != SOLVED_CODE:
            return SearchOutcome(NO_PATH, expansions=exp, search_ms=ms)
        _, ny, nx = lat.shape
        per = ny * nx
        L = path // per
        iy, ix = (path % per) // nx, path % nx
        pts = self.cell_centres(lat, np.column_stack([L, iy, ix]))
        # the kernel places vertices in the start's and the goal's own cells at the points
        scy, scx = grid.cell_of(s[0], s[1])
        gcy, gcx = grid.cell_of(g[0], g[1])
        pts[(iy == scy) & (ix == scx), :2] = s[:2]
        pts[(iy == gcy) & (ix == gcx), :2] = g[:2]
        cell0 = (int(L[0]), int(iy[0]), int(ix[0]))
        cell1 = (int(L[-1]), int(iy[-1]), int(ix[-1]))
        first = next(i for i, t in enumerate(query.starts) if t.node == cell0)
        last = next(i for i, t in enumerate(query.goals) if t.node == cell1)
        return SearchOutcome(SOLVED, pts, first, last, exp, ms,
                             {"levels_used": sorted({int(v) for v in L})})


class LazyThetaStar(ThetaStar):
    """Lazy Theta*: line of sight checked at expansion only (Nash, Koenig & Tovey 2010)."""

    name: ClassVar[str] = "lazythetastar"
    summary: ClassVar[str] = "Lazy Theta* (fewer line-of-sight checks) on the occupancy grid"
    lazy: ClassVar[bool] = True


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
    for lazy in (False, True):
        ws.search(pad_mask(blocked), pad_slabs(blocked[:1], 2), np.array([1.0, 2.0]), 1.0,
                  0.5, 0.5, 1.5, 1.5, 1.0, [((0, 0, 0), 0.0), ((1, 0, 0), 1.0)],
                  [((0, 1, 1), 0.0), ((1, 1, 1), 1.0)], True, lazy, math.inf)
    _WARM = True
