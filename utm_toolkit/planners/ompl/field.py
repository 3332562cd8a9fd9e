"""Field validity: the clearance model's excess sampled on a vertex grid, and OMPL's state
check on it.

With per-obstacle margins ``m_i`` the *excess* ``e(p) = min_i d_i(p) - m_i`` is what matters
(:class:`~utm_toolkit.geometry.clearance.ClearanceModel`). A state is valid when ``e(p) >=
pad``, with ``pad = s / 2`` and ``s`` the motion-check spacing: because ``e`` is 1-Lipschitz,
two valid states at most ``s`` apart bound every point between them to ``e >= 0``, so motions
OMPL accepts are provably at least the margin from every obstacle. ``e`` is precomputed on a
vertex grid (:func:`build_field`) and a query uses the nearest vertex ``v``: ``e(v) - |p - v|
<= e(p) <= e(v) + |p - v|`` decides most states in a few Python operations; only states in
the uncertain band call the exact distance. :func:`connected` proves ``no_path`` when the
start's and goal's field cells are not connected through cells that may keep the margin.
"""

from __future__ import annotations

import array
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ...geometry.clearance import ClearanceModel


@dataclass
class ExcessField:
    """Excess ``e`` sampled on a vertex grid (origin ``lo``, spacing ``h`` m, ``shape``
    ``(nz, ny, nx)``), flattened into a Python array for the validity callback."""

    lo: tuple[float, float, float]
    h: float
    shape: tuple[int, int, int]
    values: np.ndarray  # (nz, ny, nx) float64: exact e, or a lower bound >= tau (see build)
    labels: np.ndarray | None = None  # connected components of the may-be-free cells

    @property
    def cell_half_diagonal(self) -> float:
        """Half the diagonal of a field cell (m)."""
        return self.h * math.sqrt(3.0) / 2.0

    def index(self, p: np.ndarray) -> tuple[int, int, int]:
        """The field cell ``(iz, iy, ix)`` nearest to point ``p`` (clipped to the field)."""
        ijk = np.rint((np.asarray(p, float) - np.asarray(self.lo)) / self.h).astype(int)
        nz, ny, nx = self.shape
        return (int(np.clip(ijk[2], 0, nz - 1)), int(np.clip(ijk[1], 0, ny - 1)),
                int(np.clip(ijk[0], 0, nx - 1)))


def field_spacing(lo: np.ndarray, hi: np.ndarray, max_points: int, h_min: float
                  ) -> tuple[float, np.ndarray]:
    """Vertex spacing (m) and vertex counts (x, y, z) of the field :func:`build_field`
    samples on the box ``lo``-``hi`` with about ``max_points`` vertices."""
    vol = float(np.prod(hi - lo))
    h = max((vol / max_points) ** (1 / 3), h_min)
    n = np.maximum(np.ceil((hi - lo) / h).astype(int) + 1, 2)
    while int(np.prod(n)) > max_points * 1.5:  # ceil() may overshoot on thin boxes
        h *= 1.1
        n = np.maximum(np.ceil((hi - lo) / h).astype(int) + 1, 2)
    return float(h), n


def build_field(ex: ClearanceModel, lo: np.ndarray, hi: np.ndarray, max_points: int,
                 h_min: float, tau: float, coarse: int = 4) -> ExcessField:
    """Sample the excess on a vertex grid of about ``max_points`` vertices.

    Coarse to fine: ``e`` is computed exactly every ``coarse`` vertices first; a fine vertex
    whose Lipschitz lower bound ``e(c) - |v - c|`` from its nearest coarse vertex ``c`` is
    already ``>= tau`` stores that lower bound (far from every building, where only the
    "certainly valid" test ``e(v) - r >= pad`` is used, and ``tau >= pad`` keeps the
    "certainly invalid" test from firing on a bound); every other vertex is exact.
    """
    h, n = field_spacing(lo, hi, max_points, h_min)
    axes = [lo[i] + h * np.arange(n[i]) for i in range(3)]  # x, y, z
    # Coarse pass: vertices 0, k, 2k, ... (and the last one) of each axis.
    cidx = [np.unique(np.r_[np.arange(0, n[i], coarse), n[i] - 1]) for i in range(3)]
    cax = [axes[i][cidx[i]] for i in range(3)]
    Zc, Yc, Xc = np.meshgrid(cax[2], cax[1], cax[0], indexing="ij")
    Ec = ex.excess_points(np.column_stack([Xc.ravel(), Yc.ravel(), Zc.ravel()])).reshape(Zc.shape)
    # Nearest coarse vertex of every fine vertex, per axis, and the offset to it (m).
    near = [np.abs(axes[i][:, None] - cax[i][None, :]).argmin(axis=1) for i in range(3)]
    off = [axes[i] - cax[i][near[i]] for i in range(3)]
    dist = np.sqrt(off[2][:, None, None] ** 2 + off[1][None, :, None] ** 2
                   + off[0][None, None, :] ** 2)
    vals = Ec[np.ix_(near[2], near[1], near[0])] - dist
    exact = vals < tau
    Z, Y, X = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    vals[exact] = ex.excess_points(np.column_stack([X[exact], Y[exact], Z[exact]]))
    return ExcessField((float(lo[0]), float(lo[1]), float(lo[2])), float(h),
                  (len(axes[2]), len(axes[1]), len(axes[0])), vals)


def make_checker(fld: ExcessField, ex: ClearanceModel, pad: float, stats: dict[str, int],
                 z_fixed: float | None = None) -> Callable[[Any], bool]:
    """The OMPL validity callback: a plain closure (no OMPL object inside it, so no
    reference cycle through C++ that Python's GC cannot see). With ``z_fixed`` the states
    are 2D (x, y) at that altitude."""
    x0, y0, z0 = fld.lo
    h = fld.h
    inv = 1.0 / h
    nz, ny, nx = fld.shape
    vals = array.array("d", fld.values.ravel().tolist())
    sqrt = math.sqrt
    exact_points = ex.excess_points
    counts = [0, 0]  # [checks, exact fallbacks]

    zf = 0.0 if z_fixed is None else float(z_fixed)
    flat = z_fixed is not None

    def valid(s: Any) -> bool:
        x = s[0]
        y = s[1]
        z = zf if flat else s[2]
        counts[0] += 1
        i = int((x - x0) * inv + 0.5)
        j = int((y - y0) * inv + 0.5)
        k = int((z - z0) * inv + 0.5)
        if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
            return False
        dx = x - (x0 + i * h)
        dy = y - (y0 + j * h)
        dz = z - (z0 + k * h)
        r = sqrt(dx * dx + dy * dy + dz * dz)
        e = vals[(k * ny + j) * nx + i]
        if e - r >= pad:  # 1-Lipschitz lower bound: certainly valid
            return True
        if e + r < pad:  # upper bound: certainly invalid
            return False
        counts[1] += 1
        return bool(exact_points(np.array([[x, y, z]]))[0] >= pad)

    stats["_counts"] = counts  # type: ignore[assignment]
    return valid


def connected(fld: ExcessField, a: np.ndarray, b: np.ndarray, flat: bool = False) -> bool:
    """Whether field cells that may hold a point with ``e >= 0`` connect ``a`` to ``b``.
    ``False`` proves that no route within the bounds keeps the margins: every point lies in
    the Voronoi cell of its nearest vertex ``v``, ``e(p) <= e(v) + half-diagonal``, and a
    continuous route crosses only between neighbouring cells (26-neighbourhood in 3D; with
    ``flat`` the route stays at one altitude, so the xy slice of the vertex layer nearest it,
    8-neighbourhood, which holds every nearest vertex of that altitude)."""
    from scipy import ndimage

    maybe_all = fld.values >= -fld.cell_half_diagonal
    if not flat:
        if fld.labels is None:
            fld.labels = ndimage.label(maybe_all, structure=np.ones((3, 3, 3), bool))[0]
        la, lb = fld.labels[fld.index(a)], fld.labels[fld.index(b)]
        return bool(la != 0 and la == lb)
    ka, ia, ja = fld.index(a)
    _, ib, jb = fld.index(b)
    labels = ndimage.label(maybe_all[ka], structure=np.ones((3, 3), bool))[0]
    la, lb = labels[ia, ja], labels[ib, jb]
    return bool(la != 0 and la == lb)
