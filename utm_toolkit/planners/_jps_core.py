"""Jump-point search on the layered flight-level lattice (numba), exact like the plain A*.

The lattice is the grid planners' (:class:`~utm_toolkit.planners.grid.Lattice`): 8-connected
moves on each level (a diagonal needs only its two end cells free: the lattice's corner
cutting), level changes to a neighbouring level above the same or an adjacent cell (free
target, level-change restriction clear at both columns). Move costs are the moves' Euclidean
lengths. This module finds the same optimal cost as the plain A* (``_astar_core``) while
expanding only *jump points*:

- **in-plane** (Harabor & Grastien 2011, corner cutting allowed): a straight run only turns
  where a side cell is restricted and the diagonal cell beyond it is free (a *forced*
  neighbour), a diagonal run spawns its two straight component runs at every step; every
  other neighbour is reached at least as cheaply from the parent without the node. Runs
  are scanned 64 cells per step on bit-packed rows and columns (JPS-B, Harabor & Grastien
  2014), the forced-neighbour masks computed from the neighbouring rows on the fly;
- **level changes**: a move sequence "horizontal move ``d``, then level change ``m``"
  costs the same as "``m`` first, then ``d`` on the other level" (the same two moves), so
  among optimal routes there is one whose level changes come as early as they can. A level
  change ``m`` is therefore only generated at a cell ``x`` entered by ``d`` when it is valid
  at ``x`` and not at ``x - d`` (a *rising edge* of its validity along the run), and at
  nodes entered by a level change or at a start (where every move is generated). Runs stop
  at rising edges; their positions are precomputed per level and run direction as bit masks
  (:func:`build_bits`);
- **sparse workspace**: only jump points get a record (g, parent, incoming move), in a pool
  indexed by an open-addressing hash table, so memory follows the search, not the lattice.

Several starts (with their leg costs) and goals (with theirs) are searched at once, like the
plain A*: closing a goal node pushes a virtual entry ``g + leg``, and the search ends when
that entry is the cheapest in the open list. The heuristic is the plain A*'s, shifted by
``h_add`` (admissible for every goal), consistent, so the first expansion of a node is
optimal and the returned cost is the lattice optimum.

Coordinates inside the kernel are padded by one restricted cell on every side (``yy = iy +
1``, ``xx = ix + 1``); a node key is ``(L * (ny + 2) + yy) * (nx + 2) + xx``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit
from numba.cpython.unsafe.numbers import leading_zeros, trailing_zeros

from ._astar_core import _heap_pop, _heap_push, _heur, _now

U1 = np.uint64(1)
U0 = np.uint64(0)
ALL = np.uint64(0xFFFFFFFFFFFFFFFF)
S63 = np.uint64(63)

#: Run directions (dx, dy): E, NE, N, NW, W, SW, S, SE; ENTRY marks a node entered by a level
#: change or a start (every move is generated from it).
DX = np.array([1, 1, 0, -1, -1, -1, 0, 1], np.int64)
DY = np.array([0, 1, 1, 1, 0, -1, -1, -1], np.int64)
ENTRY = 8
#: Row-major event planes: E, W, NE, NW, SE, SW; column-major: N, S.
_ROW_PLANE = np.array([0, 2, -1, 3, 1, 5, -1, 4], np.int64)  # by direction
_COL_PLANE = np.array([-1, -1, 0, -1, -1, -1, 1, -1], np.int64)
#: The 18 level changes (ex, ey, s).
LEVEL_MOVES = np.array([(ex, ey, s) for s in (1, -1) for ey in (-1, 0, 1) for ex in (-1, 0, 1)],
                       np.int64)


@dataclass(frozen=True, eq=False)
class JumpBits:
    """Bit-packed restrictions of a lattice for :func:`jps_search` (see :func:`build_bits`).

    ``rows[L, yy, w]`` / ``cols[L, xx, w]``: restricted cells (1) by row / by column, padded
    by one restricted cell on every side and to whole words; ``between[L, yy, w]``: the
    level-change restriction between L and L+1; ``ev_rows[L, plane, yy, w]`` and
    ``ev_cols``: where a run in each direction must stop for a rising level change (empty
    without levels to change to).
    """

    shape: tuple[int, int, int]
    rows: np.ndarray
    cols: np.ndarray
    between: np.ndarray
    ev_rows: np.ndarray
    ev_cols: np.ndarray

    @property
    def three_d(self) -> bool:
        return self.ev_rows.shape[0] > 0

    @property
    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.rows, self.cols, self.between, self.ev_rows,
                                      self.ev_cols))


# ============================================================================ packing
@njit(cache=True)
def _pack_rows(a: np.ndarray, W: int) -> np.ndarray:
    """``a`` (nl, ny, nx) uint8 -> (nl, ny + 2, W) words, bit ``xx`` of row ``yy`` = cell
    (yy - 1, xx - 1); 1 = restricted, and every padding bit is 1."""
    nl, ny, nx = a.shape
    out = np.full((nl, ny + 2, W), ALL, np.uint64)
    for L in range(nl):
        for y in range(ny):
            for x in range(nx):
                if a[L, y, x] == 0:
                    p = x + 1
                    out[L, y + 1, p >> 6] &= ~(U1 << np.uint64(p & 63))
    return out


@njit(cache=True)
def _pack_cols(a: np.ndarray, H: int) -> np.ndarray:
    """``a`` (nl, ny, nx) uint8 -> (nl, nx + 2, H) words, bit ``yy`` of column ``xx``."""
    nl, ny, nx = a.shape
    out = np.full((nl, nx + 2, H), ALL, np.uint64)
    for L in range(nl):
        for y0 in range(0, ny, 64):  # one band of 64 rows at a time (stays in cache)
            y1 = min(ny, y0 + 64)
            for x in range(nx):
                for y in range(y0, y1):
                    if a[L, y, x] == 0:
                        p = y + 1
                        out[L, x + 1, p >> 6] &= ~(U1 << np.uint64(p & 63))
    return out


@njit(cache=True)
def _shift_x(row: np.ndarray, w: int, dx: int) -> np.uint64:
    """Word ``w`` of ``row`` read ``dx`` cells to the east (bit p <- bit p + dx)."""
    v = row[w]
    if dx == 1:
        nxt = row[w + 1] if w + 1 < row.shape[0] else ALL
        return (v >> U1) | (nxt << S63)
    if dx == -1:
        prv = row[w - 1] if w > 0 else ALL
        return (v << U1) | (prv >> S63)
    return v


@njit(cache=True)
def _transpose_into(src: np.ndarray, dst: np.ndarray, nyp: int, nxp: int) -> None:
    """OR the bit matrix ``src`` (rows yy, bits xx) into ``dst`` (rows xx, bits yy)."""
    for yy in range(nyp):
        wy = yy >> 6
        by = np.uint64(yy & 63)
        for w in range(src.shape[1]):
            v = src[yy, w]
            while v != U0:
                t = int(trailing_zeros(v))  # type: ignore[call-arg]
                v &= v - U1
                xx = (w << 6) + t
                if xx < nxp:
                    dst[xx, wy] |= U1 << by


@njit(cache=True)
def _events(rows: np.ndarray, between: np.ndarray, nx: int, ny: int, moves: np.ndarray,
            ev_rows: np.ndarray, ev_cols: np.ndarray) -> None:
    """Rising edges of every level change's validity along each run direction."""
    nl, nyp, W = rows.shape
    H = ev_cols.shape[3]
    nxp = nx + 2
    V = np.zeros((nyp, W), np.uint64)
    RN = np.zeros((nyp, W), np.uint64)
    RS = np.zeros((nyp, W), np.uint64)
    for L in range(nl):
        RN[:, :] = U0
        RS[:, :] = U0
        for k in range(moves.shape[0]):
            ex, ey, s = moves[k, 0], moves[k, 1], moves[k, 2]
            tl = L + s
            if tl < 0 or tl >= nl:
                continue
            Lb = L if s > 0 else L - 1
            # V = valid at (yy, xx): target free, level-change restriction clear at both
            V[:, :] = U0
            for yy in range(1, nyp - 1):
                ty = yy + ey
                for w in range(W):
                    tgt = _shift_x(rows[tl, ty], w, ex) | _shift_x(between[Lb, ty], w, ex)
                    V[yy, w] = ~(tgt | between[Lb, yy, w] | rows[L, yy, w])
            for yy in range(1, nyp - 1):
                for w in range(W):
                    v = V[yy, w]
                    if v == U0:
                        continue
                    # a run entering (yy, xx) from (yy - dy, xx - dx): rising = v & ~prev
                    for d in range(8):
                        dx = DX[d]
                        dy = DY[d]
                        prev = _shift_x(V[yy - dy], w, -dx)
                        r = v & ~prev
                        if r == U0:
                            continue
                        pr = _ROW_PLANE[d]
                        if pr >= 0:
                            ev_rows[L, pr, yy, w] |= r
                        elif dy > 0:
                            RN[yy, w] |= r
                        else:
                            RS[yy, w] |= r
        _transpose_into(RN, ev_cols[L, 0], nyp, nxp)
        _transpose_into(RS, ev_cols[L, 1], nyp, nxp)
    _ = H


def build_bits(blocked: np.ndarray, between: np.ndarray, three_d: bool) -> JumpBits:
    """The bit planes of a lattice: ``blocked`` (nl, ny, nx) and ``between`` (nl - 1, ny, nx)
    uint8 (1 = restricted); the level-change events only when ``three_d`` (and nl > 1)."""
    b = np.ascontiguousarray(blocked, dtype=np.uint8)
    nl, ny, nx = b.shape
    W = (nx + 2 + 63) // 64 + 1
    H = (ny + 2 + 63) // 64 + 1
    rows = _pack_rows(b, W)
    cols = _pack_cols(b, H)
    if nl > 1 and between.shape[0] >= nl - 1:
        bt = _pack_rows(np.ascontiguousarray(between[:nl - 1], dtype=np.uint8), W)
    else:
        bt = np.full((max(nl - 1, 0), ny + 2, W), ALL, np.uint64)
    if three_d and nl > 1:
        ev_r = np.zeros((nl, 6, ny + 2, W), np.uint64)
        ev_c = np.zeros((nl, 2, nx + 2, H), np.uint64)
        _events(rows, bt, nx, ny, LEVEL_MOVES, ev_r, ev_c)
    else:
        ev_r = np.zeros((0, 6, 1, 1), np.uint64)
        ev_c = np.zeros((0, 2, 1, 1), np.uint64)
    return JumpBits((nl, ny, nx), rows, cols, bt, ev_r, ev_c)


# ============================================================================ scans
@njit(cache=True, inline="always")
def _bit(row: np.ndarray, p: int) -> bool:
    return ((row[p >> 6] >> np.uint64(p & 63)) & U1) != U0


@njit(cache=True)
def _scan_fwd(A: np.ndarray, EV: np.ndarray, plane: int, use_ev: bool, L: int, r: int,
              p0: int) -> tuple[int, bool]:
    """First position > ``p0`` of line ``r`` (a row of ``A[L]``) where a run towards higher
    positions stops: ``(p, True)`` restricted at p (the run ends at p - 1), ``(p, False)``
    a jump point at p (forced neighbour on the side lines r +- 1, or a rising edge)."""
    p = p0 + 1
    w = p >> 6
    first = True
    a = A[L, r]
    up = A[L, r + 1]
    dn = A[L, r - 1]
    while True:
        b = a[w]
        u = up[w]
        d = dn[w]
        u1 = (u >> U1) | (up[w + 1] << S63)
        d1 = (d >> U1) | (dn[w + 1] << S63)
        s = b | (u & ~u1) | (d & ~d1)
        if use_ev:
            s |= EV[L, plane, r, w]
        if first:
            s &= ALL << np.uint64(p & 63)
            first = False
        if s != U0:
            q = (w << 6) + int(trailing_zeros(s))  # type: ignore[call-arg]
            return q, ((b >> np.uint64(q & 63)) & U1) != U0
        w += 1


@njit(cache=True)
def _scan_bwd(A: np.ndarray, EV: np.ndarray, plane: int, use_ev: bool, L: int, r: int,
              p0: int) -> tuple[int, bool]:
    """:func:`_scan_fwd` towards lower positions (position 0 is always restricted)."""
    p = p0 - 1
    w = p >> 6
    first = True
    a = A[L, r]
    up = A[L, r + 1]
    dn = A[L, r - 1]
    while True:
        b = a[w]
        u = up[w]
        d = dn[w]
        upp = up[w - 1] if w > 0 else ALL
        dnp = dn[w - 1] if w > 0 else ALL
        u1 = (u << U1) | (upp >> S63)
        d1 = (d << U1) | (dnp >> S63)
        s = b | (u & ~u1) | (d & ~d1)
        if use_ev:
            s |= EV[L, plane, r, w]
        if first:
            s &= ALL >> np.uint64(63 - (p & 63))
            first = False
        if s != U0:
            q = (w << 6) + 63 - int(leading_zeros(s))  # type: ignore[call-arg]
            return q, ((b >> np.uint64(q & 63)) & U1) != U0
        w -= 1


@njit(cache=True)
def _goal_on_line(gkeys: np.ndarray, gL: np.ndarray, gy: np.ndarray, gx: np.ndarray, L: int,
                  along_x: bool, r: int, lo: int, hi: int, fwd: bool) -> int:
    """The nearest goal (position along the line) strictly after/before the run's origin
    and within [lo, hi], or -1."""
    best = -1
    for j in range(gkeys.shape[0]):
        if gL[j] != L:
            continue
        if along_x:
            if gy[j] != r:
                continue
            q = gx[j]
        else:
            if gx[j] != r:
                continue
            q = gy[j]
        if lo <= q <= hi and (best < 0 or (fwd and q < best) or (not fwd and q > best)):
            best = q
    return best


@njit(cache=True)
def _jump_straight(rows: np.ndarray, cols: np.ndarray, ev_rows: np.ndarray,
                   ev_cols: np.ndarray, use_ev: bool, L: int, yy: int, xx: int, d: int,
                   grow: np.ndarray, gcol: np.ndarray, gkeys: np.ndarray, gL: np.ndarray,
                   gy: np.ndarray, gx: np.ndarray) -> int:
    """The jump point reached by a straight run from (L, yy, xx) in direction ``d`` (its
    distance in cells), or -1."""
    if d == 0 or d == 4:  # along the row
        if d == 0:
            q, blocked = _scan_fwd(rows, ev_rows, _ROW_PLANE[d], use_ev, L, yy, xx)
        else:
            q, blocked = _scan_bwd(rows, ev_rows, _ROW_PLANE[d], use_ev, L, yy, xx)
        if grow[L, yy] != 0:
            if d == 0:
                g = _goal_on_line(gkeys, gL, gy, gx, L, True, yy, xx + 1,
                                  q - 1 if blocked else q, True)
            else:
                g = _goal_on_line(gkeys, gL, gy, gx, L, True, yy, q + 1 if blocked else q,
                                  xx - 1, False)
            if g >= 0:
                return abs(g - xx)
        if blocked:
            return -1
        return abs(q - xx)
    if d == 2:
        q, blocked = _scan_fwd(cols, ev_cols, _COL_PLANE[d], use_ev, L, xx, yy)
    else:
        q, blocked = _scan_bwd(cols, ev_cols, _COL_PLANE[d], use_ev, L, xx, yy)
    if gcol[L, xx] != 0:
        if d == 2:
            g = _goal_on_line(gkeys, gL, gy, gx, L, False, xx, yy + 1,
                              q - 1 if blocked else q, True)
        else:
            g = _goal_on_line(gkeys, gL, gy, gx, L, False, xx, q + 1 if blocked else q,
                              yy - 1, False)
        if g >= 0:
            return abs(g - yy)
    if blocked:
        return -1
    return abs(q - yy)


@njit(cache=True)
def _is_goal(gkeys: np.ndarray, key: int) -> int:
    j = np.searchsorted(gkeys, key)
    if j < gkeys.shape[0] and gkeys[j] == key:
        return int(j)
    return -1


@njit(cache=True)
def _jump_diag(rows: np.ndarray, cols: np.ndarray, ev_rows: np.ndarray, ev_cols: np.ndarray,
               use_ev: bool, L: int, yy: int, xx: int, d: int, grow: np.ndarray,
               gcol: np.ndarray, gkeys: np.ndarray, gL: np.ndarray, gy: np.ndarray,
               gx: np.ndarray, nyp: int, nxp: int) -> int:
    """The jump point reached by a diagonal run (its length in steps), or -1."""
    dx = DX[d]
    dy = DY[d]
    dh = 0 if dx > 0 else 4  # the straight components
    dv = 2 if dy > 0 else 6
    plane = _ROW_PLANE[d]
    k = 0
    while True:
        yy += dy
        xx += dx
        k += 1
        row = rows[L, yy]
        if _bit(row, xx):
            return -1
        if grow[L, yy] != 0 and _is_goal(gkeys, (L * nyp + yy) * nxp + xx) >= 0:
            return k
        if use_ev and _bit(ev_rows[L, plane, yy], xx):
            return k
        # forced: (-dx, dy) when (-dx, 0) is restricted, (dx, -dy) when (0, -dy) is
        if _bit(row, xx - dx) and not _bit(rows[L, yy + dy], xx - dx):
            return k
        if _bit(rows[L, yy - dy], xx) and not _bit(rows[L, yy - dy], xx + dx):
            return k
        if _jump_straight(rows, cols, ev_rows, ev_cols, use_ev, L, yy, xx, dh, grow, gcol,
                          gkeys, gL, gy, gx) >= 0:
            return k
        if _jump_straight(rows, cols, ev_rows, ev_cols, use_ev, L, yy, xx, dv, grow, gcol,
                          gkeys, gL, gy, gx) >= 0:
            return k


# ============================================================================ workspace
@njit(cache=True, inline="always")
def _hash(key: int, mask: int) -> int:
    h = np.uint64(key) * np.uint64(0x9E3779B97F4A7C15)
    return int(np.int64((h >> np.uint64(29)) & np.uint64(mask)))


@njit(cache=True)
def _lookup(hkeys: np.ndarray, hvals: np.ndarray, key: int) -> int:
    mask = hkeys.shape[0] - 1
    i = _hash(key, mask)
    while True:
        k = hkeys[i]
        if k == key:
            return hvals[i]
        if k < 0:
            return -1
        i = (i + 1) & mask


@njit(cache=True)
def _insert(hkeys: np.ndarray, hvals: np.ndarray, key: int, val: int) -> None:
    mask = hkeys.shape[0] - 1
    i = _hash(key, mask)
    while hkeys[i] >= 0:
        i = (i + 1) & mask
    hkeys[i] = key
    hvals[i] = val


@njit(cache=True)
def _rehash(pkey: np.ndarray, n: int, cap: int) -> tuple[np.ndarray, np.ndarray]:
    hkeys = np.full(cap, -1, np.int64)
    hvals = np.empty(cap, np.int64)
    for i in range(n):
        _insert(hkeys, hvals, pkey[i], i)
    return hkeys, hvals


@njit(cache=True)
def _grow_pool(pkey: np.ndarray, pg: np.ndarray, ppar: np.ndarray, pdir: np.ndarray,
               pclosed: np.ndarray, n: int):
    cap = pkey.shape[0] * 2
    k2 = np.empty(cap, np.int64)
    g2 = np.empty(cap, np.float64)
    p2 = np.empty(cap, np.int64)
    d2 = np.empty(cap, np.int8)
    c2 = np.empty(cap, np.bool_)
    k2[:n] = pkey[:n]
    g2[:n] = pg[:n]
    p2[:n] = ppar[:n]
    d2[:n] = pdir[:n]
    c2[:n] = pclosed[:n]
    return k2, g2, p2, d2, c2


@njit(cache=True)
def _lvalid(rows: np.ndarray, between: np.ndarray, nl: int, L: int, yy: int, xx: int,
            ex: int, ey: int, s: int) -> bool:
    """Whether the level change (ex, ey, s) from (L, yy, xx) is allowed."""
    tl = L + s
    if tl < 0 or tl >= nl:
        return False
    Lb = L if s > 0 else L - 1
    ty = yy + ey
    tx = xx + ex
    if _bit(rows[tl, ty], tx):
        return False
    return not (_bit(between[Lb, yy], xx) or _bit(between[Lb, ty], tx))


# ============================================================================ search
@njit(cache=True, error_model="numpy")
def jps_search(rows: np.ndarray, cols: np.ndarray, between: np.ndarray, ev_rows: np.ndarray,
               ev_cols: np.ndarray, three_d: bool, ny: int, nx: int, res: float,
               levels: np.ndarray, dzmin: float, starts: np.ndarray, start_g: np.ndarray,
               goals: np.ndarray, goal_c: np.ndarray, target: int, h_add: float,
               heuristic: int, weight: float, prune: float, deadline: float, check_every: int,
               cap: int):
    """Jump-point search from ``starts`` (padded node keys, initial costs ``start_g``) to
    ``goals`` (sorted padded keys, leg costs ``goal_c``); see the module docstring.

    Returns ``(cost, expansions, path_keys, start_key, timed_out, pool_size)``: the best
    total cost (legs included; inf if no goal is reachable or on timeout), the jump points
    from the start to the goal (padded keys), how many jump points were expanded and how
    many records the workspace held.
    """
    nl = rows.shape[0]
    nyp = ny + 2
    nxp = nx + 2
    nxy = nyp * nxp
    use_ev = three_d and ev_rows.shape[0] > 0
    diag = res * math.sqrt(2.0)
    c_hv = math.sqrt(res * res + dzmin * dzmin)
    c_3 = math.sqrt(2.0 * res * res + dzmin * dzmin)
    tL = target // nxy
    ty = (target % nxy) // nxp
    tx = target % nxp
    tz = levels[tL]
    ngoal = goals.shape[0]
    gL = np.empty(ngoal, np.int64)
    gy = np.empty(ngoal, np.int64)
    gx = np.empty(ngoal, np.int64)
    grow = np.zeros((nl, nyp), np.uint8)
    gcol = np.zeros((nl, nxp), np.uint8)
    for j in range(ngoal):
        gL[j] = goals[j] // nxy
        gy[j] = (goals[j] % nxy) // nxp
        gx[j] = goals[j] % nxp
        grow[gL[j], gy[j]] = 1
        gcol[gL[j], gx[j]] = 1
    # workspace: a pool of node records and a hash table key -> pool index
    pkey = np.empty(cap, np.int64)
    pg = np.empty(cap, np.float64)
    ppar = np.empty(cap, np.int64)
    pdir = np.empty(cap, np.int8)
    pclosed = np.empty(cap, np.bool_)
    hkeys = np.full(2 * cap, -1, np.int64)
    hvals = np.empty(2 * cap, np.int64)
    npool = 0
    heap = np.empty(2 * cap, np.float64)
    hcap = cap
    size = 0
    # successors are collected here per expansion: (key, g, dir)
    skey = np.empty(64, np.int64)
    sg = np.empty(64, np.float64)
    sdir = np.empty(64, np.int8)
    for i in range(starts.shape[0]):
        key = starts[i]
        j = _lookup(hkeys, hvals, key)
        if j >= 0:
            if pg[j] <= start_g[i]:
                continue
        else:
            j = npool
            npool += 1
            pkey[j] = key
            _insert(hkeys, hvals, key, j)
        pg[j] = start_g[i]
        ppar[j] = -1
        pdir[j] = ENTRY
        pclosed[j] = False
        L = key // nxy
        y = (key % nxy) // nxp
        x = key % nxp
        h = _heur(heuristic, abs(x - tx), abs(y - ty), abs(levels[L] - tz), abs(L - tL), res,
                  dzmin, diag, c_hv, c_3) + h_add
        if h < 0.0:
            h = 0.0
        _heap_push(heap, size, pg[j] + weight * h, j)
        size += 1
    best = np.inf
    best_goal = -1
    expansions = 0
    while size > 0:
        if heap[0] >= prune:
            break  # nothing open can beat the bound: no route shorter than it
        n = _heap_pop(heap, size)
        size -= 1
        if n < 0:
            break  # the virtual goal entry: nothing left open is cheaper
        if pclosed[n]:
            continue
        pclosed[n] = True
        expansions += 1
        # the clock (an object-mode call) early and then every check_every expansions
        if (expansions < 64 and expansions % 16 == 1 or expansions % check_every == 0) \
                and _now() > deadline:
            return np.inf, expansions, np.empty(0, np.int64), -1, True, npool
        key = pkey[n]
        gn = pg[n]
        L = key // nxy
        yy = (key % nxy) // nxp
        xx = key % nxp
        if grow[L, yy] != 0:
            j = _is_goal(goals, key)
            if j >= 0 and gn + goal_c[j] < best:
                best = gn + goal_c[j]
                best_goal = n
                if size + 1 >= hcap:
                    heap = _grow_heap(heap, size)
                    hcap = heap.shape[0] // 2
                _heap_push(heap, size, best, -1)
                size += 1
        dn = pdir[n]
        ns = 0
        # ---- in-plane successors
        for d in range(8):
            dx = DX[d]
            dy = DY[d]
            want = False
            if dn in (ENTRY, d):
                want = True
            elif dn % 2 == 1:  # arrived diagonally: its components, and forced diagonals
                pdx = DX[dn]
                pdy = DY[dn]
                if d % 2 == 0:
                    want = (dx == pdx and dy == 0) or (dy == pdy and dx == 0)
                elif dx == -pdx and dy == pdy:
                    want = _bit(rows[L, yy], xx - pdx) and not _bit(rows[L, yy + pdy], xx - pdx)
                elif dx == pdx and dy == -pdy:
                    want = _bit(rows[L, yy - pdy], xx) and not _bit(rows[L, yy - pdy], xx + pdx)
            else:  # arrived straight: forced diagonals beyond a restricted side cell
                pdx = DX[dn]
                pdy = DY[dn]
                if d % 2 == 1 and (dx == pdx or dy == pdy):
                    sx = dx - pdx  # the side (perpendicular) offset
                    sy = dy - pdy
                    want = _bit(rows[L, yy + sy], xx + sx) and \
                        not _bit(rows[L, yy + dy], xx + dx)
            if not want:
                continue
            if d % 2 == 0:
                k = _jump_straight(rows, cols, ev_rows, ev_cols, use_ev, L, yy, xx, d, grow,
                                   gcol, goals, gL, gy, gx)
                c = k * res
            else:
                k = _jump_diag(rows, cols, ev_rows, ev_cols, use_ev, L, yy, xx, d, grow,
                               gcol, goals, gL, gy, gx, nyp, nxp)
                c = k * diag
            if k > 0:
                skey[ns] = (L * nyp + yy + k * dy) * nxp + xx + k * dx
                sg[ns] = gn + c
                sdir[ns] = d
                ns += 1
        # ---- level changes: all from an entry, rising edges after a horizontal move
        if three_d:
            for mi in range(LEVEL_MOVES.shape[0]):
                ex = LEVEL_MOVES[mi, 0]
                ey = LEVEL_MOVES[mi, 1]
                s = LEVEL_MOVES[mi, 2]
                if not _lvalid(rows, between, nl, L, yy, xx, ex, ey, s):
                    continue
                if dn != ENTRY and _lvalid(rows, between, nl, L, yy - DY[dn], xx - DX[dn],
                                           ex, ey, s):
                    continue
                tl = L + s
                vz = levels[tl] - levels[L]
                hh = (ex * ex + ey * ey) * res * res
                skey[ns] = (tl * nyp + yy + ey) * nxp + xx + ex
                sg[ns] = gn + math.sqrt(hh + vz * vz)
                sdir[ns] = ENTRY
                ns += 1
        # ---- push
        for i in range(ns):
            k2 = skey[i]
            g2 = sg[i]
            j = _lookup(hkeys, hvals, k2)
            if j >= 0:
                if pclosed[j] or pg[j] <= g2:
                    continue
            else:
                if npool >= pkey.shape[0]:
                    pkey, pg, ppar, pdir, pclosed = _grow_pool(pkey, pg, ppar, pdir,
                                                               pclosed, npool)
                    hkeys, hvals = _rehash(pkey, npool, 2 * pkey.shape[0])
                j = npool
                npool += 1
                pkey[j] = k2
                _insert(hkeys, hvals, k2, j)
                pclosed[j] = False
            pg[j] = g2
            ppar[j] = n
            pdir[j] = sdir[i]
            L2 = k2 // nxy
            y2 = (k2 % nxy) // nxp
            x2 = k2 % nxp
            h = _heur(heuristic, abs(x2 - tx), abs(y2 - ty), abs(levels[L2] - tz),
                      abs(L2 - tL), res, dzmin, diag, c_hv, c_3) + h_add
            if h < 0.0:
                h = 0.0
            if size + 1 >= hcap:
                heap = _grow_heap(heap, size)
                hcap = heap.shape[0] // 2
            _heap_push(heap, size, g2 + weight * h, j)
            size += 1
    if best_goal < 0 or best >= prune:
        return np.inf, expansions, np.empty(0, np.int64), -1, False, npool
    count = 0
    n = best_goal
    while n != -1:
        count += 1
        n = ppar[n]
    path = np.empty(count, np.int64)
    n = best_goal
    i = count - 1
    while n != -1:
        path[i] = pkey[n]
        i -= 1
        n = ppar[n]
    return best, expansions, path, path[0], False, npool


@njit(cache=True)
def _grow_heap(heap: np.ndarray, size: int) -> np.ndarray:
    out = np.empty(heap.shape[0] * 2, np.float64)
    out[:2 * size] = heap[:2 * size]
    return out


# ============================================================================ wrapper
def search(bits: JumpBits, res: float, levels: np.ndarray,
           starts: list[tuple[tuple[int, int, int], float]],
           goals: list[tuple[tuple[int, int, int], float]], heuristic: int, three_d: bool,
           deadline: float = math.inf, check_every: int = 1024, weight: float = 1.0,
           bound: float = math.inf
           ) -> tuple[float, int, np.ndarray, int, int, bool, int]:
    """One query (``((L, iy, ix), leg cost m)`` starts and goals, unpadded cells).

    Returns ``(cost_m, expansions, path, start_index, goal_index, timed_out, records)``;
    ``path`` is the ``(N, 3)`` array of jump points (unpadded ``L, iy, ix``) from the start
    to the goal: consecutive ones are joined by a straight or diagonal run on one level or
    by one level change. With a finite ``bound`` (m, weight 1) the search gives up, returning
    no route, as soon as no open node can lead to a route cheaper than it.
    """
    from ._astar_core import heuristic_between

    nl, ny, nx = bits.shape
    nyp, nxp = ny + 2, nx + 2

    def key(c: tuple[int, int, int]) -> int:
        return (c[0] * nyp + c[1] + 1) * nxp + c[2] + 1

    lv = np.asarray(levels, np.float64)
    s_keys = np.array([key(c) for c, _ in starts], np.int64)
    s_cost = np.array([c for _, c in starts], np.float64)
    g_keys = np.array([key(c) for c, _ in goals], np.int64)
    g_cost = np.array([c for _, c in goals], np.float64)
    order = np.argsort(g_keys, kind="stable")
    g_sorted, c_sorted = g_keys[order], g_cost[order]
    cells = np.array([c for c, _ in goals], np.int64)
    centre = cells.mean(axis=0)
    t_cell = cells[int(np.argmin(((cells - centre) ** 2).sum(axis=1)))]
    target = key((int(t_cell[0]), int(t_cell[1]), int(t_cell[2])))
    # heuristic_between works on padded levels (pads repeat the edges) and padded keys
    lvp = np.concatenate([lv[:1], lv, lv[-1:]])

    def padded3(k: int) -> int:
        return k + nyp * nxp  # one padding level below

    h_add = min(float(c) - float(heuristic_between(heuristic, padded3(int(n)),
                                                       padded3(target), nyp, nxp, res, lvp))
                for n, c in zip(g_keys, g_cost, strict=True))
    dz = np.diff(lv)
    dzmin = float(dz.min()) if len(dz) else 1.0
    cap = 1 << 16
    cost, exp, path, sk, timed_out, records = jps_search(
        bits.rows, bits.cols, bits.between, bits.ev_rows, bits.ev_cols, bool(three_d), ny, nx,
        float(res), lv, dzmin, s_keys, s_cost, g_sorted, c_sorted, target, h_add, heuristic,
        float(weight), float(bound) if weight == 1.0 else math.inf,
        float(min(deadline, 1e300)), int(check_every), cap)
    if not math.isfinite(cost) or len(path) == 0:
        return math.inf, int(exp), np.empty((0, 3), np.int64), -1, -1, bool(timed_out), \
            int(records)
    L, r = np.divmod(path, nyp * nxp)
    yy, xx = np.divmod(r, nxp)
    cells_out = np.stack([L, yy - 1, xx - 1], axis=1)
    si = int(np.flatnonzero(s_keys == path[0])[0])
    gi = int(np.flatnonzero(g_keys == path[-1])[0])
    return float(cost), int(exp), cells_out, si, gi, False, int(records)


_WARM = False


def warm_up() -> None:
    """Compile (or load from the numba cache) the kernels once per process."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    b = np.zeros((2, 3, 3), np.uint8)
    bits = build_bits(b, np.zeros((1, 3, 3), np.uint8), True)
    for three_d in (False, True):
        search(bits, 1.0, np.array([0.0, 1.0]), [((0, 0, 0), 0.0)],
               [((int(three_d), 2, 2), 0.0)], 2, three_d)
