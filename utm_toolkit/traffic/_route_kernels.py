"""numba kernels of the solo-route search: 8-connected weighted A* on one flight level and
the landmark distances (ALT) it may use, on a ``free[iy, ix]`` uint8 layer. The string pulling
and segment checks are the free space's (:mod:`utm_toolkit.geometry.freespace.traverse`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SQRT2 = math.sqrt(2.0)


@njit(cache=True)
def _push(hk, hv, n, key, val):
    i = n
    hk[i] = key
    hv[i] = val
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= hk[i]:
            break
        hk[p], hk[i] = hk[i], hk[p]
        hv[p], hv[i] = hv[i], hv[p]
        i = p
    return n + 1


@njit(cache=True, inline="always")
def _grow(hk: np.ndarray, hv: np.ndarray, n: int, cap: int) -> tuple[np.ndarray, np.ndarray]:
    """The heap's key and value arrays with room for ``cap`` entries (the first n kept)."""
    hk2 = np.empty(cap, np.float64)
    hv2 = np.empty(cap, np.int64)
    hk2[:n] = hk[:n]
    hv2[:n] = hv[:n]
    return hk2, hv2


@njit(cache=True)
def _pop(hk, hv, n):
    key = hk[0]
    val = hv[0]
    n -= 1
    hk[0] = hk[n]
    hv[0] = hv[n]
    i = 0
    while True:
        a = 2 * i + 1
        if a >= n:
            break
        b = a + 1
        c = b if (b < n and hk[b] < hk[a]) else a
        if hk[i] <= hk[c]:
            break
        hk[c], hk[i] = hk[i], hk[c]
        hv[c], hv[i] = hv[i], hv[c]
        i = c
    return key, val, n


@njit(cache=True)
def _octile(iy, ix, gy, gx):
    dy = abs(iy - gy)
    dx = abs(ix - gx)
    lo = min(dx, dy)
    return (max(dx, dy) - lo) + SQRT2 * lo


@njit(cache=True)
def _heur(v, gy, gx, nx, lm, lmg):
    vy = v // nx
    h = _octile(vy, v - vy * nx, gy, gx)
    for k in range(lm.shape[0]):
        a = lm[k, v]
        b = lmg[k]
        if a < 1e30 and b < 1e30:
            d = abs(b - a)
            if d > h:
                h = d
    return h


@njit(cache=True)
def astar_2d(free, sy, sx, gy, gx, weight, bound, g, parent, stamp, closed, run, lm):
    """Weighted A* from (sy, sx) to (gy, gx) on cells with ``free != 0``, in cell units.

    The heuristic is the octile distance, or the larger landmark bound
    ``|d(l, goal) - d(l, v)|`` over the landmarks' distance fields ``lm`` (K, ny * nx)
    (ALT; K may be 0). ``g``, ``parent``, ``stamp``, ``closed`` are workspaces of the
    layer's size (reused: ``stamp == run`` marks entries of this run). Stops with ``inf``
    when the smallest f exceeds ``bound`` (cell units). Returns
    ``(cost, expansions, path[k, 2])``.
    """
    ny, nx = free.shape
    empty = np.zeros((0, 2), np.int64)
    if free[sy, sx] == 0 or free[gy, gx] == 0:
        return math.inf, 0, empty
    goal = gy * nx + gx
    lmg = np.empty(lm.shape[0], np.float32)
    for k in range(lm.shape[0]):
        lmg[k] = lm[k, goal]
    cap = 1 << 16
    hk = np.empty(cap, np.float64)
    hv = np.empty(cap, np.int64)
    s = sy * nx + sx
    stamp[s] = run
    g[s] = 0.0
    parent[s] = -1
    closed[s] = 0
    n = _push(hk, hv, 0, weight * _heur(s, gy, gx, nx, lm, lmg), s)
    exp = 0
    dys = (-1, -1, -1, 0, 0, 1, 1, 1)
    dxs = (-1, 0, 1, -1, 1, -1, 0, 1)
    while n > 0:
        f, u, n = _pop(hk, hv, n)
        if closed[u] == run:
            continue
        if f > bound:
            return math.inf, exp, empty
        closed[u] = run
        exp += 1
        if u == goal:
            break
        uy = u // nx
        ux = u - uy * nx
        gu = g[u]
        for k in range(8):
            vy = uy + dys[k]
            vx = ux + dxs[k]
            if vy < 0 or vy >= ny or vx < 0 or vx >= nx or free[vy, vx] == 0:
                continue
            v = vy * nx + vx
            if stamp[v] == run and closed[v] == run:
                continue
            step = SQRT2 if (dys[k] != 0 and dxs[k] != 0) else 1.0
            gv = gu + step
            if stamp[v] != run or gv < g[v] - 1e-12:
                stamp[v] = run
                closed[v] = run - 1
                g[v] = gv
                parent[v] = u
                if n >= cap:
                    cap *= 2
                    hk, hv = _grow(hk, hv, n, cap)
                n = _push(hk, hv, n, gv + weight * _heur(v, gy, gx, nx, lm, lmg), v)
    if stamp[goal] != run or closed[goal] != run:
        return math.inf, exp, empty
    k = 0
    v = goal
    while v != -1:
        k += 1
        v = parent[v]
    path = np.empty((k, 2), np.int64)
    v = goal
    for i in range(k - 1, -1, -1):
        path[i, 0] = v // nx
        path[i, 1] = v - (v // nx) * nx
        v = parent[v]
    return g[goal], exp, path


@njit(cache=True)
def dijkstra_2d(free, sy, sx, out):
    """Lattice distance (cell units, 8-connected) from (sy, sx) to every free cell, written
    into ``out`` (ny * nx, float32; 1e38 where unreachable)."""
    ny, nx = free.shape
    out[:] = np.float32(1e38)
    if free[sy, sx] == 0:
        return
    done = np.zeros(ny * nx, np.uint8)
    cap = 1 << 16
    hk = np.empty(cap, np.float64)
    hv = np.empty(cap, np.int64)
    s = sy * nx + sx
    out[s] = 0.0
    n = _push(hk, hv, 0, 0.0, s)
    dys = (-1, -1, -1, 0, 0, 1, 1, 1)
    dxs = (-1, 0, 1, -1, 1, -1, 0, 1)
    while n > 0:
        d, u, n = _pop(hk, hv, n)
        if done[u]:
            continue
        done[u] = 1
        uy = u // nx
        ux = u - uy * nx
        for k in range(8):
            vy = uy + dys[k]
            vx = ux + dxs[k]
            if vy < 0 or vy >= ny or vx < 0 or vx >= nx or free[vy, vx] == 0:
                continue
            v = vy * nx + vx
            if done[v]:
                continue
            dv = d + (SQRT2 if (dys[k] != 0 and dxs[k] != 0) else 1.0)
            if dv < out[v]:
                out[v] = dv
                if n >= cap:
                    cap *= 2
                    hk, hv = _grow(hk, hv, n, cap)
                n = _push(hk, hv, n, dv, v)
