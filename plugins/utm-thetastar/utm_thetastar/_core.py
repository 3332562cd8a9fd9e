"""Numba kernels: supercover line of sight and (Lazy) Theta* over a stack of flight levels.

:func:`segment_free` and :func:`line_of_sight` are the reference line-of-sight tests on
``[iy, ix]`` masks; the planners run :func:`theta_star_ws` on padded flat copies of the masks
with a :class:`Workspace` reused across queries (see the note above it).

Horizontal coordinates are in cell units (cell ``(iy, ix)`` covers ``[ix, ix+1] x [iy, iy+1]``,
its centre is ``(ix + 0.5, iy + 0.5)``); altitudes are metres; costs are metres.
"""

from __future__ import annotations

import math
import time

import numba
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


@njit(cache=True, inline="always")
def _dist(l1: int, x1: float, y1: float, l2: int, x2: float, y2: float, heights: np.ndarray,
          res: float) -> float:
    dx = (x2 - x1) * res
    dy = (y2 - y1) * res
    dz = heights[l2] - heights[l1]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


# ---------------------------------------------------------------- padded, workspace kernels
# The search runs on flat arrays padded by one blocked cell on every side (levels too), so
# neighbour and line-of-sight loops need no bounds checks: node ``n = (L * nyp + y) * nxp + x``
# with padded indices (``L = level + 1``, ``y = iy + 1``, ``x = ix + 1``). Node order is the
# unpadded order, so ties in the open list (equal f, smaller node first) break as before.
# Positions stay in unpadded cell units and every float expression is the one of the
# reference kernels above, so routes are bit-for-bit those of the original implementation.

SOLVED_CODE, NO_PATH_CODE, TIMEOUT_CODE = 0, 1, 2


@njit(cache=True, inline="always")
def _seg_free_p(mask: np.ndarray, base: int, nxp: int, nyp: int, x1: float, y1: float,
                x2: float, y2: float) -> bool:
    """:func:`segment_free` on a padded flat mask; ``base`` is the flat index of unpadded
    cell (0, 0) of the level (or slab). Same arithmetic, so the same cells are tested; the
    walk stops at the first blocked one."""
    if x1 > x2:
        x1, y1, x2, y2 = x2, y2, x1, y1
    dx = x2 - x1
    i0 = math.ceil(x1 - EPS) - 1
    i1 = math.floor(x2 + EPS)
    if i0 < -1 or i1 > nxp - 2:
        return False  # leaves the grid (the reference tests out-of-grid cells as blocked)
    slope_ok = dx > 0.0
    for i in range(i0, i1 + 1):
        xa = max(float(i), x1)
        xb = min(float(i + 1), x2)
        if xa > xb:
            xa = min(max(xa, x1), x2)
            xb = xa
        if slope_ok:
            ya = y1 + (xa - x1) * (y2 - y1) / dx
            yb = y1 + (xb - x1) * (y2 - y1) / dx
        else:
            ya = y1
            yb = y2
        lo = min(ya, yb)
        hi = max(ya, yb)
        j0 = math.ceil(lo - EPS) - 1
        j1 = math.floor(hi + EPS)
        if j0 < -1 or j1 > nyp - 2:
            return False
        k = base + j0 * nxp + i
        for _ in range(j0, j1 + 1):
            if mask[k]:
                return False
            k += nxp
    return True


@njit(cache=True)
def segment_free_padded(maskp: np.ndarray, x1: float, y1: float, x2: float, y2: float
                        ) -> bool:
    """:func:`segment_free` on a mask padded by one blocked cell (``[ny + 2, nx + 2]``):
    the kernel the planners use, exposed for the property tests."""
    nyp, nxp = maskp.shape
    return _seg_free_p(maskp.reshape(-1), nxp + 1, nxp, nyp, x1, y1, x2, y2)


@njit(cache=True, inline="always")
def _los_p(lvl: np.ndarray, slab: np.ndarray, nxyp: int, nxp: int, nyp: int,
           heights: np.ndarray, l1: int, x1: float, y1: float, l2: int, x2: float,
           y2: float) -> bool:
    """:func:`line_of_sight` on padded flat masks (``slab`` level L = between L and L+1)."""
    if l1 == l2:
        return _seg_free_p(lvl, l1 * nxyp + nxp + 1, nxp, nyp, x1, y1, x2, y2)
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
        if not _seg_free_p(slab, k * nxyp + nxp + 1, nxp, nyp, xa, ya, xb, yb):
            return False
    return True


@njit(cache=True, inline="always")
def _nbr_edge_free(lvl: np.ndarray, slab: np.ndarray, nxyp: int, nxp: int, nyp: int,
                   heights: np.ndarray, ln: int, cn: int, xn: float, yn: float, dl: int,
                   dy: int, dx: int, xm: float, ym: float, centres: bool) -> bool:
    """The neighbour edge from node ``(ln, cn)`` at ``(xn, yn)`` to the node ``dl, dy, dx``
    away at ``(xm, ym)``, under the rule every neighbour edge of the search follows: on one
    level between cell centres (``centres``) it needs no test (the inflation's slack covers
    it); otherwise it must pass :func:`_los_p`. Between adjacent levels and centres that test
    reduces to the slab cells the supercover meets: both columns and, on a diagonal, the two
    side cells at the corner crossing (same answer, fewer operations)."""
    if dl == 0:
        if centres:
            return True
        return _los_p(lvl, slab, nxyp, nxp, nyp, heights, ln, xn, yn, ln, xm, ym)
    if not centres:
        return _los_p(lvl, slab, nxyp, nxp, nyp, heights, ln, xn, yn, ln + dl, xm, ym)
    b = (ln if dl > 0 else ln - 1) * nxyp + cn
    if slab[b] or slab[b + dy * nxp + dx]:
        return False
    return dx == 0 or dy == 0 or not (slab[b + dx] or slab[b + dy * nxp])


@njit(cache=True)
def neighbour_edge_free(lvl: np.ndarray, slab: np.ndarray, nlp: int, nyp: int, nxp: int,
                        heights: np.ndarray, n: int, dl: int, dy: int, dx: int) -> bool:
    """:func:`_nbr_edge_free` between the centres of padded node ``n`` and its neighbour
    ``dl, dy, dx`` away (unpadded cell units), exposed for the tests."""
    nxyp = nyp * nxp
    ln = n // nxyp
    cn = n - ln * nxyp
    y = cn // nxp
    x = cn - y * nxp
    return _nbr_edge_free(lvl, slab, nxyp, nxp, nyp, heights, ln, cn, x - 0.5, y - 0.5, dl,
                          dy, dx, x + dx - 0.5, y + dy - 0.5, True)


@njit(cache=True, inline="always")
def _heur(lv: int, x: float, y: float, gx: float, gy: float, gz: float,
          heights: np.ndarray, res: float, land_z: float, land_leg: float) -> float:
    dx = (gx - x) * res
    dy = (gy - y) * res
    if land_leg > 0.0:
        # Landing bound: the route ends with a vertical leg of at least land_leg metres
        # from a level at or above land_z (straight-line to that point, then down):
        # admissible and tighter than the straight line to the goal.
        dz = land_z - heights[lv]
        return math.sqrt(dx * dx + dy * dy + dz * dz) + land_leg
    dz = gz - heights[lv]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, inline="always")
def _less(fa: float, na: int, fb: float, nb: int) -> bool:
    # the order of heapq on (f, node) tuples
    return fa < fb or (fa == fb and na < nb)


@njit(cache=True)
def _push(hf: np.ndarray, hn: np.ndarray, size: int, f: float, n: int) -> None:
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if not _less(f, n, hf[p], hn[p]):
            break
        hf[i] = hf[p]
        hn[i] = hn[p]
        i = p
    hf[i] = f
    hn[i] = n


@njit(cache=True)
def _pop(hf: np.ndarray, hn: np.ndarray, size: int) -> tuple[float, int]:
    top_f = hf[0]
    top_n = hn[0]
    size -= 1
    f = hf[size]
    n = hn[size]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and _less(hf[c + 1], hn[c + 1], hf[c], hn[c]):
            c += 1
        if not _less(hf[c], hn[c], f, n):
            break
        hf[i] = hf[c]
        hn[i] = hn[c]
        i = c
    hf[i] = f
    hn[i] = n
    return top_f, top_n


@njit(cache=True)
def _now() -> float:
    with numba.objmode(t="float64"):
        t = time.perf_counter()
    return t


@njit(cache=True)
def theta_star_ws(lvl: np.ndarray, slab: np.ndarray, nlp: int, nyp: int, nxp: int,
                  heights: np.ndarray, res: float, sx: float, sy: float, gx: float,
                  gy: float, gz: float, s_nodes: np.ndarray, s_cost: np.ndarray,
                  g_nodes: np.ndarray, g_cost: np.ndarray, g_box: np.ndarray,
                  vertical: bool, lazy: bool, g: np.ndarray, parent: np.ndarray,
                  stamp: np.ndarray, query: int, hf: np.ndarray, hn: np.ndarray,
                  deadline: float, check_every: int, land_z: float, land_leg: float
                  ) -> tuple[int, float, int, int, np.ndarray, np.ndarray]:
    """(Lazy) Theta* on padded flat masks with a reusable workspace.

    Parameters
    ----------
    lvl, slab
        Flat ``[nlp, nyp, nxp]`` uint8 masks, 1 = blocked (pads blocked): each level, and
        the slab between padded levels L and L+1 at index L.
    heights
        Padded level altitudes (m), ``res`` the cell size (m); ``sx .. gy`` start/goal in
        unpadded cell units (nodes in the start's and the goal's own cells stand at those
        points, every other node at its cell centre), ``gz`` the goal altitude (m).
    s_nodes, s_cost
        Padded start nodes and the leg cost (m) to each; ``g_nodes`` (sorted) and
        ``g_cost`` the goal nodes and their legs to the goal; ``g_box`` = (L0, L1, y0, y1,
        x0, x1) bounds the goal nodes (padded indices).
    vertical, lazy
        Moves between levels; Lazy Theta* (line of sight at expansion only).
    g, parent, stamp, query
        Workspace: ``stamp[n] == 2*query`` reached, ``2*query + 1`` closed, else untouched
        (so nothing is cleared per query). ``hf``/``hn``: the heap (grown if needed).
    deadline, check_every
        ``time.perf_counter()`` value after which the search stops with TIMEOUT_CODE,
        checked every ``check_every`` heap pops.
    land_z, land_leg
        With ``land_leg > 0`` the heuristic is the landing bound (straight line to
        ``(gx, gy, land_z)`` plus ``land_leg``); else the straight line to the goal.

    Returns
    -------
    status, cost, goal_node, expansions, hf, hn
        ``cost`` (m, the legs included) and ``goal_node`` (padded id) of the best route;
        read the route back with :func:`trace_padded`.
    """
    nxyp = nyp * nxp
    open_mark = 2 * query
    closed_mark = open_mark + 1
    sc = (int(math.floor(sy)) + 1) * nxp + int(math.floor(sx)) + 1
    gc = (int(math.floor(gy)) + 1) * nxp + int(math.floor(gx)) + 1
    cap = hf.shape[0]
    size = 0
    ngoals = g_nodes.shape[0]
    bL0, bL1, by0, by1, bx0, bx1 = g_box[0], g_box[1], g_box[2], g_box[3], g_box[4], g_box[5]
    for i in range(s_nodes.shape[0]):
        n = s_nodes[i]
        if not math.isfinite(s_cost[i]) or lvl[n]:
            continue
        if stamp[n] == open_mark and g[n] <= s_cost[i]:
            continue
        lv = n // nxyp
        cn = n - lv * nxyp
        if cn == sc:
            xn, yn = sx, sy
        else:
            yy = cn // nxp
            xn, yn = cn - yy * nxp - 1 + 0.5, yy - 1 + 0.5
        g[n] = s_cost[i]
        parent[n] = n
        stamp[n] = open_mark
        h0 = _heur(lv, xn, yn, gx, gy, gz, heights, res, land_z, land_leg)
        if size >= cap:
            cap2 = cap * 2
            nf = np.empty(cap2, np.float64)
            nn = np.empty(cap2, np.int64)
            nf[:size] = hf[:size]
            nn[:size] = hn[:size]
            hf, hn, cap = nf, nn, cap2
        _push(hf, hn, size, g[n] + h0, n)
        size += 1
    dl0 = -1 if vertical else 0
    dl1 = 2 if vertical else 1
    best = np.inf
    best_node = -1
    expansions = 0
    pops = 0
    while size > 0:
        pops += 1
        if pops % check_every == 0 and _now() > deadline:
            return TIMEOUT_CODE, best, best_node, expansions, hf, hn
        f, n = _pop(hf, hn, size)
        size -= 1
        if f >= best:
            break
        if stamp[n] == closed_mark:
            continue
        ln = n // nxyp
        cn = n - ln * nxyp
        y = cn // nxp
        x = cn - y * nxp
        if cn == sc:
            xn, yn = sx, sy
        elif cn == gc:
            xn, yn = gx, gy
        else:
            xn, yn = x - 1 + 0.5, y - 1 + 0.5
        if lazy and parent[n] != n:
            p = parent[n]
            lp = p // nxyp
            cp = p - lp * nxyp
            if cp == sc:
                xp, yp = sx, sy
            elif cp == gc:
                xp, yp = gx, gy
            else:
                py = cp // nxp
                xp, yp = cp - py * nxp - 1 + 0.5, py - 1 + 0.5
            if not _los_p(lvl, slab, nxyp, nxp, nyp, heights, lp, xp, yp, ln, xn, yn):
                # Lazy Theta* path 1 failed: take the best closed neighbour m as parent,
                # through the neighbour edge m -> n under the rule the relaxation used for
                # it (no test for a trivial edge, line of sight otherwise). The node that
                # relaxed n is closed and passed that rule, so one always qualifies.
                g[n] = np.inf
                for dl in range(dl0, dl1):
                    for dy in range(-1, 2):
                        for dx in range(-1, 2):
                            if dl == 0 and dx == 0 and dy == 0:
                                continue
                            m = n + (dl * nyp + dy) * nxp + dx
                            if stamp[m] != closed_mark:
                                continue  # pads and blocked cells are never closed
                            lm = ln + dl
                            cm = m - lm * nxyp
                            if cm == sc:
                                xm, ym = sx, sy
                            elif cm == gc:
                                xm, ym = gx, gy
                            else:
                                xm, ym = x + dx - 1 + 0.5, y + dy - 1 + 0.5
                            c = g[m] + _dist(lm, xm, ym, ln, xn, yn, heights, res)
                            if not c < g[n]:
                                continue  # test the edge only when it can win
                            centres = cn != sc and cn != gc and cm != sc and cm != gc
                            if not _nbr_edge_free(lvl, slab, nxyp, nxp, nyp, heights, ln, cn,
                                                  xn, yn, dl, dy, dx, xm, ym, centres):
                                continue
                            g[n] = c
                            parent[n] = m
                if not math.isfinite(g[n]):
                    # unreachable while every relaxation checks its neighbour edge; kept so
                    # a node is never closed without a valid parent
                    continue
        stamp[n] = closed_mark
        expansions += 1
        if bL0 <= ln <= bL1 and by0 <= y <= by1 and bx0 <= x <= bx1:
            j = np.searchsorted(g_nodes, n)
            if j < ngoals and g_nodes[j] == n:
                total = g[n] + g_cost[j]
                if total < best:
                    best = total
                    best_node = n
        p = parent[n]
        lp = p // nxyp
        cp = p - lp * nxyp
        if cp == sc:
            xp, yp = sx, sy
        elif cp == gc:
            xp, yp = gx, gy
        else:
            py = cp // nxp
            xp, yp = cp - py * nxp - 1 + 0.5, py - 1 + 0.5
        gp = g[p]
        gn = g[n]
        for dl in range(dl0, dl1):
            lm = ln + dl
            for dy in range(-1, 2):
                for dx in range(-1, 2):
                    if dl == 0 and dx == 0 and dy == 0:
                        continue
                    m = n + (dl * nyp + dy) * nxp + dx
                    if lvl[m]:
                        continue  # blocked or a pad
                    sm = stamp[m]
                    if sm == closed_mark:
                        continue
                    gm = g[m] if sm == open_mark else np.inf
                    cm = cn + dy * nxp + dx
                    if cm == sc:
                        xm, ym = sx, sy
                    elif cm == gc:
                        xm, ym = gx, gy
                    else:
                        xm, ym = x + dx - 1 + 0.5, y + dy - 1 + 0.5
                    thr = gm - 1e-12
                    # the edge n -> m between free centres on one level needs no test: the
                    # inflation's slack covers it (as in the reference kernel)
                    centres = cn != sc and cn != gc and cm != sc and cm != gc
                    trivial = dl == 0 and centres
                    if lazy:
                        # Optimistic path 1; p -> m is verified when m is expanded. m is
                        # relaxed only through a valid neighbour edge n -> m (the rule
                        # Theta*'s path 2 uses), so that n qualifies as m's fallback parent
                        # should that check fail (Nash, Koenig & Tovey 2010: m must be a
                        # visible neighbour of n). When p == n this is the path-1 edge.
                        cand = gp + _dist(lp, xp, yp, lm, xm, ym, heights, res)
                        par = p
                        if not cand < thr:
                            continue
                        if not _nbr_edge_free(lvl, slab, nxyp, nxp, nyp, heights, ln, cn,
                                              xn, yn, dl, dy, dx, xm, ym, centres):
                            continue
                    else:
                        # Theta*: path 1 (from p) when p sees m, else path 2 (the edge from
                        # n). Line of sight is tested only when its answer can change g[m].
                        cand = gp + _dist(lp, xp, yp, lm, xm, ym, heights, res)
                        par = p
                        if cand < thr:
                            if not _los_p(lvl, slab, nxyp, nxp, nyp, heights,
                                          lp, xp, yp, lm, xm, ym):
                                cand = gn + _dist(ln, xn, yn, lm, xm, ym, heights, res)
                                par = n
                        else:
                            cand = gn + _dist(ln, xn, yn, lm, xm, ym, heights, res)
                            par = n
                            if not cand < thr:
                                continue
                            if _los_p(lvl, slab, nxyp, nxp, nyp, heights,
                                      lp, xp, yp, lm, xm, ym):
                                continue  # path 1 is taken and does not improve
                        # path 2 between levels or at start/goal: test the edge
                        if par == n and not trivial and not _los_p(
                                lvl, slab, nxyp, nxp, nyp, heights, ln, xn, yn, lm, xm, ym):
                            continue
                        if not cand < thr:
                            continue
                    g[m] = cand
                    parent[m] = par
                    stamp[m] = open_mark
                    if size >= cap:
                        cap2 = cap * 2
                        nf = np.empty(cap2, np.float64)
                        nn = np.empty(cap2, np.int64)
                        nf[:size] = hf[:size]
                        nn[:size] = hn[:size]
                        hf, hn, cap = nf, nn, cap2
                    _push(hf, hn, size, cand + _heur(lm, xm, ym, gx, gy, gz, heights, res, land_z,
                                                         land_leg), m)
                    size += 1
    if best_node < 0:
        return NO_PATH_CODE, np.inf, -1, expansions, hf, hn
    return SOLVED_CODE, best, best_node, expansions, hf, hn


@njit(cache=True)
def trace_padded(parent: np.ndarray, node: int, nyp: int, nxp: int) -> np.ndarray:
    """Unpadded node ids (``level * ny * nx + iy * nx + ix``) from the start to ``node``."""
    ny = nyp - 2
    nx = nxp - 2
    nxyp = nyp * nxp
    count = 1
    n = node
    while parent[n] != n:
        n = parent[n]
        count += 1
    out = np.empty(count, np.int64)
    n = node
    for k in range(count - 1, -1, -1):
        L = n // nxyp
        r = n - L * nxyp
        y = r // nxp
        x = r - y * nxp
        out[k] = ((L - 1) * ny + (y - 1)) * nx + (x - 1)
        n = parent[n]
    return out


# ---------------------------------------------------------------- workspace
_STAMP_LIMIT = 2**31 - 3  # int32 stamps: 2 * query + 1 must stay representable


def pad_mask(a: np.ndarray) -> np.ndarray:
    """``a`` ([L, iy, ix], truthy = blocked) padded by one blocked cell on every side
    (levels too), as a flat uint8 array."""
    return np.pad(np.asarray(a, dtype=np.uint8), 1, constant_values=1).reshape(-1)


def pad_slabs(slab: np.ndarray, nl: int) -> np.ndarray:
    """Slab masks indexed by padded level: entry L blocks cells between padded levels L and
    L+1 (unpadded slab L-1); everything else blocked."""
    _, ny, nx = slab.shape
    full = np.ones((nl, ny, nx), np.uint8)
    k = min(nl - 1, slab.shape[0])
    full[:k] = slab[:k]
    out = np.ones((nl + 2, ny + 2, nx + 2), np.uint8)
    out[1:-1, 1:-1, 1:-1] = full
    return out.reshape(-1)


class Workspace:
    """Search arrays for grids of one shape, reused across queries: ``g``, ``parent`` and a
    ``stamp`` per padded node (query q marks reached nodes 2q and closed ones 2q + 1, so
    nothing is reset between queries), and the heap, grown on demand and kept."""

    def __init__(self, shape: tuple[int, int, int]) -> None:
        nl, ny, nx = shape
        self.shape = shape
        self.padded = (nl + 2, ny + 2, nx + 2)
        n = (nl + 2) * (ny + 2) * (nx + 2)
        self.g = np.empty(n, np.float64)
        self.parent = np.empty(n, np.int64)
        self.stamp = np.zeros(n, np.int32)
        self.query = 0
        self.heap_f = np.empty(1 << 12, np.float64)
        self.heap_n = np.empty(1 << 12, np.int64)

    def search(self, lvl: np.ndarray, slab: np.ndarray, heights: np.ndarray, res: float,
               sx: float, sy: float, gx: float, gy: float, gz: float,
               starts: list[tuple[tuple[int, int, int], float]],
               goals: list[tuple[tuple[int, int, int], float]], vertical: bool, lazy: bool,
               deadline: float, check_every: int = 256, landing_bound: bool = False
               ) -> tuple[int, float, int, np.ndarray]:
        """One query on padded masks (see :func:`theta_star_ws`; ``heights`` unpadded, per
        level; ``starts``/``goals`` as ``((L, iy, ix), leg cost m)``, unpadded cells).

        Returns
        -------
        status, cost, expansions, path
            ``SOLVED_CODE`` / ``NO_PATH_CODE`` / ``TIMEOUT_CODE``, the cost (m), the
            expansions and the route's unpadded node ids (empty unless solved).
        """
        nlp, nyp, nxp = self.padded

        def padded(c: tuple[int, int, int]) -> int:
            return ((c[0] + 1) * nyp + c[1] + 1) * nxp + c[2] + 1

        land_z, land_leg = 0.0, 0.0
        if landing_bound and goals:
            low = float(min(np.asarray(heights)[c[0]] for c, _ in goals))
            if gz <= low:
                # every landing level is at or above `low` and the goal below it: the
                # last leg is at least low - gz; at 0 the bound is the straight line
                land_z, land_leg = low, low - gz
        self.query += 1
        if 2 * self.query + 1 >= _STAMP_LIMIT:
            self.stamp[:] = 0
            self.query = 1
        hp = np.concatenate([heights[:1], heights, heights[-1:]]).astype(np.float64)
        s_nodes = np.array([padded(c) for c, _ in starts], np.int64)
        s_cost = np.array([v for _, v in starts], np.float64)
        g_all = np.array([padded(c) for c, _ in goals], np.int64)
        order = np.argsort(g_all, kind="stable")
        g_nodes = g_all[order]
        g_cost = np.array([v for _, v in goals], np.float64)[order]
        cells = np.array([c for c, _ in goals], np.int64).reshape(-1, 3) + 1
        box = np.array([cells[:, 0].min(), cells[:, 0].max(), cells[:, 1].min(),
                        cells[:, 1].max(), cells[:, 2].min(), cells[:, 2].max()], np.int64)
        status, cost, node, exp, hf, hn = theta_star_ws(
            lvl, slab, nlp, nyp, nxp, hp, float(res), float(sx), float(sy), float(gx),
            float(gy), float(gz), s_nodes, s_cost, g_nodes, g_cost, box, bool(vertical),
            bool(lazy), self.g, self.parent, self.stamp, self.query, self.heap_f, self.heap_n,
            float(deadline), int(check_every), float(land_z), float(land_leg))
        self.heap_f, self.heap_n = hf, hn
        if status != SOLVED_CODE:
            return int(status), math.inf, int(exp), np.empty(0, np.int64)
        return int(status), float(cost), int(exp), trace_padded(self.parent, node, nyp, nxp)
