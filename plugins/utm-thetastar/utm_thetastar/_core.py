"""Numba kernels: supercover line of sight and (Lazy) Theta* over a stack of flight levels.

Horizontal coordinates are in cell units (cell ``(iy, ix)`` covers ``[ix, ix+1] x [iy, iy+1]``,
its centre is ``(ix + 0.5, iy + 0.5)``); altitudes are metres; costs are metres.
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numba import njit

# Boundary tolerance in cell units: a segment that comes within EPS of a cell's edge counts as
# touching it, so float rounding can only make the test stricter.
EPS = 1e-9


@njit(cache=True)
def segment_free(mask: np.ndarray, x1: float, y1: float, x2: float, y2: float) -> bool:
    """True when every cell whose closed square the segment touches is free (mask False).

    A supercover: cells met only at an edge or a corner are included, so both cells at an
    exact corner crossing are tested. Cells outside the grid count as blocked.
    """
    ny, nx = mask.shape
    if x1 > x2:
        x1, y1, x2, y2 = x2, y2, x1, y1
    dx = x2 - x1
    i0 = math.ceil(x1 - EPS) - 1
    i1 = math.floor(x2 + EPS)
    for i in range(i0, i1 + 1):
        xa = max(float(i), x1)
        xb = min(float(i + 1), x2)
        if xa > xb:
            # Column i is touched only within EPS of x1/x2: take the endpoint itself.
            xa = min(max(xa, x1), x2)
            xb = xa
        if dx > 0.0:
            ya = y1 + (xa - x1) * (y2 - y1) / dx
            yb = y1 + (xb - x1) * (y2 - y1) / dx
        else:
            ya = y1
            yb = y2
        lo = min(ya, yb)
        hi = max(ya, yb)
        j0 = math.ceil(lo - EPS) - 1
        j1 = math.floor(hi + EPS)
        for j in range(j0, j1 + 1):
            if i < 0 or i >= nx or j < 0 or j >= ny:
                return False
            if mask[j, i]:
                return False
    return True


@njit(cache=True)
def line_of_sight(level_block: np.ndarray, slab_block: np.ndarray, heights: np.ndarray,
                  l1: int, x1: float, y1: float, l2: int, x2: float, y2: float) -> bool:
    """Segment from (x1, y1) on level l1 to (x2, y2) on level l2 is free.

    On one level the level's mask is used; a segment between levels is cut where it crosses
    each level altitude and every piece is tested against the mask of the slab it lies in
    (which blocks a cell when the vertical segment between the two levels above its centre
    comes too close to an obstacle).
    """
    if l1 == l2:
        return segment_free(level_block[l1], x1, y1, x2, y2)
    if l1 > l2:
        l1, x1, y1, l2, x2, y2 = l2, x2, y2, l1, x1, y1
    total = heights[l2] - heights[l1]
    for k in range(l1, l2):
        ta = (heights[k] - heights[l1]) / total
        tb = (heights[k + 1] - heights[l1]) / total
        xa = x1 + ta * (x2 - x1)
        ya = y1 + ta * (y2 - y1)
        xb = x1 + tb * (x2 - x1)
        yb = y1 + tb * (y2 - y1)
        if not segment_free(slab_block[k], xa, ya, xb, yb):
            return False
    return True


@njit(cache=True)
def _pos(n: int, ny: int, nx: int, sc: int, sx: float, sy: float, gc: int, gx: float,
         gy: float) -> tuple[int, float, float]:
    """(level, x, y) of node ``n``: the exact start/goal point in their cells, else the centre."""
    per = ny * nx
    lv = n // per
    c = n - lv * per
    if c == sc:
        return lv, sx, sy
    if c == gc:
        return lv, gx, gy
    iy = c // nx
    ix = c - iy * nx
    return lv, ix + 0.5, iy + 0.5


@njit(cache=True)
def _dist(l1: int, x1: float, y1: float, l2: int, x2: float, y2: float, heights: np.ndarray,
          res: float) -> float:
    dx = (x2 - x1) * res
    dy = (y2 - y1) * res
    dz = heights[l2] - heights[l1]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def theta_star(level_block: np.ndarray, slab_block: np.ndarray, heights: np.ndarray,
               res: float, sx: float, sy: float, gx: float, gy: float, gz: float,
               start_cost: np.ndarray, goal_cost: np.ndarray, vertical: bool,
               lazy: bool) -> tuple[np.ndarray, float, int]:
    """Theta* (or Lazy Theta*) from the start column to the goal column.

    Parameters
    ----------
    level_block, slab_block
        ``[L, iy, ix]`` blocked cells on each level and in each slab between levels.
    heights
        Level altitudes (m). ``res``: cell size (m).
    sx, sy, gx, gy
        Start/goal horizontal position in cell units; ``gz`` the goal altitude (m).
    start_cost, goal_cost
        Per level: vertical take-off (landing) length in metres to (from) that level, inf
        where the column is blocked.
    vertical
        Allow moves between levels (3D); otherwise search each level's plane only.
    lazy
        Lazy Theta*: assume line of sight on relaxation, verify at expansion.

    Returns
    -------
    path, cost, expansions
        Node ids (``level * ny * nx + iy * nx + ix``) from start to goal (empty if none),
        the route length in metres (take-off and landing included) and the number of
        expanded nodes.
    """
    nl, ny, nx = level_block.shape
    per = ny * nx
    n_all = nl * per
    sc = int(math.floor(sy)) * nx + int(math.floor(sx))
    gc = int(math.floor(gy)) * nx + int(math.floor(gx))
    g = np.full(n_all, np.inf)
    parent = np.full(n_all, -1, dtype=np.int64)
    closed = np.zeros(n_all, dtype=np.bool_)
    heap = [(0.0, np.int64(0))]
    heap.pop()

    def heur(lv: int, x: float, y: float) -> float:
        dx = (gx - x) * res
        dy = (gy - y) * res
        dz = gz - heights[lv]
        return math.sqrt(dx * dx + dy * dy + dz * dz)

    for lv in range(nl):
        if math.isfinite(start_cost[lv]) and not level_block[lv, sc // nx, sc % nx]:
            n = lv * per + sc
            g[n] = start_cost[lv]
            parent[n] = n
            heapq.heappush(heap, (g[n] + heur(lv, sx, sy), np.int64(n)))

    best = np.inf
    best_node = -1
    expansions = 0
    while len(heap) > 0:
        f, n_ = heapq.heappop(heap)
        n = int(n_)
        if f >= best:
            break
        if closed[n]:
            continue
        ln, xn, yn = _pos(n, ny, nx, sc, sx, sy, gc, gx, gy)
        if lazy and parent[n] != n:
            p = parent[n]
            lp, xp, yp = _pos(p, ny, nx, sc, sx, sy, gc, gx, gy)
            if not line_of_sight(level_block, slab_block, heights, lp, xp, yp, ln, xn, yn):
                # Lazy Theta* path 1 failed: take the best closed neighbour as parent.
                g[n] = np.inf
                cn = n - ln * per
                iy = cn // nx
                ix = cn - iy * nx
                for dl in range(-1 if vertical else 0, 2 if vertical else 1):
                    l2 = ln + dl
                    if l2 < 0 or l2 >= nl:
                        continue
                    for dy in range(-1, 2):
                        for dx in range(-1, 2):
                            if dl == 0 and dx == 0 and dy == 0:
                                continue
                            jy = iy + dy
                            jx = ix + dx
                            if jy < 0 or jy >= ny or jx < 0 or jx >= nx:
                                continue
                            m = l2 * per + jy * nx + jx
                            if not closed[m]:
                                continue
                            lm, xm, ym = _pos(m, ny, nx, sc, sx, sy, gc, gx, gy)
                            if not line_of_sight(level_block, slab_block, heights,
                                                 lm, xm, ym, ln, xn, yn):
                                continue
                            c = g[m] + _dist(lm, xm, ym, ln, xn, yn, heights, res)
                            if c < g[n]:
                                g[n] = c
                                parent[n] = m
                if not math.isfinite(g[n]):
                    continue  # no closed neighbour sees it; another push may reach it
        closed[n] = True
        expansions += 1
        cn = n - ln * per
        if cn == gc and math.isfinite(goal_cost[ln]):
            total = g[n] + goal_cost[ln]
            if total < best:
                best = total
                best_node = n
        iy = cn // nx
        ix = cn - iy * nx
        p = parent[n]
        lp, xp, yp = _pos(p, ny, nx, sc, sx, sy, gc, gx, gy)
        for dl in range(-1 if vertical else 0, 2 if vertical else 1):
            l2 = ln + dl
            if l2 < 0 or l2 >= nl:
                continue
            for dy in range(-1, 2):
                for dx in range(-1, 2):
                    if dl == 0 and dx == 0 and dy == 0:
                        continue
                    jy = iy + dy
                    jx = ix + dx
                    if jy < 0 or jy >= ny or jx < 0 or jx >= nx:
                        continue
                    if level_block[l2, jy, jx]:
                        continue
                    m = l2 * per + jy * nx + jx
                    if closed[m]:
                        continue
                    lm, xm, ym = _pos(m, ny, nx, sc, sx, sy, gc, gx, gy)
                    # Path 2 (edge from n) is valid: between two free cell centres on one
                    # level the inflation's slack covers it; otherwise test it.
                    cm = m - l2 * per
                    if dl == 0 and cn != sc and cn != gc and cm != sc and cm != gc:
                        edge_ok = True
                    else:
                        edge_ok = line_of_sight(level_block, slab_block, heights,
                                                ln, xn, yn, lm, xm, ym)
                    if lazy:
                        # Optimistic path 1; verified when m is expanded.
                        cand = g[p] + _dist(lp, xp, yp, lm, xm, ym, heights, res)
                        par = p
                        if not edge_ok and p == n:
                            continue
                    elif line_of_sight(level_block, slab_block, heights, lp, xp, yp,
                                       lm, xm, ym):
                        cand = g[p] + _dist(lp, xp, yp, lm, xm, ym, heights, res)
                        par = p
                    elif edge_ok:
                        cand = g[n] + _dist(ln, xn, yn, lm, xm, ym, heights, res)
                        par = n
                    else:
                        continue
                    if cand < g[m] - 1e-12:
                        g[m] = cand
                        parent[m] = par
                        heapq.heappush(heap, (cand + heur(lm, xm, ym), np.int64(m)))

    if best_node < 0:
        return np.empty(0, dtype=np.int64), np.inf, expansions
    count = 1
    n = best_node
    while parent[n] != n:
        n = int(parent[n])
        count += 1
    path = np.empty(count, dtype=np.int64)
    n = best_node
    for k in range(count - 1, -1, -1):
        path[k] = n
        n = int(parent[n])
    return path, best, expansions
