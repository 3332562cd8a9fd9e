"""Analytic signed distances to boxes and cylinders, vectorised in numpy.

The signed distance of a point to a box is the textbook exact formula. The distance of a
segment to a box is minimised exactly: the squared outside distance along the segment is a
convex piecewise quadratic whose pieces are delimited by the segment's crossings of the six
face planes (each piece is minimised in closed form), and inside the box the signed distance
is a maximum of six affine functions of the segment parameter (minimised at an endpoint or a
pairwise crossing). Cylinder segments are not handled here: they go through FCL (see
:mod:`._index`). Vertical prisms (polygon footprints) are in :mod:`._prism`; their walls use the
box segment kernel with a zero thickness.

:func:`sd_segments_box` is the segment kernel the index uses: the same candidates and
formulas as the vectorised :func:`_sd_segments_box` (kept as its reference), one segment at
a time in numba, without the (K, 15, 3) temporaries.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Shape codes of the per-building arrays: box, cylinder, mesh, vertical prism.
_BOX, _CYL, _MESH, _PRISM = 0, 1, 2, 3


def _sd_points(q: np.ndarray, e: np.ndarray, typ: np.ndarray) -> np.ndarray:
    """Signed distance of local points ``q`` (..., 3) to boxes of half extents ``e`` or
    cylinders (``e = (r, r, L/2)``), broadcasting; ``typ`` selects the cylinder formula."""
    aq = np.abs(q)
    cyl = typ == _CYL
    if np.any(cyl):
        rad = np.sqrt(q[..., 0] ** 2 + q[..., 1] ** 2)
        dx = np.where(cyl, rad - e[..., 0], aq[..., 0] - e[..., 0])
        dy = np.where(cyl, -np.inf, aq[..., 1] - e[..., 1])
    else:
        dx = aq[..., 0] - e[..., 0]
        dy = aq[..., 1] - e[..., 1]
    dz = aq[..., 2] - e[..., 2]
    px, py, pz = np.maximum(dx, 0), np.maximum(dy, 0), np.maximum(dz, 0)
    out = np.sqrt(px * px + py * py + pz * pz)
    ins = np.minimum(np.maximum(np.maximum(dx, dy), dz), 0.0)
    return out + ins


def _sd_segments_box(a: np.ndarray, d: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Exact signed minimum distance of local segments ``a + t d``, t in [0, 1], to boxes
    of half extents ``e``; arrays (K, 3) -> (K,)."""
    K = a.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        bp = np.concatenate([(e - a) / d, (-e - a) / d], axis=1)  # (K, 6) face crossings
    bp = np.where(np.isfinite(bp) & (bp > 0) & (bp < 1), bp, 1.0)
    T = np.sort(np.concatenate([np.zeros((K, 1)), bp, np.ones((K, 1))], axis=1), axis=1)
    lo, hi = T[:, :-1], T[:, 1:]  # (K, 7) pieces
    mid = 0.5 * (lo + hi)
    qm = a[:, None, :] + mid[..., None] * d[:, None, :]  # (K, 7, 3)
    # On a piece each axis is clamped the same way: target c = +e, -e, or inactive.
    E = e[:, None, :]
    c = np.where(qm > E, E, np.where(qm < -E, -E, np.nan))
    act = ~np.isnan(c)
    dd = d[:, None, :]
    num = np.where(act, dd * (np.nan_to_num(c) - a[:, None, :]), 0.0).sum(-1)
    den = np.where(act, dd * dd, 0.0).sum(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tv = np.where(den > 0, num / den, mid)
    tv = np.clip(tv, lo, hi)
    cand = np.concatenate([T, tv], axis=1)  # (K, 15)
    q = a[:, None, :] + cand[..., None] * d[:, None, :]
    ex = np.maximum(np.abs(q) - e[:, None, :], 0.0)
    g = (ex * ex).sum(-1).min(axis=1)
    # Inside: f(t) = max over 6 affine l(t) = s (a_i + t d_i) - e_i; min at an endpoint or at
    # the crossing of two of the lines.
    s = np.array([1.0, -1.0])
    A = (s[None, :, None] * a[:, None, :] - e[:, None, :]).reshape(K, 6)
    B = (s[None, :, None] * d[:, None, :]).reshape(K, 6)
    i, j = np.triu_indices(6, 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        tc = (A[:, j] - A[:, i]) / (B[:, i] - B[:, j])
    tc = np.where(np.isfinite(tc) & (tc > 0) & (tc < 1), tc, 0.0)
    tc = np.concatenate([np.zeros((K, 1)), np.ones((K, 1)), tc], axis=1)  # (K, 17)
    f = (A[:, None, :] + tc[..., None] * B[:, None, :]).max(-1).min(axis=1)
    return np.where(g > 0, np.sqrt(g), np.minimum(f, 0.0))


@njit(cache=True, error_model="numpy")
def sd_segments_box(a: np.ndarray, d: np.ndarray, e: np.ndarray) -> np.ndarray:
    """:func:`_sd_segments_box` (same candidates, same formulas), compiled."""
    K = a.shape[0]
    out = np.empty(K)
    T = np.empty(8)
    A = np.empty(6)
    B = np.empty(6)
    for k in range(K):
        # the pieces: 0, the face-plane crossings inside (0, 1) (else 1), 1; sorted
        T[0] = 0.0
        for i in range(3):
            for h in range(2):
                v = ((e[k, i] if h == 0 else -e[k, i]) - a[k, i]) / d[k, i]
                T[1 + 2 * i + h] = v if (math.isfinite(v) and 0.0 < v < 1.0) else 1.0
        T[7] = 1.0
        T.sort()
        g = math.inf
        for p in range(15):  # the 8 piece ends, then each piece's clamped minimiser
            if p < 8:
                t = T[p]
            else:
                lo = T[p - 8]
                hi = T[p - 7]
                mid = 0.5 * (lo + hi)
                num = 0.0
                den = 0.0
                for i in range(3):
                    q = a[k, i] + mid * d[k, i]
                    if q > e[k, i]:
                        num += d[k, i] * (e[k, i] - a[k, i])
                        den += d[k, i] * d[k, i]
                    elif q < -e[k, i]:
                        num += d[k, i] * (-e[k, i] - a[k, i])
                        den += d[k, i] * d[k, i]
                t = num / den if den > 0 else mid
                t = min(max(t, lo), hi)
            s2 = 0.0
            for i in range(3):
                x = max(abs(a[k, i] + t * d[k, i]) - e[k, i], 0.0)
                s2 += x * x
            if s2 < g:
                g = s2
        if g > 0:
            out[k] = math.sqrt(g)
            continue
        # inside: the max of six affine functions, least at an end or a pairwise crossing
        for i in range(3):
            A[i] = a[k, i] - e[k, i]
            A[3 + i] = -a[k, i] - e[k, i]
            B[i] = d[k, i]
            B[3 + i] = -d[k, i]
        f = math.inf
        for c in range(17):
            if c == 0:
                t = 0.0
            elif c == 1:
                t = 1.0
            else:
                # the (c - 2)-th pair (i < j) in np.triu_indices(6, 1) order
                m = c - 2
                i = 0
                while m >= 5 - i:
                    m -= 5 - i
                    i += 1
                j = i + 1 + m
                t = (A[j] - A[i]) / (B[i] - B[j])
                if not (math.isfinite(t) and 0.0 < t < 1.0):
                    t = 0.0
            v = -math.inf
            for r in range(6):
                w = A[r] + t * B[r]
                if w > v:
                    v = w
            if v < f:
                f = v
        out[k] = min(f, 0.0)
    return out
