"""Exact squared Euclidean distance transform (Felzenszwalb & Huttenlocher 2012), in numba.

``sq_edt(feature)`` gives, for every pixel, the squared distance (pixel units) to the nearest
True pixel of ``feature``; ``sq_edt_weighted(w)`` the lower envelope ``min_q |p - q|^2 +
w[q]`` (``w >= 1e20``: no source). Separable, O(N), exact.
"""

from __future__ import annotations

import numpy as np
from numba import njit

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
