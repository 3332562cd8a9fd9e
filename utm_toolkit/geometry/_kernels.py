"""Analytic signed distances to boxes and cylinders, vectorised in numpy.

The signed distance of a point to a box is the textbook exact formula. The distance of a
segment to a box is minimised exactly: the squared outside distance along the segment is a
convex piecewise quadratic whose pieces are delimited by the segment's crossings of the six
face planes (each piece is minimised in closed form), and inside the box the signed distance
is a maximum of six affine functions of the segment parameter (minimised at an endpoint or a
pairwise crossing). Cylinder segments are not handled here: they go through FCL (see
:mod:`._index`). Vertical prisms (polygon footprints) are in :mod:`._prism`; their walls use the
box segment kernel with a zero thickness.
"""

from __future__ import annotations

import numpy as np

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
