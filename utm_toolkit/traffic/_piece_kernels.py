"""numba kernel that cuts a trajectory's rows into intent pieces (:func:`.pieces.row_pieces`).

Rows are split into runs where the direction changes (or the drone starts or stops moving);
each run is cut at every ``ch`` metres of horizontal travel, every ``cv`` metres of vertical
travel and every ``cs`` seconds, and at its ends; cuts closer than a microsecond to the one
before are dropped (the run's end stays).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _crossings(C, t, a, b, step, out, m):
    """Append to ``out`` (from ``m``) the instants at which the non-decreasing ``C`` (values
    at rows ``a..b`` of ``t``) first reaches each multiple of ``step`` above ``C[0]``."""
    n = int(math.floor((C[-1] - C[0]) / step + 1e-12))
    L = C.shape[0]
    for q in range(1, n + 1):
        target = C[0] + step * q
        k = np.searchsorted(C, target)  # side left
        k = min(max(k, 1), L - 1)
        c0 = C[k - 1]
        c1 = C[k]
        f = (target - c0) / (c1 - c0) if c1 > c0 else 1.0
        out[m] = t[a + k - 1] + f * (t[a + k] - t[a + k - 1])
        m += 1
    return m


@njit(cache=True)
def _run(t, p, a, b, ch, cv, cs, res, r):
    """Write the pieces of the run of rows ``a..b`` into ``res`` from row ``r``; the next
    free row."""
    L = b - a + 1
    H = np.zeros(L)
    Z = np.zeros(L)
    for i in range(1, L):
        dx = p[a + i, 0] - p[a + i - 1, 0]
        dy = p[a + i, 1] - p[a + i - 1, 1]
        H[i] = H[i - 1] + math.hypot(dx, dy)
        Z[i] = Z[i - 1] + abs(p[a + i, 2] - p[a + i - 1, 2])
    t0 = t[a]
    t1 = t[b]
    span = t1 - t0
    n_h = max(0, int(math.floor((H[-1] - H[0]) / ch + 1e-12)))
    n_v = max(0, int(math.floor((Z[-1] - Z[0]) / cv + 1e-12)))
    n_s = max(0, int(math.floor(span / cs + 1e-12)))
    cuts = np.empty(2 + n_h + n_v + n_s)
    cuts[0] = t0
    m = _crossings(H, t, a, b, ch, cuts, 1)
    m = _crossings(Z, t, a, b, cv, cuts, m)
    for q in range(1, n_s + 1):
        cuts[m] = t0 + cs * q
        m += 1
    cuts[m] = t1
    m += 1
    for q in range(m):
        cuts[q] = min(max(cuts[q], t0), t1)
    cuts = np.unique(cuts[:m])
    keep = np.empty(cuts.shape[0])
    k = 0
    for q in range(cuts.shape[0]):
        if q == 0 or cuts[q] - cuts[q - 1] > 1e-6:
            keep[k] = cuts[q]
            k += 1
    if k < 2:
        keep[0] = t0
        keep[1] = t1
        k = 2
    keep[k - 1] = t1
    cuts = keep[:k]
    tt = t[a:b + 1]
    P = np.empty((k, 3))
    for d in range(3):
        P[:, d] = np.interp(cuts, tt, p[a:b + 1, d])
    for d in range(3):
        P[0, d] = p[a, d]
        P[k - 1, d] = p[b, d]
    for q in range(k - 1):
        res[r, 0] = P[q, 0]
        res[r, 1] = P[q, 1]
        res[r, 2] = P[q + 1, 0]
        res[r, 3] = P[q + 1, 1]
        res[r, 4] = min(P[q, 2], P[q + 1, 2])
        res[r, 5] = max(P[q, 2], P[q + 1, 2])
        res[r, 6] = cuts[q]
        res[r, 7] = cuts[q + 1]
        r += 1
    return r


@njit(cache=True)
def row_pieces_kernel(t, p, ch, cv, cs, same_direction):
    """The pieces (m, 8) of rows ``t`` (n >= 2,), ``p`` (n, 3)."""
    n = t.shape[0]
    u = np.zeros((n - 1, 3))
    moving = np.zeros(n - 1, np.bool_)
    for i in range(n - 1):
        dx = p[i + 1, 0] - p[i, 0]
        dy = p[i + 1, 1] - p[i, 1]
        dz = p[i + 1, 2] - p[i, 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if length > 1e-9:
            moving[i] = True
            u[i, 0] = dx / length
            u[i, 1] = dy / length
            u[i, 2] = dz / length
    bounds = np.empty(n + 1, np.int64)
    nb = 0
    bounds[nb] = 0
    nb += 1
    for i in range(n - 2):
        turn = moving[i + 1] != moving[i]
        if not turn and moving[i + 1]:
            ex = u[i + 1, 0] - u[i, 0]
            ey = u[i + 1, 1] - u[i, 1]
            ez = u[i + 1, 2] - u[i, 2]
            turn = math.sqrt(ex * ex + ey * ey + ez * ez) > same_direction
        if turn:
            bounds[nb] = i + 1
            nb += 1
    bounds[nb] = n - 1
    nb += 1
    # an upper bound on the pieces: every run's cuts
    cap = 0
    for q in range(nb - 1):
        a = bounds[q]
        b = bounds[q + 1]
        if b <= a:
            continue
        hsum = 0.0
        zsum = 0.0
        for i in range(a, b):
            hsum += math.hypot(p[i + 1, 0] - p[i, 0], p[i + 1, 1] - p[i, 1])
            zsum += abs(p[i + 1, 2] - p[i, 2])
        cap += 3 + int(hsum / ch + 1.0) + int(zsum / cv + 1.0) + int((t[b] - t[a]) / cs + 1.0)
    res = np.empty((cap, 8))
    r = 0
    for q in range(nb - 1):
        a = bounds[q]
        b = bounds[q + 1]
        if b > a:
            r = _run(t, p, a, b, ch, cv, cs, res, r)
    return res[:r].copy()
