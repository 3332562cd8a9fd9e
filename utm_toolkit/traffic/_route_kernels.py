"""numba kernels of the solo-route search: 8-connected weighted A* on one flight level and
line-of-sight string pulling over unrestricted cells (both on a ``free[iy, ix]`` uint8 layer).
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


@njit(cache=True)
def segment_free(free, x0, y0, x1, y1):
    """Whether every cell the segment (x0, y0)-(x1, y1) passes through (cell units, cell
    (iy, ix) = [ix, ix+1] x [iy, iy+1]) is free (Amanatides-Woo traversal).

    The visited cells' closed squares cover the segment, so each of its points lies in a
    free cell's square; at an exact corner crossing the traversal also visits one side cell,
    which only makes the test stricter.
    """
    ny, nx = free.shape
    dx = x1 - x0
    dy = y1 - y0
    ix = int(math.floor(x0))
    iy = int(math.floor(y0))
    ixe = int(math.floor(x1))
    iye = int(math.floor(y1))
    stepx = 1 if dx > 0 else -1
    stepy = 1 if dy > 0 else -1
    if abs(dx) < 1e-15:
        tmx = math.inf
        tdx = math.inf
    else:
        tmx = ((ix + 1 if dx > 0 else ix) - x0) / dx
        tdx = abs(1.0 / dx)
    if abs(dy) < 1e-15:
        tmy = math.inf
        tdy = math.inf
    else:
        tmy = ((iy + 1 if dy > 0 else iy) - y0) / dy
        tdy = abs(1.0 / dy)
    n_max = abs(ixe - ix) + abs(iye - iy) + 2
    for _ in range(n_max + 1):
        if iy < 0 or iy >= ny or ix < 0 or ix >= nx or free[iy, ix] == 0:
            return False
        if (ix == ixe and iy == iye) or min(tmx, tmy) > 1.0:
            return True
        if tmx < tmy:
            ix += stepx
            tmx += tdx
        else:
            iy += stepy
            tmy += tdy
    return True


@njit(cache=True)
def string_pull(free, pts):
    """Indices of a subsequence of ``pts`` (k, 2), cell units, whose consecutive segments
    are all :func:`segment_free` (or consecutive lattice moves): from each anchor, the
    furthest point found by galloping then bisecting along the path."""
    n = pts.shape[0]
    keep = np.empty(n, np.int64)
    m = 0
    i = 0
    keep[m] = 0
    m += 1
    while i < n - 1:
        ok = i + 1  # a lattice move: always safe
        step = 1
        bad = n
        while ok + step < n:
            j = ok + step
            if segment_free(free, pts[i, 0], pts[i, 1], pts[j, 0], pts[j, 1]):
                ok = j
                step *= 2
            else:
                bad = j
                break
        if bad == n and ok < n - 1:
            if segment_free(free, pts[i, 0], pts[i, 1], pts[n - 1, 0], pts[n - 1, 1]):
                ok = n - 1
            else:
                bad = n - 1
        lo = ok
        hi = bad
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if segment_free(free, pts[i, 0], pts[i, 1], pts[mid, 0], pts[mid, 1]):
                lo = mid
            else:
                hi = mid
        keep[m] = lo
        m += 1
        i = lo
    return keep[:m]


@njit(cache=True)
def move_free(free, x0, y0, x1, y1):
    """Whether a segment keeps the margin by the lattice argument: a move between the
    centres of two neighbouring cells needs both cells free (each of its points is within
    half a cell diagonal of an end); any other segment must be :func:`segment_free`."""
    if (abs(x0 - math.floor(x0) - 0.5) < 1e-9 and abs(y0 - math.floor(y0) - 0.5) < 1e-9
            and abs(x1 - math.floor(x1) - 0.5) < 1e-9 and abs(y1 - math.floor(y1) - 0.5) < 1e-9
            and abs(x1 - x0) < 1.5 and abs(y1 - y0) < 1.5):
        ny, nx = free.shape
        for px, py in ((x0, y0), (x1, y1)):
            ix = int(math.floor(px))
            iy = int(math.floor(py))
            if iy < 0 or iy >= ny or ix < 0 or ix >= nx or free[iy, ix] == 0:
                return False
        return True
    return segment_free(free, x0, y0, x1, y1)


@njit(cache=True)
def legs_valid(layers, pts, starts):
    """``[k, L]``: whether every segment of leg k (points ``pts[starts[k]:starts[k + 1]]``,
    cell units) keeps the margin on layer L (``layers`` [L, ny, nx] uint8), by
    :func:`move_free`."""
    nk = starts.shape[0] - 1
    nL = layers.shape[0]
    out = np.zeros((nk, nL), np.bool_)
    for k in range(nk):
        for L in range(nL):
            ok = True
            for i in range(starts[k], starts[k + 1] - 1):
                if not move_free(layers[L], pts[i, 0], pts[i, 1], pts[i + 1, 0],
                                 pts[i + 1, 1]):
                    ok = False
                    break
            out[k, L] = ok
    return out
