"""numba kernels of the separation geometry on piecewise-linear 4D trajectories.

A *piece* is a straight constant-velocity move: position ``p0`` at ``t0`` to ``p1`` at
``t1`` (``t1 >= t0``). Two airborne drones lose separation when, at one instant, their
horizontal distance is < H and their vertical distance is < V. Over the common time of two
pieces the offset ``d(s) = d0 + r s`` is linear, so ``|d_h|^2 < H^2`` holds on an open
interval (roots of a quadratic) and ``|d_z| < V`` on another (a linear function): the pair is
in loss of separation exactly where both intervals and the closed common time meet.

The space-time index hashes axis-aligned boxes of (x, y, z, t) into buckets of a fixed-size
table; a query collects every piece registered in a bucket its (inflated) box touches.
Collisions only add candidates, which the exact test then rejects.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Separation tolerance (m): drones closer than H - TOL horizontally and V - TOL vertically
#: lose separation. It absorbs the round-off of rows placed exactly H or V apart (adjacent
#: flight levels are exactly V apart) and is 1e-7 of a 10 m separation.
TOL_M = 1e-6


@njit(cache=True, inline="always")
def _offset(a0, a1, ta0, ta1, b0, b1, tb0, tb1, o0):
    """(d0 (3,), r (3,)): offset of A from B at time o0, and its rate (m/s)."""
    d0 = np.empty(3)
    r = np.empty(3)
    da = ta1 - ta0
    db = tb1 - tb0
    for k in range(3):
        va = (a1[k] - a0[k]) / da if da > 0 else 0.0
        vb = (b1[k] - b0[k]) / db if db > 0 else 0.0
        d0[k] = (a0[k] + va * (o0 - ta0)) - (b0[k] + vb * (o0 - tb0))
        r[k] = va - vb
    return d0, r


@njit(cache=True)
def los_interval(a0, a1, ta0, ta1, b0, b1, tb0, tb1, H, V):
    """Loss of separation between pieces A and B: ``(hit, t_lo, t_hi)``, the closure of the
    times when |dh| < H and |dz| < V (both strict), within their common time."""
    o0 = max(ta0, tb0)
    o1 = min(ta1, tb1)
    if o0 > o1:
        return False, 0.0, 0.0
    d0, r = _offset(a0, a1, ta0, ta1, b0, b1, tb0, tb1, o0)
    T = o1 - o0
    # horizontal: alpha s^2 + beta s + gamma < 0
    alpha = r[0] * r[0] + r[1] * r[1]
    beta = 2.0 * (d0[0] * r[0] + d0[1] * r[1])
    gamma = d0[0] * d0[0] + d0[1] * d0[1] - H * H
    if alpha <= 1e-24:
        if gamma < 0.0:
            h_lo = -math.inf
            h_hi = math.inf
        else:
            return False, 0.0, 0.0
    else:
        disc = beta * beta - 4.0 * alpha * gamma
        if disc <= 0.0:
            return False, 0.0, 0.0
        sq = math.sqrt(disc)
        q = -0.5 * (beta + sq) if beta >= 0 else -0.5 * (beta - sq)
        x1 = q / alpha
        x2 = gamma / q if q != 0.0 else -x1
        h_lo = min(x1, x2)
        h_hi = max(x1, x2)
    # vertical: |d0z + rz s| < V
    if abs(r[2]) <= 1e-12:
        if abs(d0[2]) < V:
            z_lo = -math.inf
            z_hi = math.inf
        else:
            return False, 0.0, 0.0
    else:
        za = (-V - d0[2]) / r[2]
        zb = (V - d0[2]) / r[2]
        z_lo = min(za, zb)
        z_hi = max(za, zb)
    lo = max(h_lo, z_lo)
    hi = min(h_hi, z_hi)
    # open (lo, hi) meets closed [0, T]
    if not (lo < hi and lo < T and hi > 0.0):
        return False, 0.0, 0.0
    return True, o0 + max(lo, 0.0), o0 + min(hi, T)


@njit(cache=True)
def min_hsep(a0, a1, ta0, ta1, b0, b1, tb0, tb1, V):
    """Smallest horizontal distance (m) of A and B at instants when |dz| <= V within their
    common time (``inf`` if there is none)."""
    o0 = max(ta0, tb0)
    o1 = min(ta1, tb1)
    if o0 > o1:
        return math.inf
    d0, r = _offset(a0, a1, ta0, ta1, b0, b1, tb0, tb1, o0)
    T = o1 - o0
    s_a = 0.0
    s_b = T
    if abs(r[2]) <= 1e-12:
        if abs(d0[2]) > V:
            return math.inf
    else:
        za = (-V - d0[2]) / r[2]
        zb = (V - d0[2]) / r[2]
        s_a = max(s_a, min(za, zb))
        s_b = min(s_b, max(za, zb))
        if s_a > s_b:
            return math.inf
    alpha = r[0] * r[0] + r[1] * r[1]
    s = s_a
    if alpha > 1e-24:
        s = -(d0[0] * r[0] + d0[1] * r[1]) / alpha
        s = min(max(s, s_a), s_b)
    x = d0[0] + r[0] * s
    y = d0[1] + r[1] * s
    return math.sqrt(x * x + y * y)


# ----------------------------------------------------------------------------- hashing index
@njit(cache=True, inline="always")
def _bucket(ix, iy, iz, it, mask):
    h = (ix * 73856093) ^ (iy * 19349663) ^ (iz * 83492791) ^ (it * 2654435761)
    return h & mask


@njit(cache=True)
def index_insert(head, nxt, ent_piece, n_ent, lo, hi, cell, zcell, tcell, pieces, mask):
    """Register pieces (ids ``pieces``) with boxes ``lo``/``hi`` (n, 4: x, y, z, t) in every
    bucket they touch. Returns ``(entries used, boxes done)``; fewer boxes than given means
    the entry arrays are full (the caller grows them and passes the rest)."""
    cap = nxt.shape[0]
    n = n_ent
    for k in range(pieces.shape[0]):
        i0 = int(math.floor(lo[k, 0] / cell))
        i1 = int(math.floor(hi[k, 0] / cell))
        j0 = int(math.floor(lo[k, 1] / cell))
        j1 = int(math.floor(hi[k, 1] / cell))
        z0 = int(math.floor(lo[k, 2] / zcell))
        z1 = int(math.floor(hi[k, 2] / zcell))
        t0 = int(math.floor(lo[k, 3] / tcell))
        t1 = int(math.floor(hi[k, 3] / tcell))
        need = (i1 - i0 + 1) * (j1 - j0 + 1) * (z1 - z0 + 1) * (t1 - t0 + 1)
        if n + need > cap:
            return n, k
        for it in range(t0, t1 + 1):
            for iz in range(z0, z1 + 1):
                for iy in range(j0, j1 + 1):
                    for ix in range(i0, i1 + 1):
                        b = _bucket(ix, iy, iz, it, mask)
                        ent_piece[n] = pieces[k]
                        nxt[n] = head[b]
                        head[b] = n
                        n += 1
    return n, pieces.shape[0]


@njit(cache=True)
def index_query(head, nxt, ent_piece, lo, hi, cell, zcell, tcell, mask, stamp, run, out):
    """Ids of the pieces registered in any bucket the box ``lo``/``hi`` (4,) touches,
    each once (``stamp`` marks them with ``run``). Returns the count written to ``out``,
    or -(needed) when ``out`` is too small."""
    i0 = int(math.floor(lo[0] / cell))
    i1 = int(math.floor(hi[0] / cell))
    j0 = int(math.floor(lo[1] / cell))
    j1 = int(math.floor(hi[1] / cell))
    z0 = int(math.floor(lo[2] / zcell))
    z1 = int(math.floor(hi[2] / zcell))
    t0 = int(math.floor(lo[3] / tcell))
    t1 = int(math.floor(hi[3] / tcell))
    n = 0
    over = False
    for it in range(t0, t1 + 1):
        for iz in range(z0, z1 + 1):
            for iy in range(j0, j1 + 1):
                for ix in range(i0, i1 + 1):
                    e = head[_bucket(ix, iy, iz, it, mask)]
                    while e >= 0:
                        p = ent_piece[e]
                        if stamp[p] != run:
                            stamp[p] = run
                            if n < out.shape[0]:
                                out[n] = p
                            else:
                                over = True
                            n += 1
                        e = nxt[e]
    return -n if over else n


@njit(cache=True)
def detect_pairs(P0, P1, T0, T1, flight, lo, hi, head, nxt, ent_piece, cell, zcell, tcell,
                 mask, H, V, Vmin):
    """Every loss of separation between pieces of different flights, exactly.

    Returns ``(a, b, t_lo, t_hi)`` arrays for piece pairs in LoS (a's flight < b's flight)
    and, as a last element, the smallest horizontal distance seen at instants when the
    vertical distance is <= ``Vmin`` among all candidate pairs (``inf`` if none).
    """
    n = P0.shape[0]
    stamp = np.full(n, -1, np.int64)
    buf = np.empty(1024, np.int64)
    cap = 1024
    ra = np.empty(cap, np.int64)
    rb = np.empty(cap, np.int64)
    rlo = np.empty(cap)
    rhi = np.empty(cap)
    m = 0
    best = math.inf
    for i in range(n):
        c = index_query(head, nxt, ent_piece, lo[i], hi[i], cell, zcell, tcell, mask, stamp,
                        i, buf)
        while c < 0:
            buf = np.empty(2 * (-c), np.int64)
            c = index_query(head, nxt, ent_piece, lo[i], hi[i], cell, zcell, tcell, mask,
                            stamp, i + n, buf)
            # a fresh run id so the second pass sees every piece again
        for q in range(c):
            j = buf[q]
            if flight[j] <= flight[i]:
                continue
            d = min_hsep(P0[i], P1[i], T0[i], T1[i], P0[j], P1[j], T0[j], T1[j], Vmin)
            if d < best:
                best = d
            hit, tl, th = los_interval(P0[i], P1[i], T0[i], T1[i], P0[j], P1[j], T0[j],
                                       T1[j], H, V)
            if hit:
                if m >= cap:
                    cap *= 2
                    ra2 = np.empty(cap, np.int64)
                    rb2 = np.empty(cap, np.int64)
                    rlo2 = np.empty(cap)
                    rhi2 = np.empty(cap)
                    ra2[:m] = ra[:m]
                    rb2[:m] = rb[:m]
                    rlo2[:m] = rlo[:m]
                    rhi2[:m] = rhi[:m]
                    ra, rb, rlo, rhi = ra2, rb2, rlo2, rhi2
                ra[m] = i
                rb[m] = j
                rlo[m] = tl
                rhi[m] = th
                m += 1
    return ra[:m], rb[:m], rlo[:m], rhi[:m], best
