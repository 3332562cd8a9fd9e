"""Nested flight levels: a proven lower bound on the 3D lattice optimum from 2D searches,
and the best 3D route over a 2D route (numba).

On the layered lattice of the grid planners (:class:`~utm_toolkit.planners.grid.Lattice`) a
level change between L and L+1 over columns ``x`` and ``x + e`` (``|e| <= 1`` cell) is
allowed when the target node is free and the level-change restriction ``between[L]`` is
clear at both columns. The levels are **nested** when every cell free at a level is free at
every level above it and ``between[L] == blocked[L]`` (what ground-standing buildings give:
the distance from a vertical segment above a cell to such a building is smallest at its
foot). Then a level change between L and L+1 is allowed exactly when both columns are free
at L, and:

1. **Unimodal routes suffice.** Take any route and raise each of its nodes to
   ``min(highest level so far, highest level still to come)``: every horizontal move stays a
   horizontal move at a level at least as high (free by nesting), a level change either
   stays the same move or becomes a horizontal move of its offset (no longer, also free by
   nesting), so the raised route is allowed, no longer, and climbs to one peak ``M`` then
   descends.
2. **A lower bound per peak.** A unimodal route with peak ``M`` from a start at level
   ``Ls`` to a goal at level ``Lg`` changes level once across each gap ``k`` in ``[Ls, M)``
   going up and once across each gap in ``[Lg, M)`` going down. Its horizontal projection
   (each level change contributes its offset as a horizontal step) is a route on level M
   (free there by nesting) between the same cells, so it is at least ``D_M``, the 2D
   optimum at level M with vertical legs. A level change of offset ``e`` over a gap ``dz``
   costs ``sqrt(|e|^2 + dz^2) = |e| + dz - s(e)``, and the saving ``s`` is largest for a
   diagonal offset: ``s_k = sqrt(2) res + dz_k - sqrt(2 res^2 + dz_k^2)``. Hence every route
   with peak M costs at least ``D_M - sum(s_k, k in [Ls, M)) - sum(s_k, k in [Lg, M))``,
   and the 3D optimum is at least the minimum of that over M (:func:`peak_savings`).
3. **The best 3D route over a 2D route** (:func:`refine`): a dynamic programme over the
   cells of a level-M route and the levels, with pure and offset level changes, gives the
   cheapest lattice route whose projection is that route (no longer than the 2D route with
   its vertical legs, which is one of them).

The grid planners' astar3d uses these when the lattice is nested: the exact 2D optima of the
levels (jump-point search, pruned by the best so far) bound the 3D optimum from below within
``sum of 2 s_k`` (a few metres: 1.31 m per gap of 10 m at 1 m cells), the refined route of
the best level is returned when its excess over the bound is within the allowed relative
gap, and the exact 3D search runs otherwise (with the refined cost as its pruning bound).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def nested(blocked: np.ndarray, between: np.ndarray) -> bool:
    """Whether the lattice restrictions (``blocked[L, iy, ix]``, ``between[L, iy, ix]``,
    uint8) are nested: free cells stay free going up and ``between[L] == blocked[L]``."""
    nl = blocked.shape[0]
    if between.shape[0] < nl - 1:
        return False
    for L in range(nl - 1):
        up, low = blocked[L + 1], blocked[L]
        if np.any(up > low) or not np.array_equal(between[L] != 0, low != 0):
            return False
    return True


def gap_savings(levels: np.ndarray, res: float) -> np.ndarray:
    """``s_k``, the largest saving of a level change across gap k (levels k, k+1) over the
    same offset flown horizontally plus the climb: its diagonal offset's."""
    dz = np.diff(np.asarray(levels, np.float64))
    d = math.sqrt(2.0) * res
    return d + dz - np.sqrt(d * d + dz * dz)


def peak_savings(levels: np.ndarray, res: float, start_levels: list[int],
                 goal_levels: list[int]) -> np.ndarray:
    """For each peak level M, the most a route with that peak can save below the 2D optimum
    at M (see the module docstring); ``inf`` where M is below a start's or goal's level is
    never asked for."""
    s = gap_savings(levels, res)
    cum = np.concatenate([[0.0], np.cumsum(s)])  # cum[M] = sum of s_k, k < M
    ls, lg = min(start_levels), min(goal_levels)
    return np.array([max(cum[M] - cum[min(ls, M)], 0.0) + max(cum[M] - cum[min(lg, M)], 0.0)
                     for M in range(len(levels))])


@njit(cache=True)
def expand_run(path: np.ndarray) -> np.ndarray:
    """The cells ``(iy, ix)`` of a level route given by jump points ``(L, iy, ix)`` joined by
    straight or diagonal runs, one per unit move."""
    n = 1
    for i in range(path.shape[0] - 1):
        n += max(abs(path[i + 1, 1] - path[i, 1]), abs(path[i + 1, 2] - path[i, 2]))
    out = np.empty((n, 2), np.int64)
    out[0, 0] = path[0, 1]
    out[0, 1] = path[0, 2]
    k = 1
    for i in range(path.shape[0] - 1):
        dy = path[i + 1, 1] - path[i, 1]
        dx = path[i + 1, 2] - path[i, 2]
        m = max(abs(dy), abs(dx))
        sy = (dy > 0) - (dy < 0)
        sx = (dx > 0) - (dx < 0)
        for j in range(1, m + 1):
            out[k, 0] = path[i, 1] + j * sy
            out[k, 1] = path[i, 2] + j * sx
            k += 1
    return out


# move codes of refine()'s back pointers
_NONE, _FLAT, _OFF_UP, _OFF_DOWN, _UP, _DOWN = 0, 1, 2, 3, 4, 5
#: per code: the step back along the cells and in level to the predecessor
_BACK_T = np.array([0, 1, 1, 1, 0, 0], np.int64)
_BACK_L = np.array([0, 0, -1, 1, -1, 1], np.int64)


@njit(cache=True)
def refine(cells: np.ndarray, blocked: np.ndarray, levels: np.ndarray, res: float,
           start_level: int, start_cost: float, goal_level: int, goal_cost: float):
    """The cheapest lattice route from ``(start_level, cells[0])`` to ``(goal_level,
    cells[-1])`` whose horizontal projection is ``cells`` (unit moves), on nested levels:
    horizontal moves, pure level changes and level changes that carry a move's offset.

    Returns ``(cost, nodes)``: the cost with both leg costs (inf if none) and the ``(K, 3)``
    nodes ``(L, iy, ix)`` of the route (consecutive nodes one move apart).
    """
    n = cells.shape[0]
    nl = blocked.shape[0]
    dz = np.empty(max(nl - 1, 0), np.float64)
    for L in range(nl - 1):
        dz[L] = levels[L + 1] - levels[L]
    cost = np.full((n, nl), np.inf)
    back = np.zeros((n, nl), np.int8)
    if blocked[start_level, cells[0, 0], cells[0, 1]] == 0:
        cost[0, start_level] = start_cost
    for t in range(n):
        y = cells[t, 0]
        x = cells[t, 1]
        # within the column: climbs up, then descents down (an optimal one is monotone)
        for L in range(nl - 1):
            c = cost[t, L] + dz[L]
            if c < cost[t, L + 1] and blocked[L + 1, y, x] == 0:
                cost[t, L + 1] = c
                back[t, L + 1] = _UP
        for L in range(nl - 1, 0, -1):
            c = cost[t, L] + dz[L - 1]
            if c < cost[t, L - 1] and blocked[L - 1, y, x] == 0:
                cost[t, L - 1] = c
                back[t, L - 1] = _DOWN
        if t == n - 1:
            break
        y2 = cells[t + 1, 0]
        x2 = cells[t + 1, 1]
        h2 = ((y2 - y) ** 2 + (x2 - x) ** 2) * res * res
        hm = math.sqrt(h2)
        for L in range(nl):
            g = cost[t, L]
            if not g < np.inf:
                continue
            if blocked[L, y2, x2] == 0:
                c = g + hm
                if c < cost[t + 1, L]:
                    cost[t + 1, L] = c
                    back[t + 1, L] = _FLAT
                # climb carrying the move: both columns free at L, target free at L + 1
                if nl > L + 1 and blocked[L + 1, y2, x2] == 0:
                    c = g + math.sqrt(h2 + dz[L] * dz[L])
                    if c < cost[t + 1, L + 1]:
                        cost[t + 1, L + 1] = c
                        back[t + 1, L + 1] = _OFF_UP
            # descent carrying the move: both columns free at L - 1 (the target's level)
            if L >= 1 and blocked[L - 1, y, x] == 0 and blocked[L - 1, y2, x2] == 0:
                c = g + math.sqrt(h2 + dz[L - 1] * dz[L - 1])
                if c < cost[t + 1, L - 1]:
                    cost[t + 1, L - 1] = c
                    back[t + 1, L - 1] = _OFF_DOWN
    best = cost[n - 1, goal_level]
    if not best < np.inf:
        return np.inf, np.empty((0, 3), np.int64)
    # walk the back pointers (a route visits each cell on at most every level once)
    buf = np.empty((n * nl, 3), np.int64)
    count = 0
    t = n - 1
    L = goal_level
    while True:
        buf[count, 0] = L
        buf[count, 1] = cells[t, 0]
        buf[count, 2] = cells[t, 1]
        count += 1
        b = back[t, L]
        if b == _NONE:
            break
        t -= _BACK_T[b]
        L += _BACK_L[b]
    return best + goal_cost, buf[:count][::-1].copy()


_WARM = False


def warm_up() -> None:
    """Compile (or load from the numba cache) the kernels on a tiny lattice, once per
    process."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    run = expand_run(np.array([[0, 0, 0], [0, 2, 2]], np.int64))
    refine(run, np.zeros((2, 3, 3), np.uint8), np.array([0.0, 1.0]), 1.0, 0, 0.0, 1, 0.0)
