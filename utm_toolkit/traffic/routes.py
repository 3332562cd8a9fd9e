"""Solo routes on the flight-level lattice: take-off column, a string-pulled 2D path on one
level, landing column.

The 2D search is an 8-connected weighted A* on the level's unrestricted cells (numba,
:mod:`._route_kernels`), then the path is string-pulled: a straight segment is kept only when
every cell its closed supercover meets is unrestricted, so each of its points lies in an
unrestricted cell's square and keeps the margin (the lattice's slack argument). The legs a
flight is accepted with are certified by exact clearance when it is accepted
(:meth:`.core.TrafficContext.certify`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .lattice import Lattice

#: Heuristic weight of the 2D A*: routes within this factor of the lattice optimum, found
#: with far fewer expansions than the optimal search.
DEFAULT_WEIGHT = 1.2
#: Landmarks (ALT) are built for a level whose free cells are fewer than this share: there
#: the obstacles make the octile bound loose (streets, courtyards). Decided from the layer
#: alone, so a route never depends on which searches came before it.
LANDMARK_FREE_SHARE = 0.5


@dataclass(frozen=True, eq=False)
class LevelRoute:
    """A route cruising at one level: ``points`` (N, 3) from the start pad on the ground to
    the goal pad on the ground (m), take-off and landing columns included."""

    level: int
    points: np.ndarray
    length_m: float
    expansions: int

    @property
    def path2d(self) -> np.ndarray:
        """The cruise polyline's (x, y) (m), from above the start pad to above the goal."""
        return self.points[1:-1, :2]


class RouteFinder:
    """Solo routes between ground points on a :class:`Lattice`, cached per (start, goal,
    level)."""

    def __init__(self, lattice: Lattice, weight: float = DEFAULT_WEIGHT) -> None:
        self.lat = lattice
        self.weight = float(weight)
        self._stack = np.ascontiguousarray(lattice.free, dtype=np.uint8)
        self._layers = [self._stack[L] for L in range(lattice.n_levels)]
        _, ny, nx = lattice.shape
        n = ny * nx
        self._g = np.zeros(n, np.float64)
        self._parent = np.zeros(n, np.int64)
        self._stamp = np.zeros(n, np.int64)
        self._closed = np.zeros(n, np.int64)
        self._run = 2
        self._cache: dict[tuple, LevelRoute | None] = {}
        self.expansions = 0
        self.searches = 0
        self.landmark_s = 0.0
        self._no_lm = np.zeros((0, n), np.float32)
        self._lm: dict[int, np.ndarray] = {}

    def _landmarks(self, L: int) -> np.ndarray:
        """The level's landmark distance fields (ALT) when its free share is below
        LANDMARK_FREE_SHARE (built on its first search), else none."""
        lm = self._lm.get(L)
        if lm is not None:
            return lm
        if float(np.mean(self._layers[L])) >= LANDMARK_FREE_SHARE:
            self._lm[L] = self._no_lm
            return self._no_lm
        import time

        from ._route_kernels import dijkstra_2d

        t0 = time.perf_counter()
        layer = self._layers[L]
        ny, nx = layer.shape
        free = np.argwhere(layer != 0)
        # landmarks on the periphery: the free cells nearest the corners and edge middles
        targets = np.array([(0, 0), (0, nx // 2), (0, nx - 1), (ny // 2, nx - 1),
                            (ny - 1, nx - 1), (ny - 1, nx // 2), (ny - 1, 0), (ny // 2, 0)])
        lm = np.empty((len(targets), ny * nx), np.float32)
        for k, (ty, tx) in enumerate(targets):
            c = free[int(np.argmin((free[:, 0] - ty) ** 2 + (free[:, 1] - tx) ** 2))]
            dijkstra_2d(layer, int(c[0]), int(c[1]), lm[k])
        self._lm[L] = lm
        self.landmark_s += time.perf_counter() - t0
        return lm

    def pad_levels(self, x: float, y: float) -> np.ndarray:
        """Levels reachable by a vertical column from the ground at (x, y)."""
        iy, ix = self.lat.cell_of(x, y)
        if not self.lat.in_grid(iy, ix):
            return np.zeros(0, np.int64)
        return np.array([L for L in range(self.lat.n_levels)
                         if self.lat.column_free(-1, L)[iy, ix]], dtype=np.int64)

    def route(self, start: tuple[float, float], goal: tuple[float, float], level: int,
              bound_m: float = math.inf) -> LevelRoute | None:
        """The route at ``level`` from ground point ``start`` to ``goal`` (x, y in m), or
        None when a column is restricted, the level does not connect them or the search
        exceeds ``bound_m`` of 2D lattice length."""
        key = (round(start[0], 6), round(start[1], 6), round(goal[0], 6), round(goal[1], 6),
               int(level))
        if key in self._cache:
            hit = self._cache[key]
            if hit is not None or math.isinf(bound_m):
                return hit
        out = self._search(start, goal, int(level), bound_m)
        if out is not None or math.isinf(bound_m):
            self._cache[key] = out
        return out

    def _search(self, start: tuple[float, float], goal: tuple[float, float], L: int,
                bound_m: float) -> LevelRoute | None:
        from ._route_kernels import astar_2d, string_pull

        lat = self.lat
        sy, sx = lat.cell_of(*start)
        gy, gx = lat.cell_of(*goal)
        if not (lat.in_grid(sy, sx) and lat.in_grid(gy, gx)):
            return None
        col = lat.column_free(-1, L)
        if not (col[sy, sx] and col[gy, gx]):
            return None
        layer = self._layers[L]
        self._run += 2
        res = lat.resolution
        bound = bound_m / res if math.isfinite(bound_m) else math.inf
        cost, exp, path = astar_2d(layer, sy, sx, gy, gx, self.weight, bound, self._g,
                                   self._parent, self._stamp, self._closed, self._run,
                                   self._landmarks(L))
        self.expansions += int(exp)
        self.searches += 1
        if not math.isfinite(cost):
            return None
        ox, oy = lat.origin
        # cell units; the pads' exact positions at both ends, the start and goal cell
        # centres next to them (a hop inside one cell, always safe)
        centres = path[:, ::-1].astype(np.float64) + 0.5  # (x, y) in cell units
        s = np.array([(start[0] - ox) / res, (start[1] - oy) / res])
        g = np.array([(goal[0] - ox) / res, (goal[1] - oy) / res])
        pts = np.vstack([s, centres, g])
        keep = string_pull(layer, pts)
        xy = pts[keep] * res + np.array([ox, oy])
        xy[0] = start
        xy[-1] = goal
        xy = _dedupe(xy)
        h = lat.levels[L]
        p3 = np.column_stack([xy, np.full(len(xy), h)])
        points = np.vstack([[start[0], start[1], 0.0], p3, [goal[0], goal[1], 0.0]])
        seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
        points = points[np.concatenate([[True], seg > 1e-9])]
        length = float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())
        return LevelRoute(L, points, length, int(exp))


def _dedupe(xy: np.ndarray) -> np.ndarray:
    keep = np.concatenate([[True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-9])
    return xy[keep]
