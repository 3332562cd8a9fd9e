"""numba kernels of intent pieces (:mod:`.pieces`): segment distances, the conservative
conflict of two pieces, the departures at which a move's pieces meet reserved ones, the
F3548 intersection candidates of a whole set, and containment of points.

Two pieces *conflict* (the planning test) when their time spans overlap by a positive
duration, their buffered altitude ranges by more than :data:`Z_TOL` and their tracks come
closer than twice the reach ``R`` (each outline lies within ``R`` of its track). Pieces that
do not conflict have volumes that do not intersect at any precision, so their drones keep
``2 b_h`` horizontally or ``2 b_v`` vertically whenever both fly.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._sep_kernels import index_query

#: Buffered altitude ranges overlapping by this little (m) do not conflict: adjacent flight
#: levels are exactly ``2 b_v`` apart when ``V`` is their spacing.
Z_TOL = 1e-6

#: At most this many consecutive pieces of a move share one index query.
GROUP = 16


@njit(cache=True, inline="always")
def _pt_seg2(px, py, ax, ay, bx, by):
    vx = bx - ax
    vy = by - ay
    L2 = vx * vx + vy * vy
    s = 0.0
    if L2 > 0.0:
        s = ((px - ax) * vx + (py - ay) * vy) / L2
        s = min(max(s, 0.0), 1.0)
    dx = px - (ax + s * vx)
    dy = py - (ay + s * vy)
    return dx * dx + dy * dy


@njit(cache=True, inline="always")
def _orient(ax, ay, bx, by, cx, cy):
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def seg_dist2(ax, ay, bx, by, cx, cy, dx, dy):
    """Squared distance (m^2) between segments AB and CD in the plane."""
    d1 = _orient(ax, ay, bx, by, cx, cy)
    d2 = _orient(ax, ay, bx, by, dx, dy)
    d3 = _orient(cx, cy, dx, dy, ax, ay)
    d4 = _orient(cx, cy, dx, dy, bx, by)
    if ((d1 > 0.0 > d2) or (d1 < 0.0 < d2)) and ((d3 > 0.0 > d4) or (d3 < 0.0 < d4)):
        return 0.0
    return min(min(_pt_seg2(cx, cy, ax, ay, bx, by), _pt_seg2(dx, dy, ax, ay, bx, by)),
               min(_pt_seg2(ax, ay, cx, cy, dx, dy), _pt_seg2(bx, by, cx, cy, dx, dy)))


@njit(cache=True, inline="always")
def _zlo(z, bv):
    return max(0.0, z - bv)


@njit(cache=True, inline="always")
def _space_conflict(Q, k, S, j, reach2, bv):
    """Whether pieces Q[k] and S[j] overlap in space (altitude, then tracks within 2R)."""
    lo = max(_zlo(Q[k, 4], bv), _zlo(S[j, 4], bv))
    hi = min(Q[k, 5], S[j, 5]) + bv
    if hi - lo <= Z_TOL:
        return False
    return seg_dist2(Q[k, 0], Q[k, 1], Q[k, 2], Q[k, 3],
                     S[j, 0], S[j, 1], S[j, 2], S[j, 3]) < reach2


@njit(cache=True, inline="always")
def _box(Q, k, R, bv, t0, t1, lo, hi):
    lo[0] = min(Q[k, 0], Q[k, 2]) - R
    hi[0] = max(Q[k, 0], Q[k, 2]) + R
    lo[1] = min(Q[k, 1], Q[k, 3]) - R
    hi[1] = max(Q[k, 1], Q[k, 3]) + R
    lo[2] = _zlo(Q[k, 4], bv)
    hi[2] = Q[k, 5] + bv
    lo[3] = t0
    hi[3] = t1


@njit(cache=True)
def piece_boxes(Q, R, bv):
    """Space-time boxes ``(lo, hi)`` (m, 4) of pieces' volumes (x, y, z, t)."""
    n = Q.shape[0]
    lo = np.empty((n, 4))
    hi = np.empty((n, 4))
    for k in range(n):
        _box(Q, k, R, bv, Q[k, 6], Q[k, 7], lo[k], hi[k])
    return lo, hi


@njit(cache=True)
def _query(head, nxt, ent, lo, hi, cell, zcell, tcell, mask, stamp, run, buf):
    """Candidates of the box ``lo``/``hi`` into ``buf`` (grown when too small): ``(count,
    buf, next run id)``."""
    c = index_query(head, nxt, ent, lo, hi, cell, zcell, tcell, mask, stamp, run, buf)
    run += 1
    while c < 0:
        buf = np.empty(2 * (-c), np.int64)
        c = index_query(head, nxt, ent, lo, hi, cell, zcell, tcell, mask, stamp, run, buf)
        run += 1
    return c, buf, run


@njit(cache=True)
def first_conflict(Q, S, head, nxt, ent, cell, zcell, tcell, mask, stamp, run, R, bv, pad):
    """The first ``(k, j)`` with Q[k] conflicting with stored S[j] (time spans overlapping by
    more than ``-pad`` s), or (-1, -1); and the next free run id of ``stamp``."""
    buf = np.empty(1024, np.int64)
    lo = np.empty(4)
    hi = np.empty(4)
    reach2 = 4.0 * R * R
    for k in range(Q.shape[0]):
        _box(Q, k, R, bv, Q[k, 6] - pad, Q[k, 7] + pad, lo, hi)
        c, buf, run = _query(head, nxt, ent, lo, hi, cell, zcell, tcell, mask, stamp, run, buf)
        for q in range(c):
            j = buf[q]
            if S[j, 6] >= Q[k, 7] + pad or Q[k, 6] >= S[j, 7] + pad:
                continue
            if _space_conflict(Q, k, S, j, reach2, bv):
                return k, j, run
    return -1, -1, run


@njit(cache=True)
def _merge(out_lo, out_hi, m):
    res = np.empty((m, 2))
    if m == 0:
        return res
    order = np.argsort(out_lo[:m])
    k = 0
    res[0, 0] = out_lo[order[0]]
    res[0, 1] = out_hi[order[0]]
    for q in range(1, m):
        a = out_lo[order[q]]
        b = out_hi[order[q]]
        if a <= res[k, 1]:
            if b > res[k, 1]:
                res[k, 1] = b
        else:
            k += 1
            res[k, 0] = a
            res[k, 1] = b
    return res[: k + 1].copy()


@njit(cache=True)
def bad_departures(Q, tau_lo, tau_hi, S, head, nxt, ent, cell, zcell, tcell, mask, stamp,
                   run, R, bv, pad):
    """Departures ``tau`` in ``[tau_lo, tau_hi]`` at which a move's pieces ``Q`` (times
    relative to the departure) conflict with stored pieces: a piece pair that overlaps in
    space does for ``tau`` in ``(S.T0 - Q.T1, S.T1 - Q.T0)``. Sorted, merged closed
    intervals (n, 2), each grown by ``pad`` s; and the next free run id.

    Consecutive pieces within about a bucket of each other ask the index once, with the
    box around all of them: a stored piece conflicting with one of them lies in a bucket
    of that box, so the intervals are the ones a query per piece finds."""
    buf = np.empty(1024, np.int64)
    lo = np.empty(4)
    hi = np.empty(4)
    out_lo = np.empty(64)
    out_hi = np.empty(64)
    m = 0
    reach2 = 4.0 * R * R
    n = Q.shape[0]
    g0 = 0
    while g0 < n:
        _box(Q, g0, R, bv, tau_lo + Q[g0, 6] - pad, tau_hi + Q[g0, 7] + pad, lo, hi)
        g1 = g0 + 1
        while g1 < n and g1 - g0 < GROUP:
            x0 = min(lo[0], min(Q[g1, 0], Q[g1, 2]) - R)
            x1 = max(hi[0], max(Q[g1, 0], Q[g1, 2]) + R)
            y0 = min(lo[1], min(Q[g1, 1], Q[g1, 3]) - R)
            y1 = max(hi[1], max(Q[g1, 1], Q[g1, 3]) + R)
            if x1 - x0 > 2.0 * cell or y1 - y0 > 2.0 * cell:
                break
            lo[0] = x0
            hi[0] = x1
            lo[1] = y0
            hi[1] = y1
            lo[2] = min(lo[2], _zlo(Q[g1, 4], bv))
            hi[2] = max(hi[2], Q[g1, 5] + bv)
            lo[3] = min(lo[3], tau_lo + Q[g1, 6] - pad)
            hi[3] = max(hi[3], tau_hi + Q[g1, 7] + pad)
            g1 += 1
        c, buf, run = _query(head, nxt, ent, lo, hi, cell, zcell, tcell, mask, stamp, run, buf)
        for q in range(c):
            j = buf[q]
            for k in range(g0, g1):
                a = S[j, 6] - Q[k, 7] - pad
                b = S[j, 7] - Q[k, 6] + pad
                if b < tau_lo or a > tau_hi:
                    continue
                if not _space_conflict(Q, k, S, j, reach2, bv):
                    continue
                if m >= out_lo.shape[0]:
                    a2 = np.empty(2 * m)
                    b2 = np.empty(2 * m)
                    a2[:m] = out_lo[:m]
                    b2[:m] = out_hi[:m]
                    out_lo = a2
                    out_hi = b2
                out_lo[m] = a
                out_hi[m] = b
                m += 1
        g0 = g1
    return _merge(out_lo, out_hi, m), run


@njit(cache=True)
def intersection_candidates(S, owner, head, nxt, ent, cell, zcell, tcell, mask, R, bh, bv,
                            eps):
    """Piece pairs of different flights whose volumes may intersect at F3548's precision
    ``eps`` (m): time spans overlapping by a positive duration, buffered altitude ranges by
    at least ``eps``, tracks closer than ``2 R - eps``. Returns ``(i, j, sure)``: ``sure``
    when the tracks are closer than ``2 b_h - eps`` (the outlines, shrunk by ``eps / 2``,
    hold discs of radius ``b_h - eps / 2`` around the tracks, so they intersect); otherwise
    only an exact outline test can tell. A flight pair with a sure pair is not reported
    again (pieces sorted by owner)."""
    n = S.shape[0]
    n_own = 0
    for i in range(n):
        n_own = max(n_own, owner[i] + 1)
    seen = np.full(n_own, -1, np.int64)  # seen[f] == owner of i: the pair is known to meet
    stamp = np.full(n, -1, np.int64)
    buf = np.empty(1024, np.int64)
    lo = np.empty(4)
    hi = np.empty(4)
    cap = 1024
    ra = np.empty(cap, np.int64)
    rb = np.empty(cap, np.int64)
    rs = np.empty(cap, np.bool_)
    m = 0
    far2 = (2.0 * R - eps) ** 2
    near2 = max(2.0 * bh - eps, 0.0) ** 2
    run = 0
    for i in range(n):
        _box(S, i, R, bv, S[i, 6], S[i, 7], lo, hi)
        c, buf, run = _query(head, nxt, ent, lo, hi, cell, zcell, tcell, mask, stamp, run, buf)
        fi = owner[i]
        for q in range(c):
            j = buf[q]
            fj = owner[j]
            if fj <= fi or seen[fj] == fi:
                continue
            if not (S[i, 6] < S[j, 7] and S[j, 6] < S[i, 7]):
                continue
            zl = max(_zlo(S[i, 4], bv), _zlo(S[j, 4], bv))
            zh = min(S[i, 5], S[j, 5]) + bv
            if zh - zl < eps:
                continue
            d2 = seg_dist2(S[i, 0], S[i, 1], S[i, 2], S[i, 3], S[j, 0], S[j, 1], S[j, 2],
                           S[j, 3])
            if d2 >= far2:
                continue
            sure = d2 < near2
            if sure:
                seen[fj] = fi
            if m >= cap:
                cap *= 2
                ra2 = np.empty(cap, np.int64)
                rb2 = np.empty(cap, np.int64)
                rs2 = np.empty(cap, np.bool_)
                ra2[:m] = ra[:m]
                rb2[:m] = rb[:m]
                rs2[:m] = rs[:m]
                ra, rb, rs = ra2, rb2, rs2
            ra[m] = i
            rb[m] = j
            rs[m] = sure
            m += 1
    return ra[:m], rb[:m], rs[:m]


@njit(cache=True)
def containment(t, p, S, bh, R, bv, tol):
    """Whether each point ``p[k]`` (m) at ``t[k]`` (s) is in a volume of the pieces ``S``
    (one flight's, sorted by start time) whose span holds ``t[k]``: 1 surely (within
    ``b_h + tol`` of the track and the altitude range), 0 surely not (beyond ``R + tol``
    of every such track), 2 when only the outline can tell (int8 (n,); ``tol`` m forgives
    round-off)."""
    n = t.shape[0]
    out = np.zeros(n, np.int8)
    m = S.shape[0]
    if m == 0:
        return out
    starts = S[:, 6].copy()
    in2 = (bh + tol) ** 2
    out2 = (R + tol) ** 2
    for k in range(n):
        # the last piece starting at or before t, and the ones before it while their spans
        # still hold t (the pieces of one flight follow each other in time)
        hi = np.searchsorted(starts, t[k] + 1e-9, side="right") - 1
        best = 0
        j = hi
        while j >= 0 and best != 1:
            if S[j, 7] < t[k] - 1e-9:  # ended before t, and so did every earlier one
                break
            if _zlo(S[j, 4], bv) - tol <= p[k, 2] <= S[j, 5] + bv + tol:
                d2 = _pt_seg2(p[k, 0], p[k, 1], S[j, 0], S[j, 1], S[j, 2], S[j, 3])
                if d2 <= in2:
                    best = 1
                elif d2 <= out2:
                    best = 2
            j -= 1
        out[k] = best
    return out
