"""Segment traversal of a 2D blocked mask (numba): the OMPL planners' lattice motion check.

:func:`segment_free` walks every cell a straight segment passes through (Amanatides & Woo,
"A fast voxel traversal algorithm", 1987) over one level of a grid planner's lattice
(``blocked[iy, ix]``, origin the world x, y of the lower-left corner of cell (0, 0), square
cells of ``res`` m) and says whether all of them are free. A free cell's closed square keeps
the margin at the level's altitude (:meth:`OccupancyGrid.clearance_mask` with its segment
slack), so a segment whose cells are all free keeps the margin at every point.

Conservative where rounding could matter: where the segment leaves a cell within
:data:`CORNER_EPS` (in the segment parameter) of one of its corners, both cells beside the
corner are checked as well as the diagonal one. A segment with an endpoint outside the grid
is not free.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Exits through x and y closer than this (segment parameter t in [0, 1]) count as a corner.
CORNER_EPS = 1e-9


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
    du = u1 - u0
    dv = v1 - v0
    sx = 0
    sy = 0
    tdx = math.inf
    tdy = math.inf
    tmx = math.inf
    tmy = math.inf
    if du > 0.0:
        sx = 1
        tdx = 1.0 / du
        tmx = (ix + 1.0 - u0) * tdx
    elif du < 0.0:
        sx = -1
        tdx = -1.0 / du
        tmx = (u0 - ix) * tdx
    if dv > 0.0:
        sy = 1
        tdy = 1.0 / dv
        tmy = (iy + 1.0 - v0) * tdy
    elif dv < 0.0:
        sy = -1
        tdy = -1.0 / dv
        tmy = (v0 - iy) * tdy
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


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernel before any clock starts."""
    m = np.zeros((2, 2), np.uint8)
    segment_free(m, 0.0, 0.0, 1.0, 0.5, 0.5, 1.5, 1.5)
