"""Exact distances to vertical prisms: a polygon footprint F (holes and several parts allowed)
extruded between z0 and z1.

A prism is the product of F (in x, y) and [z0, z1] (in z), two orthogonal subspaces, so the
distance of an outside point p to it is ``sqrt(dF(p_xy)^2 + gap_z(p_z)^2)`` with dF the 2D
distance to F (0 inside) and gap_z the distance to the interval; inside, the signed distance is
``max(-dB(p_xy), z0 - z, z - z1)`` with dB the distance to F's boundary. shapely (GEOS) gives
dF and dB exactly.

For a segment s(t), t in [0, 1], the squared distance is min over t of dF^2 + gap^2. Where
s_xy(t) is outside F, dF is the distance to the nearest boundary edge, so that part is the
distance from s to the nearest *wall* (edge x [z0, z1], a rectangle: the exact box-segment
kernel with zero thickness). Where s_xy(t) is inside F, it is the z gap alone, minimised over
the sub-intervals of t that shapely's intersection of the 2D segment with F returns. Each of
the two families is >= the true distance and the true minimum is attained in one of them, so
their minimum is exact (a 1e-9 m guard keeps rounding of the interval ends on the low side).
A segment that enters the prism gets a value <= 0: the sign is exact, the depth inside is the
deepest of the endpoints and samples along the inside pieces (an estimate, not a bound).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._kernels import sd_segments_box

#: Subtracted from positive inside-interval gaps (m) so rounding never over-estimates.
_GUARD_M = 1e-9
#: Samples per inside piece for the depth of a segment that enters a prism.
_DEPTH_SAMPLES = 17


class PrismArrays:
    """Footprints, z ranges and wall edges of the prisms of an index (by building index)."""

    def __init__(self, M: int) -> None:
        self.fp = np.full(M, None, dtype=object)
        self.fpb = np.full(M, None, dtype=object)
        self.z0 = np.zeros(M)
        self.z1 = np.zeros(M)
        self.e_start = np.zeros(M, dtype=np.int64)
        self.e_n = np.zeros(M, dtype=np.int64)
        self._ea: list[np.ndarray] = []
        self._eb: list[np.ndarray] = []
        self._n = 0
        self.ea = np.zeros((0, 2))
        self.eb = np.zeros((0, 2))

    def add(self, i: int, footprint: Any, z0: float, z1: float) -> None:
        import shapely

        from .building import polygons_of

        self.fp[i] = footprint
        self.fpb[i] = footprint.boundary
        shapely.prepare(footprint)
        self.z0[i], self.z1[i] = z0, z1
        start = self._n
        for poly in polygons_of(footprint):
            for ring in (poly.exterior, *poly.interiors):
                c = np.asarray(ring.coords, float)[:, :2]
                a, b = c[:-1], c[1:]
                keep = np.hypot(*(b - a).T) > 1e-12
                self._ea.append(a[keep])
                self._eb.append(b[keep])
                self._n += int(keep.sum())
        self.e_start[i], self.e_n[i] = start, self._n - start

    def finish(self) -> None:
        if self._ea:
            self.ea = np.concatenate(self._ea)
            self.eb = np.concatenate(self._eb)
        self._ea, self._eb = [], []

    # ------------------------------------------------------------------ points
    def points(self, P: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Signed distance (m) of points P[k] (k, 3) to prisms J[k]."""
        import shapely

        if len(J) == 0:
            return np.zeros(0)
        pts = shapely.points(P[:, 0], P[:, 1])
        dF = shapely.distance(self.fp[J], pts)
        dz = np.maximum(self.z0[J] - P[:, 2], P[:, 2] - self.z1[J])
        out = np.sqrt(dF * dF + np.maximum(dz, 0.0) ** 2)
        ins = (dF <= 0.0) & (dz <= 0.0)
        if ins.any():
            dB = shapely.distance(self.fpb[J[ins]], pts[ins])
            out[ins] = np.maximum(-dB, dz[ins])
        return out

    # ------------------------------------------------------------------ segments
    def segments(self, A: np.ndarray, B: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Exact signed minimum distance (m) of segments A[k]-B[k] to prisms J[k] (see the
        module docstring for the value inside)."""
        K = len(J)
        if K == 0:
            return np.zeros(0)
        out = np.minimum(self._walls(A, B, J), self._inside(A, B, J)[0])
        hit = np.flatnonzero(out <= 0.0)
        if len(hit):
            out[hit] = np.minimum(0.0, self._depth(A[hit], B[hit], J[hit]))
        return out

    def _walls(self, A: np.ndarray, B: np.ndarray, J: np.ndarray) -> np.ndarray:
        K = len(J)
        cnt = self.e_n[J]
        owner = np.repeat(np.arange(K), cnt)
        first = np.cumsum(cnt) - cnt
        eidx = np.repeat(self.e_start[J] - first, cnt) + np.arange(int(cnt.sum()))
        ea, eb = self.ea[eidx], self.eb[eidx]
        z0, z1 = self.z0[J][owner], self.z1[J][owner]
        dv = eb - ea
        L = np.hypot(dv[:, 0], dv[:, 1])
        ux = dv / L[:, None]
        uy = np.column_stack([-ux[:, 1], ux[:, 0]])
        cxy = (ea + eb) / 2
        cz = (z0 + z1) / 2
        rel = A[owner] - np.column_stack([cxy, cz])
        d = B[owner] - A[owner]
        a_loc = np.column_stack([(rel[:, :2] * ux).sum(1), (rel[:, :2] * uy).sum(1), rel[:, 2]])
        d_loc = np.column_stack([(d[:, :2] * ux).sum(1), (d[:, :2] * uy).sum(1), d[:, 2]])
        e = np.column_stack([L / 2, np.zeros(len(L)), (z1 - z0) / 2])
        wall = sd_segments_box(a_loc, d_loc, e) if len(L) else np.zeros(0)
        out = np.full(K, np.inf)
        np.minimum.at(out, owner, wall)
        return out

    def _inside(self, A: np.ndarray, B: np.ndarray, J: np.ndarray
                ) -> tuple[np.ndarray, list[tuple[int, float, float]]]:
        """Per pair, the smallest z gap (m) over the parts of the segment whose ground point
        lies in the footprint (inf when none, 0 when it enters the prism), and those parts
        as (pair, t0, t1)."""
        import shapely

        K = len(J)
        out = np.full(K, np.inf)
        a2, D = A[:, :2], B[:, :2] - A[:, :2]
        L2 = (D * D).sum(1)
        vert = 1e-24 * np.maximum(1.0, (a2 * a2).sum(1)) >= L2
        pieces: list[tuple[int, float, float]] = []
        kk: list[np.ndarray] = []
        t0s: list[np.ndarray] = []
        t1s: list[np.ndarray] = []
        if vert.any():
            iv = np.flatnonzero(vert)
            cov = shapely.covers(self.fp[J[iv]], shapely.points(a2[iv]))
            kk.append(iv[cov])
            t0s.append(np.zeros(int(cov.sum())))
            t1s.append(np.ones(int(cov.sum())))
        nv = np.flatnonzero(~vert)
        if len(nv):
            lines = shapely.linestrings(np.stack([a2[nv], B[nv, :2]], axis=1))
            inter = shapely.intersection(lines, self.fp[J[nv]])
            parts, pidx = shapely.get_parts(inter, return_index=True)
            if len(parts):
                coords, cidx = shapely.get_coordinates(parts, return_index=True)
                pair = nv[pidx[cidx]]
                t = ((coords - a2[pair]) * D[pair]).sum(1) / L2[pair]
                t = np.clip(t, 0.0, 1.0)
                tmin = np.full(len(parts), np.inf)
                tmax = np.full(len(parts), -np.inf)
                np.minimum.at(tmin, cidx, t)
                np.maximum.at(tmax, cidx, t)
                ok = np.isfinite(tmin)
                kk.append(nv[pidx[ok]])
                t0s.append(tmin[ok])
                t1s.append(tmax[ok])
        if not kk:
            return out, pieces
        k = np.concatenate(kk)
        t0, t1 = np.concatenate(t0s), np.concatenate(t1s)
        za = A[k, 2] + t0 * (B[k, 2] - A[k, 2])
        zb = A[k, 2] + t1 * (B[k, 2] - A[k, 2])
        zlo, zhi = np.minimum(za, zb), np.maximum(za, zb)
        gap = np.maximum(np.maximum(self.z0[J[k]] - zhi, zlo - self.z1[J[k]]), 0.0)
        gap = np.where(gap > 0, np.maximum(gap - _GUARD_M, 0.0), 0.0)
        np.minimum.at(out, k, gap)
        pieces = list(zip(k.tolist(), t0.tolist(), t1.tolist(), strict=True))
        return out, pieces

    def _depth(self, A: np.ndarray, B: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Deepest signed distance of the endpoints and samples of the inside pieces."""
        _, pieces = self._inside(A, B, J)
        ts: list[np.ndarray] = [np.zeros(len(J)), np.ones(len(J))]
        ks: list[np.ndarray] = [np.arange(len(J)), np.arange(len(J))]
        for pair, t0, t1 in pieces:
            ts.append(np.linspace(t0, t1, _DEPTH_SAMPLES))
            ks.append(np.full(_DEPTH_SAMPLES, pair))
        t = np.concatenate(ts)
        kk = np.concatenate(ks)
        P = A[kk] + t[:, None] * (B[kk] - A[kk])
        v = self.points(P, J[kk])
        out = np.full(len(J), np.inf)
        np.minimum.at(out, kk, v)
        return out

