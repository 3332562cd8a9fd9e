"""Compiled A* core on flat grid arrays (numba): binary heap, no Python per node.

Nodes are flat indices into a grid padded by one restricted cell on every side (no bounds
checks per move). A workspace (g, parent, stamp) is reused across queries: ``stamp[n] ==
2*q`` means node n was reached in query q, ``2*q + 1`` that it is closed, ``BLOCKED_MARK``
that it is restricted (marked once per lattice), anything else untouched, so no array is
cleared per query and one read tells "skip" for closed and restricted neighbours alike.

Several start nodes (each with its leg cost) and several goal nodes (each with the cost of
its leg to the goal point) are searched at once: the starts are pushed with their costs, and
closing a goal node pushes a virtual entry ``g + leg``; the search ends when that entry is
the cheapest in the open list, which is optimal for an admissible heuristic. The heuristic
is computed towards one target cell and shifted by a constant ``h_add = min_j (c_j -
H(g_j, target))`` (``H`` the heuristic's metric), which keeps it admissible for every goal by
the triangle inequality (and tightens it by the landing leg for ground goals).

The heap holds (f, node) pairs interleaved in one float64 array (a sift reads one cache line
per level; faster than (f, h, node) rows or separate key and node arrays, see the
benchmarks); ties go to whichever entry the heap order reaches first. The common case (no
level-change check, corner cutting allowed) runs a neighbour loop of its own with the
octile heuristic inlined, and arrays are indexed with unsigned integers (numba then emits
no negative-index wrap-around).
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np
from numba import njit

HEUR_EUCLIDEAN, HEUR_MANHATTAN, HEUR_OCTILE, HEUR_ZERO = 0, 1, 2, 3
BLOCKED_MARK = 2**31 - 1  # stamp of a restricted cell: compares as "closed" in every query
HEURISTICS = {"euclidean": HEUR_EUCLIDEAN, "manhattan": HEUR_MANHATTAN, "octile": HEUR_OCTILE,
              "dijkstra": HEUR_ZERO}


@njit(cache=True, inline="always")
def _heur(kind: int, ax: int, ay: int, az_m: float, az_cells: int, res: float,
          dzmin: float, c_diag: float, c_hv: float, c_3: float) -> float:
    """Heuristic from cell offsets; ``c_diag = res*sqrt(2)``, ``c_hv = sqrt(res^2 +
    dzmin^2)``, ``c_3 = sqrt(2 res^2 + dzmin^2)`` are the move lengths, precomputed."""
    if kind == 0:
        dx = ax * res
        dy = ay * res
        return math.sqrt(dx * dx + dy * dy + az_m * az_m)
    if kind == 1:
        return (ax + ay) * res + az_m
    if kind == 2:
        lo = ay if ay < ax else ax
        hi = ax if ay < ax else ay
        if az_cells == 0:
            return (hi - lo) * res + lo * c_diag
        # Exact obstacle-free lattice cost: the cost of a move is submodular in the set of
        # axes it uses, so the nested chain (all three axes for the smallest count, then
        # the two largest, then the largest alone) is the optimal decomposition. Vertical
        # steps use the smallest level spacing, which keeps it admissible for uneven levels.
        c = az_cells
        if c <= lo:  # vertical is the smallest count
            return c * c_3 + (lo - c) * c_diag + (hi - lo) * res
        if c <= hi:  # vertical in the middle
            return lo * c_3 + (c - lo) * c_hv + (hi - c) * res
        return lo * c_3 + (hi - lo) * c_hv + (c - hi) * dzmin
    return 0.0


@njit(cache=True, inline="always")
def _heap_push(heap: np.ndarray, size: int, f: float, n: int) -> None:
    """Binary min-heap on f, entries interleaved ``heap[2i] = f``, ``heap[2i+1] = node``
    (a float: exact below 2^53), so a sift touches one cache line per level."""
    i = size
    while i > 0:
        p = (i - 1) >> 1
        fp = heap[2 * p]
        if fp <= f:
            break
        heap[2 * i] = fp
        heap[2 * i + 1] = heap[2 * p + 1]
        i = p
    heap[2 * i] = f
    heap[2 * i + 1] = n


@njit(cache=True, inline="always")
def _heap_pop(heap: np.ndarray, size: int) -> int:
    top = int(heap[1])
    size -= 1
    f = heap[2 * size]
    nf = heap[2 * size + 1]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        fc = heap[2 * c]
        if c + 1 < size:
            f2 = heap[2 * c + 2]
            if f2 < fc:
                c += 1
                fc = f2
        if f <= fc:
            break
        heap[2 * i] = fc
        heap[2 * i + 1] = heap[2 * c + 1]
        i = c
    heap[2 * i] = f
    heap[2 * i + 1] = nf
    return top


@njit(cache=True, inline="always")
def _grow(heap: np.ndarray, size: int) -> np.ndarray:
    """The heap with room for twice as many entries (the first ``size`` kept)."""
    out = np.empty(heap.shape[0] * 2, np.float64)
    out[:2 * size] = heap[:2 * size]
    return out


@njit(cache=True)
def move_table(nyp: int, nxp: int, three_d: bool, res: float):
    """The 8 or 26 moves on a padded grid: offsets, flat deltas and, for the no-corner-cutting
    rule, the flat deltas of the side cells spanned by each move's axes."""
    nz = 3 if three_d else 1
    n = nz * 9 - 1
    off = np.empty((n, 3), np.int64)
    delta = np.empty(n, np.int64)
    hstep = np.empty(n, np.float64)  # horizontal part of the step length (m)
    sides = np.zeros((n, 7), np.int64)
    nsides = np.zeros(n, np.int64)
    k = 0
    for dz in range(-1, 2):
        if not three_d and dz != 0:
            continue
        for dy in range(-1, 2):
            for dx in range(-1, 2):
                if dx == 0 and dy == 0 and dz == 0:
                    continue
                off[k, 0] = dz
                off[k, 1] = dy
                off[k, 2] = dx
                delta[k] = (dz * nyp + dy) * nxp + dx
                hstep[k] = res * math.sqrt(dx * dx + dy * dy)
                c = 0
                for sz in range(2):
                    for sy in range(2):
                        for sx in range(2):
                            if (sz and dz == 0) or (sy and dy == 0) or (sx and dx == 0):
                                continue
                            if sz + sy + sx == 0:
                                continue
                            if sz == (dz != 0) and sy == (dy != 0) and sx == (dx != 0):
                                continue  # the target cell itself
                            sides[k, c] = (sz * dz * nyp + sy * dy) * nxp + sx * dx
                            c += 1
                nsides[k] = c
                k += 1
    return off, delta, hstep, sides, nsides


@njit(cache=True)
def _now() -> float:
    with numba.objmode(t="float64"):
        t = time.perf_counter()
    return t


@njit(cache=True)
def min_level_step(levels: np.ndarray) -> float:
    """The smallest spacing (m) of the padded ``levels`` (1.0 for a single level)."""
    dzmin = np.inf
    for i in range(1, levels.shape[0] - 2):
        d = levels[i + 1] - levels[i]
        if d < dzmin:
            dzmin = d
    return dzmin if dzmin < np.inf else 1.0


@njit(cache=True)
def heuristic_between(kind: int, a: int, b: int, nyp: int, nxp: int, res: float,
                      levels: np.ndarray) -> float:
    """The heuristic's metric between padded nodes ``a`` and ``b`` (what the kernel uses)."""
    nxy = nyp * nxp
    La, Lb = a // nxy, b // nxy
    ya, yb = (a % nxy) // nxp, (b % nxy) // nxp
    xa, xb = a % nxp, b % nxp
    dzmin = min_level_step(levels)
    return _heur(kind, abs(xa - xb), abs(ya - yb), abs(levels[La] - levels[Lb]), abs(La - Lb),
                 res, dzmin, res * math.sqrt(2.0), math.sqrt(res * res + dzmin * dzmin),
                 math.sqrt(2.0 * res * res + dzmin * dzmin))


@njit(cache=True, error_model="numpy")
def astar_search(stamp: np.ndarray, blocked: np.ndarray, between: np.ndarray, nlp: int,
                 nyp: int, nxp: int, res: float, levels: np.ndarray, starts: np.ndarray,
                 start_g: np.ndarray, goals: np.ndarray, goal_c: np.ndarray, target: int,
                 h_add: float, goal_box: np.ndarray, heuristic: int, weight: float,
                 corner_cut: bool, three_d: bool, g: np.ndarray, parent: np.ndarray,
                 query: int, heap: np.ndarray, deadline: float, check_every: int):
    """A* from any of ``starts`` (initial costs ``start_g``) to any of ``goals`` (leg costs
    ``goal_c``; ``goals`` sorted), flat padded indices (see the module docstring).

    ``stamp`` carries BLOCKED_MARK on restricted nodes (``blocked`` too; it is read only for
    the no-corner-cutting rule). For a level change between L and L+1 the columns of both
    endpoints at level L must have ``between == 0``; an empty ``between`` disables that
    check. ``levels`` holds the padded levels' altitudes (pads repeat the edge values);
    ``goal_box`` = (L0, L1, y0, y1, x0, x1) bounds the goal nodes (a cheap pre-test).

    Returns ``(cost, expansions, goal_node, heap, timed_out)``: the best total cost (legs
    included; ``inf`` when no goal is reachable or the clock passed ``deadline``, a
    ``time.perf_counter()`` value read every ``check_every`` expansions), the goal node it
    ends at (read the path back from ``parent``, -1 ends it), the (maybe grown) heap.
    """
    open_mark = 2 * query
    closed_mark = open_mark + 1
    use_between = between.size > 0
    fast = corner_cut and not use_between
    octile = heuristic == HEUR_OCTILE
    nxy = nyp * nxp
    dzmin = min_level_step(levels)
    off, delta, hstep, sides, nsides = move_table(nyp, nxp, three_d, res)
    nmoves = delta.shape[0]
    dl = off[:, 0].copy()
    dyy = off[:, 1].copy()
    dxx = off[:, 2].copy()
    # step length of every move from every level (levels may be unevenly spaced)
    steps = np.empty(nlp * nmoves, np.float64)
    for L in range(nlp):
        for k in range(nmoves):
            L2 = min(max(L + dl[k], 0), nlp - 1)
            vz = levels[L2] - levels[L]
            steps[L * nmoves + k] = math.sqrt(hstep[k] * hstep[k] + vz * vz)
    gL = target // nxy
    gy = (target % nxy) // nxp
    gx = target % nxp
    gz = levels[gL]
    c_diag = res * math.sqrt(2.0)
    c_hv = math.sqrt(res * res + dzmin * dzmin)
    c_3 = math.sqrt(2.0 * res * res + dzmin * dzmin)
    bL0, bL1, by0, by1, bx0, bx1 = (goal_box[0], goal_box[1], goal_box[2], goal_box[3],
                                    goal_box[4], goal_box[5])
    ngoals = goals.shape[0]
    cap = heap.shape[0] // 2
    size = 0
    for i in range(starts.shape[0]):
        s = starts[i]
        if stamp[s] == open_mark and g[s] <= start_g[i]:
            continue
        g[s] = start_g[i]
        parent[s] = -1
        stamp[s] = open_mark
        sL = s // nxy
        sy = (s % nxy) // nxp
        sx = s % nxp
        h0 = _heur(heuristic, abs(sx - gx), abs(sy - gy), abs(levels[sL] - gz), abs(sL - gL),
                   res, dzmin, c_diag, c_hv, c_3) + h_add
        if h0 < 0.0:
            h0 = 0.0
        if size >= cap:
            heap = _grow(heap, size)
            cap *= 2
        _heap_push(heap, size, g[s] + weight * h0, s)
        size += 1
    best = np.inf
    best_goal = -1
    expansions = 0
    while size > 0:
        n = _heap_pop(heap, size)
        size -= 1
        if n < 0:  # the virtual goal entry: nothing left in the open list is cheaper
            return best, expansions, best_goal, heap, False
        if stamp[n] != open_mark:
            continue  # a stale heap entry of a node closed earlier
        stamp[n] = closed_mark
        expansions += 1
        if expansions % check_every == 0 and _now() > deadline:
            return np.inf, expansions, -1, heap, True
        L = n // nxy
        r = n - L * nxy
        y = r // nxp
        x = r - y * nxp
        gn = g[n]
        if bL0 <= L <= bL1 and by0 <= y <= by1 and bx0 <= x <= bx1:
            j = np.searchsorted(goals, n)
            if j < ngoals and goals[j] == n:
                total = gn + goal_c[j]
                if total < best:
                    best = total
                    best_goal = n
                    if size >= cap:
                        heap = _grow(heap, size)
                        cap *= 2
                    _heap_push(heap, size, total, -1)
                    size += 1
        base = L * nmoves
        if fast:
            # the common case: no level-change check, corner cutting allowed
            for k in range(nmoves):
                m = n + delta[k]
                um = np.uint64(m)
                sm = stamp[um]
                if sm >= closed_mark:
                    continue  # closed in this query, or restricted
                g2 = gn + steps[np.uint64(base + k)]
                if sm == open_mark and g2 >= g[um]:
                    continue
                g[um] = g2
                parent[um] = n
                stamp[um] = open_mark
                L2 = L + dl[k]
                ax = abs(x + dxx[k] - gx)
                ay = abs(y + dyy[k] - gy)
                if octile:
                    c = abs(L2 - gL)
                    lo = ay if ay < ax else ax
                    hi = ax if ay < ax else ay
                    if c == 0:
                        h = (hi - lo) * res + lo * c_diag
                    elif c <= lo:
                        h = c * c_3 + (lo - c) * c_diag + (hi - lo) * res
                    elif c <= hi:
                        h = lo * c_3 + (c - lo) * c_hv + (hi - c) * res
                    else:
                        h = lo * c_3 + (hi - lo) * c_hv + (c - hi) * dzmin
                else:
                    h = _heur(heuristic, ax, ay, abs(levels[L2] - gz), abs(L2 - gL), res,
                              dzmin, c_diag, c_hv, c_3)
                h += h_add
                if h < 0.0:
                    h = 0.0
                if size >= cap:
                    heap = _grow(heap, size)
                    cap *= 2
                _heap_push(heap, size, g2 + weight * h, m)
                size += 1
            continue
        for k in range(nmoves):
            m = n + delta[k]
            sm = stamp[m]
            if sm >= closed_mark:
                continue  # closed in this query, or restricted
            dz = dl[k]
            if dz != 0 and use_between:
                if dz > 0:
                    if between[n] != 0 or between[m - nxy] != 0:
                        continue
                elif between[n - nxy] != 0 or between[m] != 0:
                    continue
            if not corner_cut:
                ok = True
                for jj in range(nsides[k]):
                    if blocked[n + sides[k, jj]] != 0:
                        ok = False
                        break
                if not ok:
                    continue
            g2 = gn + steps[base + k]
            if sm == open_mark and g2 >= g[m]:
                continue
            g[m] = g2
            parent[m] = n
            stamp[m] = open_mark
            L2 = L + dz
            h = _heur(heuristic, abs(x + dxx[k] - gx), abs(y + dyy[k] - gy),
                      abs(levels[L2] - gz), abs(L2 - gL), res, dzmin, c_diag, c_hv, c_3) + h_add
            if h < 0.0:
                h = 0.0
            if size >= cap:
                heap = _grow(heap, size)
                cap *= 2
            _heap_push(heap, size, g2 + weight * h, m)
            size += 1
    return best, expansions, best_goal, heap, False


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
    """Reusable search arrays (g, parent, stamp, heap) for grids of one padded size.

    The stamp array also marks the restricted cells of the last padded restriction array
    searched (by identity), so a query on the same lattice marks nothing again."""

    def __init__(self, shape: tuple[int, int, int]) -> None:
        nl, ny, nx = shape
        self.shape = shape
        self.padded = (nl + 2, ny + 2, nx + 2)
        n = (nl + 2) * (ny + 2) * (nx + 2)
        if n >= 2**31 - 1:
            from ..errors import ResourceError

            raise ResourceError(f"a {nl}x{ny}x{nx} grid has more than 2^31 cells")
        from ..geometry.grid import check_allocation

        # g, parent and stamp per padded node, and the padded restrictions it searches
        check_allocation(n * 18.0, f"the plain A* (search=plain) on a {nl}x{ny}x{nx} grid",
                         hint="use the jump-point search (search=jps), a coarser "
                         "--resolution or smaller bounds")
        self.g = np.empty(n, np.float64)
        self.parent = np.empty(n, np.int32)
        self.stamp = np.zeros(n, np.int32)  # see astar_search; BLOCKED_MARK = restricted
        self.query = 0
        self.last_search_ms = 0.0
        self.heap = np.empty(2 << 12, np.float64)  # interleaved (f, node) pairs
        self._marked: np.ndarray | None = None  # the padded blocked array stamped last

    def ready(self, blocked_p: np.ndarray) -> None:
        """Mark the restricted cells of ``blocked_p`` (a padded flat restriction array) in
        the stamps, once per array; the first time, touch every page of the workspace too
        (the operating system maps them on first write)."""
        if self._marked is blocked_p:
            return
        if self._marked is None:
            self.g.fill(math.inf)
            self.parent.fill(-1)
        self.stamp[:] = 0
        self.stamp[blocked_p != 0] = BLOCKED_MARK
        self.query = 0
        self._marked = blocked_p

    def to_padded(self, L: int, iy: int, ix: int) -> int:
        _, nyp, nxp = self.padded
        return ((L + 1) * nyp + iy + 1) * nxp + ix + 1

    def search(self, blocked_p: np.ndarray, between_p: np.ndarray, res: float,
               levels: np.ndarray, starts: list[tuple[tuple[int, int, int], float]],
               goals: list[tuple[tuple[int, int, int], float]], heuristic: int,
               weight: float, corner_cut: bool, three_d: bool, deadline: float = math.inf,
               check_every: int = 4096) -> tuple[float, int, np.ndarray, int, int, bool]:
        """One query from ``starts`` to ``goals`` (``((L, iy, ix), leg cost m)`` each) on
        padded flat restriction arrays (``between_p`` empty: no level-change check).

        Returns ``(cost_m, expansions, path, start_index, goal_index, timed_out)``: the total
        cost (legs included), the path as an ``(N, 3)`` array of unpadded cells (empty if
        none) and which start and goal it joins. ``last_search_ms`` is the search alone.
        """
        self.ready(blocked_p)
        self.query += 1
        if 2 * self.query + 1 >= BLOCKED_MARK:
            self.stamp[self.stamp != BLOCKED_MARK] = 0
            self.query = 1
        lv = np.asarray(levels, np.float64)
        lvp = np.concatenate([lv[:1], lv, lv[-1:]])
        nlp, nyp, nxp = self.padded
        s_nodes = np.array([self.to_padded(*c) for c, _ in starts], np.int64)
        s_cost = np.array([c for _, c in starts], np.float64)
        g_nodes = np.array([self.to_padded(*c) for c, _ in goals], np.int64)
        g_cost = np.array([c for _, c in goals], np.float64)
        order = np.argsort(g_nodes, kind="stable")
        g_sorted, c_sorted = g_nodes[order], g_cost[order]
        # the target cell: the goal nodes' cell nearest their mean (they sit around the goal)
        cells = np.array([c for c, _ in goals], np.int64)
        centre = cells.mean(axis=0)
        t_cell = cells[int(np.argmin(((cells - centre) ** 2).sum(axis=1)))]
        target = self.to_padded(*(int(v) for v in t_cell))
        h_add = min(float(c) - float(heuristic_between(heuristic, int(n), target, nyp, nxp,
                                                           res, lvp))
                    for n, c in zip(g_nodes, g_cost, strict=True))
        box = np.array([cells[:, 0].min() + 1, cells[:, 0].max() + 1, cells[:, 1].min() + 1,
                        cells[:, 1].max() + 1, cells[:, 2].min() + 1, cells[:, 2].max() + 1],
                       np.int64)
        t0 = time.perf_counter()
        cost, exp, goal, self.heap, timed_out = astar_search(
            self.stamp, blocked_p, between_p, nlp, nyp, nxp, res, lvp, s_nodes, s_cost,
            g_sorted, c_sorted, target, h_add, box, heuristic, weight, corner_cut, three_d,
            self.g, self.parent, self.query, self.heap, float(min(deadline, 1e300)),
            int(check_every))
        self.last_search_ms = (time.perf_counter() - t0) * 1e3
        if not math.isfinite(cost) or goal < 0:
            return math.inf, int(exp), np.empty((0, 3), np.int64), -1, -1, bool(timed_out)
        flat = trace_path(self.parent, goal)
        L, r = np.divmod(flat, nyp * nxp)
        iy, ix = np.divmod(r, nxp)
        path = np.stack([L - 1, iy - 1, ix - 1], axis=1)
        si = int(np.flatnonzero(s_nodes == flat[0])[0])
        gi = int(np.flatnonzero(g_nodes == goal)[0])
        return float(cost), int(exp), path, si, gi, False


_WARM = False


def warm_up() -> None:
    """Compile (or load from the numba cache) the kernels on a tiny grid, once per process."""
    global _WARM
    if _WARM:
        return
    _WARM = True
    from ..geometry.freespace.lattice import pad_flat

    ws = Workspace((2, 2, 2))
    blocked = pad_flat(np.zeros((2, 2, 2), np.uint8))
    levels = np.array([0.0, 1.0])
    for three_d in (False, True):
        for between in (np.zeros(0, np.uint8), pad_flat(np.zeros((2, 2, 2), np.uint8))):
            ws.search(blocked, between, 1.0, levels, [((0, 0, 0), 0.0)],
                      [((int(three_d), 1, 1), 0.0)], 0, 1.0, True, three_d)
