"""Segment traversal of one level of a lattice (numba): the one test of "does this straight
segment stay in free cells", and the string pulling built on it.

:func:`segment_free` walks every cell a straight segment passes through (Amanatides & Woo,
"A fast voxel traversal algorithm", 1987) over one level of a :class:`~.lattice.Lattice`
(``blocked[iy, ix]``, origin the world x, y of the lower-left corner of cell (0, 0), square
cells of ``res`` m) and says whether all of them are free. A free cell's closed square keeps
the margin at the level's altitude (:meth:`OccupancyGrid.clearance_mask` with its segment
slack), so a segment whose cells are all free keeps the margin at every point.
:func:`motion_free` also accepts a lattice move between neighbouring free cell centres
(each of its points is within half a cell diagonal of a free centre), which the traversal
would refuse where it grazes a blocked corner.

Conservative where rounding could matter: where the segment leaves a cell within
:data:`CORNER_EPS` (in the segment parameter) of one of its corners, both cells beside the
corner are checked as well as the diagonal one. A segment with an endpoint outside the grid
is not free.

:func:`shorten_on_lattice` is the string pulling and corner relaxation every lattice user
runs (OMPL's lattice validity, traffic's routes, the lattice phase of route shortening):
the algorithm of :mod:`utm_toolkit.planners.smooth`, with :func:`segment_free` as its test.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

#: Exits through x and y closer than this (segment parameter t in [0, 1]) count as a corner.
CORNER_EPS = 1e-9


@njit(cache=True, nogil=True, inline="always")
def _axis(u0: float, du: float, i: int) -> tuple[int, float, float]:  # pragma: no cover
    """One axis of the traversal from cell coordinate ``u0`` (in cell ``i``) moving ``du``
    cells: the step (-1, 0, 1), the parameter span of one cell and the parameter of the
    first cell border crossed (inf when the segment does not move on this axis)."""
    if du > 0.0:
        td = 1.0 / du
        return 1, td, (i + 1.0 - u0) * td
    if du < 0.0:
        td = -1.0 / du
        return -1, td, (u0 - i) * td
    return 0, math.inf, math.inf


@njit(cache=True, nogil=True)
def segment_free(blocked: np.ndarray, ox: float, oy: float, res: float, ax: float, ay: float,
                 bx: float, by: float) -> bool:  # pragma: no cover - compiled
    """Whether every cell of ``blocked`` ([iy, ix], nonzero = blocked) that the segment
    (ax, ay)-(bx, by) (world m) passes through is free; False when an endpoint lies outside
    the grid."""
    ny, nx = blocked.shape
    inv = 1.0 / res
    u0 = (ax - ox) * inv
    v0 = (ay - oy) * inv
    u1 = (bx - ox) * inv
    v1 = (by - oy) * inv
    if not (u0 >= 0.0 and v0 >= 0.0 and u1 >= 0.0 and v1 >= 0.0):  # also rejects NaN
        return False
    if not (u0 < nx and v0 < ny and u1 < nx and v1 < ny):
        return False
    ix = int(math.floor(u0))
    iy = int(math.floor(v0))
    jx = int(math.floor(u1))
    jy = int(math.floor(v1))
    if blocked[iy, ix] != 0 or blocked[jy, jx] != 0:
        return False
    sx, tdx, tmx = _axis(u0, u1 - u0, ix)
    sy, tdy, tmy = _axis(v0, v1 - v0, iy)
    # Each step moves towards the end cell on one axis (or both at a corner), so the loop
    # ends after at most |jx - ix| + |jy - iy| steps whatever the rounding of tmx, tmy.
    while ix != jx or iy != jy:
        if ix == jx:
            iy += sy
            tmy += tdy
        elif iy == jy:
            ix += sx
            tmx += tdx
        elif abs(tmx - tmy) <= CORNER_EPS:
            if blocked[iy, ix + sx] != 0 or blocked[iy + sy, ix] != 0:
                return False
            ix += sx
            iy += sy
            tmx += tdx
            tmy += tdy
        elif tmx < tmy:
            ix += sx
            tmx += tdx
        else:
            iy += sy
            tmy += tdy
        if blocked[iy, ix] != 0:
            return False
    return True


@njit(cache=True, nogil=True)
def motion_free(blocked: np.ndarray, ox: float, oy: float, res: float, ax: float, ay: float,
                bx: float, by: float) -> bool:  # pragma: no cover - compiled
    """Whether a segment keeps the margin by the lattice argument: a move between the
    centres of two neighbouring cells needs both cells free; any other segment must be
    :func:`segment_free`."""
    inv = 1.0 / res
    u0 = (ax - ox) * inv
    v0 = (ay - oy) * inv
    u1 = (bx - ox) * inv
    v1 = (by - oy) * inv
    if (abs(u0 - math.floor(u0) - 0.5) < 1e-9 and abs(v0 - math.floor(v0) - 0.5) < 1e-9
            and abs(u1 - math.floor(u1) - 0.5) < 1e-9 and abs(v1 - math.floor(v1) - 0.5) < 1e-9
            and abs(u1 - u0) < 1.5 and abs(v1 - v0) < 1.5):
        ny, nx = blocked.shape
        for pu, pv in ((u0, v0), (u1, v1)):
            ix = int(math.floor(pu))
            iy = int(math.floor(pv))
            if iy < 0 or iy >= ny or ix < 0 or ix >= nx or blocked[iy, ix] != 0:
                return False
        return True
    return segment_free(blocked, ox, oy, res, ax, ay, bx, by)


@njit(cache=True, nogil=True)
def segments_free(blocked: np.ndarray, ox: float, oy: float, res: float, pts: np.ndarray
                  ) -> np.ndarray:  # pragma: no cover - compiled
    """``[k, L]``: whether segment k of the polyline ``pts`` ((N, 2) world m) keeps the
    margin on level L of ``blocked`` ([L, iy, ix]), by :func:`motion_free`."""
    n = pts.shape[0] - 1
    nL = blocked.shape[0]
    out = np.zeros((max(n, 0), nL), np.bool_)
    for k in range(n):
        for L in range(nL):
            out[k, L] = motion_free(blocked[L], ox, oy, res, pts[k, 0], pts[k, 1],
                                    pts[k + 1, 0], pts[k + 1, 1])
    return out


@njit(cache=True, nogil=True)
def pairs_free(blocked: np.ndarray, ox: float, oy: float, res: float, A: np.ndarray,
               B: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Whether each segment ``A[k]``-``B[k]`` ((S, 2+) world m, x and y used) is
    :func:`segment_free` on one level ``blocked`` ([iy, ix]): candidate shortcuts in one
    call."""
    n = A.shape[0]
    out = np.zeros(n, np.bool_)
    for k in range(n):
        out[k] = segment_free(blocked, ox, oy, res, A[k, 0], A[k, 1], B[k, 0], B[k, 1])
    return out


@njit(cache=True, nogil=True)
def probe_points(mask: np.ndarray, ox: float, oy: float, res: float, A: np.ndarray,
                 B: np.ndarray, depth: int) -> np.ndarray:  # pragma: no cover - compiled
    """For each segment ``A[s]``-``B[s]`` ((S, 2+) world m), the parameter t in [0, 1] of its
    first point, of those sampled every half cell, whose cell and every cell within
    ``depth`` cells of it (a square) are marked in ``mask`` ([iy, ix]); -1 for none: where
    to look for an obstacle the segment meets (deep inside a marked region)."""
    ny, nx = mask.shape
    n = A.shape[0]
    out = np.full(n, -1.0)
    inv = 1.0 / res
    for s in range(n):
        dx = B[s, 0] - A[s, 0]
        dy = B[s, 1] - A[s, 1]
        m = int(math.ceil(2.0 * math.hypot(dx, dy) * inv)) + 1
        for i in range(m + 1):
            ix = int(math.floor((A[s, 0] + (i / m) * dx - ox) * inv))
            iy = int(math.floor((A[s, 1] + (i / m) * dy - oy) * inv))
            if not (depth <= ix < nx - depth and depth <= iy < ny - depth) \
                    or mask[iy, ix] == 0:
                continue
            deep = True
            for u in range(-depth, depth + 1):
                for v in range(-depth, depth + 1):
                    if mask[iy + u, ix + v] == 0:
                        deep = False
                        break
                if not deep:
                    break
            if deep:
                out[s] = i / m
                break
    return out


@njit(cache=True, nogil=True)
def simplified(P: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Indices of the points of the polyline ``P`` ((N, 3) m) left when repeated points
    (``numpy.allclose`` with ``atol=1e-9``) and interior points of straight runs (cross
    product within 1e-9 of the segments' lengths' product, same direction) are dropped, in
    one pass, each point tested against the last two kept (the last replaced while the run
    goes straight): the length is unchanged."""
    n = P.shape[0]
    keep = np.empty(n, np.int64)
    m = 0
    for i in range(n):
        if m:
            j = keep[m - 1]
            if (abs(P[j, 0] - P[i, 0]) <= 1e-9 + 1e-5 * abs(P[i, 0])
                    and abs(P[j, 1] - P[i, 1]) <= 1e-9 + 1e-5 * abs(P[i, 1])
                    and abs(P[j, 2] - P[i, 2]) <= 1e-9 + 1e-5 * abs(P[i, 2])):
                continue
        if m >= 2:
            j, k = keep[m - 1], keep[m - 2]
            a0, a1, a2 = P[j, 0] - P[k, 0], P[j, 1] - P[k, 1], P[j, 2] - P[k, 2]
            b0, b1, b2 = P[i, 0] - P[j, 0], P[i, 1] - P[j, 1], P[i, 2] - P[j, 2]
            c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
            scale = max(1.0, math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
                        * math.sqrt(b0 * b0 + b1 * b1 + b2 * b2))
            if math.sqrt(c0 * c0 + c1 * c1 + c2 * c2) <= 1e-9 * scale and \
                    a0 * b0 + a1 * b1 + a2 * b2 > 0.0:
                keep[m - 1] = i
                continue
        keep[m] = i
        m += 1
    return keep[:m].copy()


def _entry(fn: Any, mask: np.ndarray, args: tuple[Any, ...]) -> Any:
    from numba import typeof

    fn(*args)  # compiled (or loaded from the cache) for this mask type
    ty = typeof(mask)
    for sig, cres in fn.overloads.items():
        if sig[0] == ty:
            return getattr(cres, "entry_point", fn)
    return fn  # pragma: no cover - numba keeps every compiled signature


def compiled_segment_free(mask: np.ndarray) -> Any:
    """:func:`segment_free`'s compiled entry point for masks like ``mask`` (its numba type:
    dtype, layout, read-only or not), called without numba's per-call type dispatch (a third
    of a motion check's cost from Python); the dispatcher itself if none is found."""
    return _entry(segment_free, mask, (mask, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0))


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels before any clock starts."""
    m = np.zeros((2, 2), np.uint8)
    segment_free(m, 0.0, 0.0, 1.0, 0.5, 0.5, 1.5, 1.5)
    shorten_on_lattice(np.array([[0.5, 0.5], [1.5, 0.5], [1.5, 1.5]]), m, 0.0, 0.0, 1.0)
    segments_free(m[None], 0.0, 0.0, 1.0, np.array([[0.5, 0.5], [1.5, 1.5]]))


#: Later vertices string pulling tries from each vertex.
SHORTEN_WINDOW = 64
#: Relaxation rounds, at most, and the fractions of the way to the chord tried per vertex.
SHORTEN_ROUNDS = 12
SHORTEN_STEPS = (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125)


@njit(cache=True, nogil=True)
def _length(P: np.ndarray) -> float:  # pragma: no cover - compiled
    s = 0.0
    for k in range(len(P) - 1):
        s += math.hypot(P[k + 1, 0] - P[k, 0], P[k + 1, 1] - P[k, 1])
    return s


@njit(cache=True, nogil=True)
def _pull(P: np.ndarray, blocked: np.ndarray, ox: float, oy: float, res: float
          ) -> np.ndarray:  # pragma: no cover - compiled
    n = len(P)
    keep = np.empty(n, np.int64)
    m = 0
    keep[m] = 0
    m += 1
    i = 0
    while i < n - 1:
        j = i + 1  # the path's own segment is free already
        for c in range(min(n - 1, i + SHORTEN_WINDOW), i + 1, -1):
            if segment_free(blocked, ox, oy, res, P[i, 0], P[i, 1], P[c, 0], P[c, 1]):
                j = c
                break
        keep[m] = j
        m += 1
        i = j
    return P[keep[:m]].copy()


@njit(cache=True, nogil=True)
def shorten_on_lattice(P: np.ndarray, blocked: np.ndarray, ox: float, oy: float,
                       res: float) -> np.ndarray:  # pragma: no cover - compiled
    """A 2D polyline (N, 2) whose segments are all free on ``blocked`` (or lattice moves),
    shortened: string pulling (from each kept vertex the farthest of the next
    :data:`SHORTEN_WINDOW` vertices a free segment reaches), then rounds of moving each
    interior vertex towards its neighbours' chord as far as both of its segments stay free
    (at :data:`SHORTEN_STEPS` of the way), each followed by string pulling; ends kept. Every
    segment of the result is free."""
    P = _pull(P.copy(), blocked, ox, oy, res)
    for _ in range(SHORTEN_ROUNDS):
        before = _length(P)
        for parity in (1, 2):
            for v in range(parity, len(P) - 1, 2):
                ax, ay = P[v - 1, 0], P[v - 1, 1]
                bx, by = P[v, 0], P[v, 1]
                cx, cy = P[v + 1, 0], P[v + 1, 1]
                acx, acy = cx - ax, cy - ay
                den = max(acx * acx + acy * acy, 1e-18)
                t = min(max(((bx - ax) * acx + (by - ay) * acy) / den, 0.0), 1.0)
                qx, qy = ax + t * acx, ay + t * acy
                for f in SHORTEN_STEPS:
                    x = bx + f * (qx - bx)
                    y = by + f * (qy - by)
                    if segment_free(blocked, ox, oy, res, ax, ay, x, y) and \
                            segment_free(blocked, ox, oy, res, x, y, cx, cy):
                        P[v, 0] = x
                        P[v, 1] = y
                        break
        P = _pull(P, blocked, ox, oy, res)
        if before - _length(P) < 1e-4 * max(before, 1.0):
            break
    return P
