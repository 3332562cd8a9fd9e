"""Compiled A* core on flat grid arrays (numba): binary heap, no Python per node.

Nodes are flat indices ``n = (L * ny + iy) * nx + ix``. A workspace (g, parent, stamp) is
reused across queries: ``stamp[n] == 2*q`` means node n was reached in query q, ``2*q + 1``
that it is closed, anything else that it is untouched, so no array is cleared per query.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

HEUR_EUCLIDEAN, HEUR_MANHATTAN, HEUR_OCTILE, HEUR_ZERO = 0, 1, 2, 3
HEURISTICS = {"euclidean": HEUR_EUCLIDEAN, "manhattan": HEUR_MANHATTAN, "octile": HEUR_OCTILE,
              "dijkstra": HEUR_ZERO}


@njit(cache=True, inline="always")
def _heur(kind: int, ax: int, ay: int, az_m: float, az_cells: int, res: float,
          dzmin: float) -> float:
    dx = ax * res
    dy = ay * res
    if kind == 0:
        return math.sqrt(dx * dx + dy * dy + az_m * az_m)
    if kind == 1:
        return dx + dy + az_m
    if kind == 2:
        # Exact obstacle-free lattice cost: the cost of a move is submodular in the set of
        # axes it uses, so the nested chain (all three axes for the smallest count, then
        # two, then one) is the optimal decomposition. Vertical steps use the smallest
        # level spacing, which keeps it admissible for uneven levels.
        a = ax
        b = ay
        c = az_cells
        sa = res
        sb = res
        sc = dzmin
        # sort (count, step) pairs by count, descending
        if b > a:
            a, b = b, a
        if c > a:
            a, c = c, a
            sa, sc = sc, sa
        if c > b:
            b, c = c, b
            sb, sc = sc, sb
        c3 = math.sqrt(sa * sa + sb * sb + sc * sc)
        c2 = math.sqrt(sa * sa + sb * sb)
        return c * c3 + (b - c) * c2 + (a - b) * sa
    return 0.0


@njit(cache=True)
def _heap_push(hf: np.ndarray, hh: np.ndarray, hn: np.ndarray, size: int, f: float, h: float,
               n: int) -> None:
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if hf[p] < f or (hf[p] == f and hh[p] <= h):
            break
        hf[i] = hf[p]
        hh[i] = hh[p]
        hn[i] = hn[p]
        i = p
    hf[i] = f
    hh[i] = h
    hn[i] = n


@njit(cache=True)
def _heap_pop(hf: np.ndarray, hh: np.ndarray, hn: np.ndarray, size: int) -> int:
    top = hn[0]
    size -= 1
    f = hf[size]
    h = hh[size]
    n = hn[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and (hf[c + 1] < hf[c] or (hf[c + 1] == hf[c] and hh[c + 1] < hh[c])):
            c += 1
        if f < hf[c] or (f == hf[c] and h <= hh[c]):
            break
        hf[i] = hf[c]
        hh[i] = hh[c]
        hn[i] = hn[c]
        i = c
    hf[i] = f
    hh[i] = h
    hn[i] = n
    return top


@njit(cache=True)
def astar_search(blocked: np.ndarray, between: np.ndarray, nl: int, ny: int, nx: int,
                 res: float, levels: np.ndarray, start: int, goal: int, heuristic: int,
                 weight: float, corner_cut: bool, three_d: bool, g: np.ndarray,
                 parent: np.ndarray, stamp: np.ndarray, query: int,
                 heap_f: np.ndarray, heap_h: np.ndarray, heap_n: np.ndarray):
    """A* from ``start`` to ``goal`` (flat indices).

    ``blocked[n] != 0`` forbids node n. ``between[(L*ny+iy)*nx+ix] != 0`` (``L`` in
    ``0..nl-2``) forbids a level change between L and L+1 that starts or ends at column
    (iy, ix); an empty ``between`` disables that check. Returns ``(cost, expansions,
    heap_f, heap_h, heap_n)``; cost is ``inf`` when the goal is unreachable. The path is
    read back from ``parent``.
    """
    open_mark = 2 * query
    closed_mark = open_mark + 1
    use_between = between.size > 0
    nxy = ny * nx
    dzmin = np.inf
    for i in range(nl - 1):
        d = levels[i + 1] - levels[i]
        if d < dzmin:
            dzmin = d
    if nl < 2:
        dzmin = 1.0
    gL = goal // nxy
    gy = (goal % nxy) // nx
    gx = goal % nx
    cap = heap_f.shape[0]
    size = 0
    g[start] = 0.0
    parent[start] = -1
    stamp[start] = open_mark
    sL = start // nxy
    sy = (start % nxy) // nx
    sx = start % nx
    h0 = _heur(heuristic, abs(sx - gx), abs(sy - gy), abs(levels[sL] - levels[gL]),
               abs(sL - gL), res, dzmin) * weight
    _heap_push(heap_f, heap_h, heap_n, size, h0, h0, start)
    size += 1
    expansions = 0
    dz_lo = -1 if three_d else 0
    dz_hi = 2 if three_d else 1
    diag2 = res * math.sqrt(2.0)
    while size > 0:
        n = _heap_pop(heap_f, heap_h, heap_n, size)
        size -= 1
        if stamp[n] == closed_mark:
            continue
        stamp[n] = closed_mark
        expansions += 1
        if n == goal:
            return g[n], expansions, heap_f, heap_h, heap_n
        L = n // nxy
        r = n % nxy
        y = r // nx
        x = r % nx
        gn = g[n]
        for dz in range(dz_lo, dz_hi):
            L2 = L + dz
            if L2 < 0 or L2 >= nl:
                continue
            vz = abs(levels[L2] - levels[L])
            for dy in range(-1, 2):
                y2 = y + dy
                if y2 < 0 or y2 >= ny:
                    continue
                for dx in range(-1, 2):
                    if dx == 0 and dy == 0 and dz == 0:
                        continue
                    x2 = x + dx
                    if x2 < 0 or x2 >= nx:
                        continue
                    m = (L2 * ny + y2) * nx + x2
                    if blocked[m] != 0:
                        continue
                    if stamp[m] == closed_mark:
                        continue
                    if dz != 0 and use_between:
                        Lb = L if dz > 0 else L2
                        if between[Lb * nxy + r] != 0 or between[Lb * nxy + y2 * nx + x2] != 0:
                            continue
                    if not corner_cut:
                        nz = (dx != 0) + (dy != 0) + (dz != 0)
                        if nz > 1:
                            ok = True
                            # every cell spanned by a subset of the move's axes must be free
                            for sz in range(0, 2):
                                if sz == 1 and dz == 0:
                                    continue
                                for sy_ in range(0, 2):
                                    if sy_ == 1 and dy == 0:
                                        continue
                                    for sx_ in range(0, 2):
                                        if sx_ == 1 and dx == 0:
                                            continue
                                        k = (L + sz * dz) * nxy + (y + sy_ * dy) * nx + (x + sx_ * dx)
                                        if blocked[k] != 0:
                                            ok = False
                            if not ok:
                                continue
                    if dz == 0:
                        step = diag2 if (dx != 0 and dy != 0) else res
                    else:
                        hx = (dx * dx + dy * dy) * res * res
                        step = math.sqrt(hx + vz * vz)
                    g2 = gn + step
                    if stamp[m] == open_mark and g2 >= g[m]:
                        continue
                    g[m] = g2
                    parent[m] = n
                    stamp[m] = open_mark
                    h = _heur(heuristic, abs(x2 - gx), abs(y2 - gy), abs(levels[L2] - levels[gL]),
                              abs(L2 - gL), res, dzmin) * weight
                    if size >= cap:
                        cap2 = cap * 2
                        nf = np.empty(cap2, np.float64)
                        nh = np.empty(cap2, np.float64)
                        nn = np.empty(cap2, np.int64)
                        nf[:size] = heap_f[:size]
                        nh[:size] = heap_h[:size]
                        nn[:size] = heap_n[:size]
                        heap_f, heap_h, heap_n, cap = nf, nh, nn, cap2
                    _heap_push(heap_f, heap_h, heap_n, size, g2 + h, h, m)
                    size += 1
    return np.inf, expansions, heap_f, heap_h, heap_n


@njit(cache=True)
def trace_path(parent: np.ndarray, goal: int) -> np.ndarray:
    """Flat node indices from the start to ``goal``."""
    n = goal
    count = 0
    while n != -1:
        count += 1
        n = parent[n]
    out = np.empty(count, np.int64)
    n = goal
    i = count - 1
    while n != -1:
        out[i] = n
        i -= 1
        n = parent[n]
    return out


class Workspace:
    """Reusable per-size search arrays (g, parent, stamp, heap)."""

    def __init__(self, n_nodes: int) -> None:
        self.n = n_nodes
        self.g = np.empty(n_nodes, np.float64)
        self.parent = np.empty(n_nodes, np.int64)
        self.stamp = np.zeros(n_nodes, np.int64)
        self.query = 0
        cap = 1 << 12
        self.heap_f = np.empty(cap, np.float64)
        self.heap_h = np.empty(cap, np.float64)
        self.heap_n = np.empty(cap, np.int64)

    def search(self, blocked: np.ndarray, between: np.ndarray, shape: tuple[int, int, int],
               res: float, levels: np.ndarray, start: int, goal: int, heuristic: int,
               weight: float, corner_cut: bool, three_d: bool) -> tuple[float, int, np.ndarray]:
        """Run one query; returns (cost_m, expansions, path as flat indices or empty)."""
        self.query += 1
        nl, ny, nx = shape
        cost, exp, hf, hh, hn = astar_search(
            blocked, between, nl, ny, nx, res, levels, start, goal, heuristic, weight,
            corner_cut, three_d, self.g, self.parent, self.stamp, self.query,
            self.heap_f, self.heap_h, self.heap_n)
        self.heap_f, self.heap_h, self.heap_n = hf, hh, hn
        if not math.isfinite(cost):
            return cost, int(exp), np.empty(0, np.int64)
        return float(cost), int(exp), trace_path(self.parent, goal)


def warm_up() -> None:
    """Compile (or load from the numba cache) the kernels on a tiny grid."""
    ws = Workspace(8)
    blocked = np.zeros(8, np.uint8)
    levels = np.array([0.0, 1.0])
    for three_d in (False, True):
        ws.search(blocked, np.zeros(0, np.uint8), (2, 2, 2), 1.0, levels, 0, 7, 0, 1.0, True,
                  three_d)
