"""Exact squared Euclidean distance transform (Felzenszwalb & Huttenlocher 2012), in numba.

``sq_edt(feature)`` gives, for every pixel, the squared distance (pixel units) to the nearest
True pixel of ``feature``; ``sq_edt_weighted(w)`` the lower envelope ``min_q |p - q|^2 +
w[q]`` (``w >= 1e20``: no source). Separable, O(N), exact.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba import njit, prange

from .._numba import fork_safe_threading

fork_safe_threading()  # parallel kernels below: a fork-safe threading layer

_BIG = 1e20


@njit(cache=True)
def _edt_1d(f: np.ndarray, n: int, d: np.ndarray, v: np.ndarray, z: np.ndarray) -> None:
    # lower envelope of the parabolas (q - p)^2 + f[p]
    k = 0
    v[0] = 0
    z[0] = -_BIG
    z[1] = _BIG
    for q in range(1, n):
        if f[q] >= _BIG:
            continue
        if f[v[0]] >= _BIG:
            v[0] = q
            continue
        while True:
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * q - 2.0 * p)
            if s <= z[k]:
                k -= 1
                if k < 0:
                    k = 0
                    v[0] = q
                    z[0] = -_BIG
                    z[1] = _BIG
                    break
            else:
                k += 1
                v[k] = q
                z[k] = s
                z[k + 1] = _BIG
                break
    if f[v[0]] >= _BIG:
        for q in range(n):
            d[q] = _BIG
        return
    k = 0
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        d[q] = (q - p) * (q - p) + f[p]


@njit(cache=True)
def sq_edt(feature: np.ndarray) -> np.ndarray:
    """Squared distance (pixels^2) to the nearest True pixel; ``>= 1e20`` where there is
    none in the whole image."""
    ny, nx = feature.shape
    w = np.empty((ny, nx), np.float64)
    for y in range(ny):
        for x in range(nx):
            w[y, x] = 0.0 if feature[y, x] else _BIG
    return sq_edt_weighted(w)


@njit(cache=True)
def sq_edt_weighted(w: np.ndarray) -> np.ndarray:
    """``min_q (|p - q|^2 + w[q])`` (pixel units) for every pixel ``p``; ``w[q] >= 1e20``
    marks pixels that are no source. With ``w`` = 0 on a feature it is :func:`sq_edt`."""
    ny, nx = w.shape
    out = np.empty((ny, nx), np.float64)
    n = max(ny, nx)
    f = np.empty(n, np.float64)
    d = np.empty(n, np.float64)
    v = np.empty(n, np.int64)
    z = np.empty(n + 1, np.float64)
    for x in range(nx):
        for y in range(ny):
            f[y] = w[y, x]
        _edt_1d(f, ny, d, v, z)
        for y in range(ny):
            out[y, x] = d[y]
    for y in range(ny):
        for x in range(nx):
            f[x] = out[y, x]
        _edt_1d(f, nx, d, v, z)
        for x in range(nx):
            out[y, x] = d[x]
    return out


# ============================================================================ clearance at scale
@njit(cache=True, parallel=True)
def layer_extent_bounds(data: np.ndarray, z_lo: np.ndarray, z_hi: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Per layer, the lowest ``z_lo`` and the highest ``z_hi`` of its occupied cells (``inf``
    and ``-inf`` for an empty layer): a layer none of whose obstacles can come within a
    reach's gap is skipped whole by :func:`_gap2_min`."""
    nl, ny, nx = data.shape
    lo = np.full(nl, np.inf)
    hi = np.full(nl, -np.inf)
    for L in prange(nl):
        a = np.inf
        b = -np.inf
        for y in range(ny):
            for x in range(nx):
                if data[L, y, x]:
                    v = float(z_lo[L, y, x])
                    w = float(z_hi[L, y, x])
                    if v < a:
                        a = v
                    if w > b:
                        b = w
        lo[L] = a
        hi[L] = b
    return lo, hi


@njit(cache=True, parallel=True)
def _gap2_min(data: np.ndarray, z_lo: np.ndarray, z_hi: np.ndarray, reach_lo: float,
              reach_hi: float, R: float, inv_half: float, lo_min: np.ndarray,
              hi_max: np.ndarray) -> np.ndarray:
    """Per cell (ny, nx), the smallest squared vertical gap (half-cell units^2) between the
    reach ``[reach_lo, reach_hi]`` and the obstacles of that cell on any layer, counting only
    gaps below ``R``; ``_BIG`` where there is none. ``lo_min``/``hi_max``
    (:func:`layer_extent_bounds`) skip the layers whose every gap is at least ``R``."""
    nl, ny, nx = data.shape
    out = np.full((ny, nx), _BIG)
    for L in range(nl):
        if max(0.0, max(lo_min[L] - reach_hi, reach_lo - hi_max[L])) >= R:
            continue  # no obstacle of this layer comes within R vertically
        for y in prange(ny):
            for x in range(nx):
                if not data[L, y, x]:
                    continue
                gap = max(0.0, max(float(z_lo[L, y, x]) - reach_hi,
                                   reach_lo - float(z_hi[L, y, x])))
                if gap < R:
                    g = gap * inv_half
                    g *= g
                    if g < out[y, x]:
                        out[y, x] = g
    return out


def same_gaps(data: np.ndarray, z_lo: np.ndarray, z_hi: np.ndarray, reach_a: tuple[float, float],
              reach_b: tuple[float, float], R: float, half: float,
              bounds: tuple[np.ndarray, np.ndarray]) -> bool:
    """Whether two vertical reaches see the same smallest vertical gap (below ``R``) to the
    obstacles of every cell: then :func:`clearance_extents` gives them the same mask.
    ``bounds``: :func:`layer_extent_bounds` of the grid."""
    a = _gap2_min(data, z_lo, z_hi, float(reach_a[0]), float(reach_a[1]), float(R), 1.0 / half,
                  *bounds)
    b = _gap2_min(data, z_lo, z_hi, float(reach_b[0]), float(reach_b[1]), float(R), 1.0 / half,
                  *bounds)
    return bool(np.array_equal(a, b))


@njit(cache=True, parallel=True)
def sq_square_distance_weighted(g2: np.ndarray) -> np.ndarray:
    """``min over source cells q of (|c - square(q)|^2 + g2[q])`` at every cell centre c, in
    half-cell units^2 (``g2 >= 1e20``: no source; ``>= 1e20`` out where there is none).

    The point of a closed unit square nearest a cell centre has integer or half-integer
    coordinates, so this is the weighted distance transform on the half-cell lattice, read at
    cell centres. It is computed in two separable passes without the full (2ny+1)(2nx+1)
    lattice: along y on every half-column (output at the cell-centre rows only), then along x
    on every row; the intermediate holds ny x (2nx+1) values.
    """
    ny, nx = g2.shape
    NX = 2 * nx + 1
    NY = 2 * ny + 1
    G = np.empty((ny, NX), np.float64)
    for X in numba.prange(NX):
        f = np.empty(NY, np.float64)
        d = np.empty(NY, np.float64)
        v = np.empty(NY, np.int64)
        z = np.empty(NY + 1, np.float64)
        # the source columns covering half-column X: p = X // 2 - 1 and X // 2 (even X) or X // 2
        p1 = X // 2
        p0 = p1 - 1 if X % 2 == 0 else p1
        any_src = False
        for s in range(NY):
            q1 = s // 2
            q0 = q1 - 1 if s % 2 == 0 else q1
            best = _BIG
            for q in (q0, q1):
                if q < 0 or q >= ny:
                    continue
                for p in (p0, p1):
                    if p < 0 or p >= nx:
                        continue
                    w = g2[q, p]
                    if w < best:
                        best = w
            f[s] = best
            if best < _BIG:
                any_src = True
        if not any_src:
            for y in range(ny):
                G[y, X] = _BIG
            continue
        _edt_1d(f, NY, d, v, z)
        for y in range(ny):
            G[y, X] = d[2 * y + 1]
    out = np.empty((ny, nx), np.float64)
    for y in numba.prange(ny):
        f = np.empty(NX, np.float64)
        d = np.empty(NX, np.float64)
        v = np.empty(NX, np.int64)
        z = np.empty(NX + 1, np.float64)
        any_src = False
        for X in range(NX):
            f[X] = G[y, X]
            if f[X] < _BIG:
                any_src = True
        if not any_src:
            for x in range(nx):
                out[y, x] = _BIG
            continue
        _edt_1d(f, NX, d, v, z)
        for x in range(nx):
            out[y, x] = d[2 * x + 1]
    return out


@njit(cache=True, parallel=True)
def _within_bounded(g2: np.ndarray, hh: float, RR: float, K: int) -> np.ndarray:
    """``min over sources (g2[q, p] + Dy^2 + Dx^2) * hh < RR`` per cell centre, where D is the
    gap (half-cell units) between a cell centre and a square ``k`` cells away along an axis
    (0 for k = 0, ``2k - 1`` otherwise); only sources within ``K`` cells on each axis can
    count (``(2K - 1)^2 hh >= RR``). Separable: the axes' terms depend on one index each, so
    two 1D min-plus passes over windows of ``2K + 1`` cells are exact."""
    ny, nx = g2.shape
    D = np.empty(K + 1, np.float64)
    D[0] = 0.0
    for k in range(1, K + 1):
        D[k] = (2.0 * k - 1.0) ** 2
    A = np.empty((ny, nx), np.float64)
    for y in numba.prange(ny):
        row = A[y]
        row[:] = _BIG
        for q in range(max(0, y - K), min(ny, y + K + 1)):
            w = D[abs(y - q)]
            src = g2[q]
            for p in range(nx):
                v = src[p] + w
                if v < row[p]:
                    row[p] = v
    out = np.zeros((ny, nx), np.bool_)
    for y in numba.prange(ny):
        best = np.full(nx, _BIG)
        a = A[y]
        for k in range(-K, K + 1):
            w = D[abs(k)]
            x0 = max(0, -k)
            x1 = min(nx, nx - k)
            for x in range(x0, x1):
                v = a[x + k] + w
                if v < best[x]:
                    best[x] = v
        for x in range(nx):
            out[y, x] = best[x] * hh < RR
    return out


#: Above this window (cells per side), the exact distance transform is cheaper.
_BOUNDED_MAX_K = 24


def clearance_extents(data: np.ndarray, z_lo: np.ndarray, z_hi: np.ndarray, reach_lo: float,
                      reach_hi: float, R: float, half: float,
                      bounds: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Cells (ny, nx) whose vertical reach comes closer than ``R`` (m) to an obstacle box
    (occupied cell's closed square x its ``[z_lo, z_hi]``); see
    :meth:`~utm_toolkit.geometry.grid.OccupancyGrid.clearance_mask`. ``bounds``:
    :func:`layer_extent_bounds` of the grid (computed when not given)."""
    if bounds is None:
        bounds = layer_extent_bounds(data, z_lo, z_hi)
    g2 = _gap2_min(data, z_lo, z_hi, float(reach_lo), float(reach_hi), float(R), 1.0 / half,
                   *bounds)
    if not (g2 < _BIG).any():
        return np.zeros(g2.shape, bool)
    r2 = (R / half) ** 2
    K = int(math.ceil((math.sqrt(r2) + 1.0) / 2.0))  # one more than (2K - 1)^2 < r2 needs
    if K <= _BOUNDED_MAX_K:
        return _within_bounded(g2, half * half, R * R, K)  # type: ignore[no-any-return]
    d2 = sq_square_distance_weighted(g2)
    return d2 * (half * half) < R * R  # type: ignore[no-any-return]
