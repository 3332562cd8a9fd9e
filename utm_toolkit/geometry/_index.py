"""The spatial index behind World's clearance queries: per-building arrays and culling.

Boxes (``is_box``, any rotation) and cylinders are evaluated analytically (:mod:`._kernels`),
vertical prisms (polygon footprints) exactly with shapely and the box kernel (:mod:`._prism`).
Meshes go through python-fcl (``BVHModel`` surface distance, which is unsigned, combined with
trimesh's watertight ``contains`` for the sign); cylinder segments use an FCL
capsule-cylinder distance (GJK) minus a 1e-5 relative tolerance, so it stays a lower bound.

Buildings are culled with a KD-tree over bounding spheres; culling only discards buildings
whose lower bound exceeds an exact distance already found, so results stay exact.
For points inside several overlapping buildings the (negative) value is the depth inside the
deepest single building.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ._fcl import _fcl_object, _fcl_segment
from ._kernels import _BOX, _CYL, _MESH, _PRISM, _sd_points, sd_segments_box
from ._prism import PrismArrays

if TYPE_CHECKING:  # pragma: no cover
    from .building import Building

#: Below this many buildings every pair is evaluated (no KD-tree).
_BRUTE_MAX = 160
#: Relative accuracy bound (m per m) subtracted from FCL's GJK distances (cylinders).
_GJK_TOL = 1e-5
#: Max number of (point, building) pairs evaluated at once (memory bound).
_CHUNK_PAIRS = 400_000


class _Index:
    """Per-building arrays for the analytic kernels plus a KD-tree of bounding spheres."""

    def __init__(self, buildings: Sequence[Building]) -> None:
        M = len(buildings)
        self.buildings = buildings
        self.M = M
        self.typ = np.full(M, _MESH, dtype=np.int8)
        self.c = np.zeros((M, 3))
        self.R = np.tile(np.eye(3), (M, 1, 1))
        self.e = np.zeros((M, 3))
        cs = np.zeros((M, 3))
        rs = np.zeros(M)
        self.prisms = PrismArrays(M)
        # boxes (what cities are made of) in bulk, the other shapes one by one
        box = np.fromiter((b.analytic_box for b in buildings), bool, M)
        if box.any():
            ib = np.flatnonzero(box)
            T = np.array([buildings[i].box_transform for i in ib.tolist()], float)
            self.typ[ib] = _BOX
            self.c[ib] = T[:, :3, 3]
            self.R[ib] = T[:, :3, :3]
            self.e[ib] = np.array([buildings[i].box_extents for i in ib.tolist()], float) / 2
            cs[ib], rs[ib] = self.c[ib], np.linalg.norm(self.e[ib], axis=1)
        for i, b in enumerate(buildings):
            if box[i]:
                continue
            if b.cylinder is not None and b.cylinder_transform is not None:
                self.typ[i] = _CYL
                self.c[i] = b.cylinder_transform[:3, 3]
                self.R[i] = b.cylinder_transform[:3, :3]
                r, L = b.cylinder
                self.e[i] = (r, r, L / 2)
                cs[i], rs[i] = self.c[i], math.hypot(r, L / 2)
            else:
                lo, hi = b.bounds
                cs[i], rs[i] = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
                if b.is_prism:
                    self.typ[i] = _PRISM
                    self.prisms.add(i, b.footprint, float(lo[2]), float(hi[2]))
        self.prisms.finish()
        self.sc, self.sr = cs, rs
        self.rmax = float(rs.max()) if M else 0.0
        self.tree = None
        if M > _BRUTE_MAX:
            from scipy.spatial import cKDTree

            self.tree = cKDTree(cs)
        self._fcl_objs: dict[int, Any] = {}

    # -------------------------------------------------------------- pair kernels
    def _fcl_obj(self, j: int) -> Any:
        if j not in self._fcl_objs:
            self._fcl_objs[j] = _fcl_object(self.buildings[j])
        return self._fcl_objs[j]

    def pair_points(self, P: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Signed distance of points P[k] to buildings J[k]."""
        out = np.empty(len(J))
        t = self.typ[J]
        prim = (t == _BOX) | (t == _CYL)
        if prim.any():
            Jp = J[prim]
            q = np.einsum("ki,kij->kj", P[prim] - self.c[Jp], self.R[Jp])
            out[prim] = _sd_points(q, self.e[Jp], self.typ[Jp])
        pr = t == _PRISM
        if pr.any():
            out[pr] = self.prisms.points(P[pr], J[pr])
        for k in np.flatnonzero(t == _MESH):
            out[k] = self._mesh_point(P[k], int(J[k]))
        return out

    def _mesh_point(self, p: np.ndarray, j: int) -> float:
        import fcl

        s = fcl.CollisionObject(fcl.Sphere(1e-12), fcl.Transform(p))
        req = fcl.DistanceRequest(enable_signed_distance=True)
        d = float(fcl.distance(self._fcl_obj(j), s, req, fcl.DistanceResult()))
        # A BVHModel is only a surface: the sign comes from the watertight inside test.
        if self.buildings[j].mesh.contains(p[None])[0]:
            return -abs(d)
        return max(d, 0.0)

    def pair_segments(self, A: np.ndarray, B: np.ndarray, J: np.ndarray) -> np.ndarray:
        """Exact signed distance of segments A[k]-B[k] to buildings J[k]."""
        out = np.empty(len(J))
        box = self.typ[J] == _BOX
        if box.any():
            Jb = J[box]
            a = np.einsum("ki,kij->kj", A[box] - self.c[Jb], self.R[Jb])
            d = np.einsum("ki,kij->kj", B[box] - A[box], self.R[Jb])
            out[box] = sd_segments_box(a, d, self.e[Jb])
        pr = self.typ[J] == _PRISM
        if pr.any():
            out[pr] = self.prisms.segments(A[pr], B[pr], J[pr])
        for k in np.flatnonzero(~box & ~pr):
            out[k] = self._fcl_segment(A[k], B[k], int(J[k]))
        return out

    def _fcl_segment(self, a: np.ndarray, b: np.ndarray, j: int) -> float:
        import fcl

        req = fcl.DistanceRequest(enable_signed_distance=True)
        d = float(fcl.distance(self._fcl_obj(j), _fcl_segment(a, b), req, fcl.DistanceResult()))
        if self.typ[j] == _MESH:
            if d <= 0:
                return min(d, 0.0)
            ends = self.buildings[j].mesh.contains(np.stack([a, b]))
            if ends.any():  # wholly inside the surface
                return -d
        else:
            # GJK may report a small positive distance for an endpoint inside; the
            # endpoints' exact values keep the result conservative.
            sd = self.pair_points(np.stack([a, b]), np.array([j, j]))
            # GJK converges to within ~1e-6 relative; subtracting a bound keeps the value a
            # lower bound of the true distance (what certification needs).
            d = min(d - _GJK_TOL * max(1.0, abs(d)), float(sd.min()))
        return d

    # -------------------------------------------------------------- candidate search
    def query(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        N = len(P)
        if self.M == 0:
            return np.full(N, math.inf), np.full(N, -1)
        if self.tree is None:
            d = np.empty(N)
            idx = np.empty(N, dtype=np.int64)
            step = max(1, _CHUNK_PAIRS // self.M)
            meshes = np.flatnonzero(self.typ == _MESH)
            prisms = np.flatnonzero(self.typ == _PRISM)
            for s in range(0, N, step):
                p = P[s:s + step]
                n = len(p)
                q = np.einsum("nmi,mij->nmj", p[:, None, :] - self.c[None], self.R)
                sd = _sd_points(q, self.e[None], self.typ[None])
                if len(prisms):
                    pp = np.repeat(p, len(prisms), axis=0)
                    jj = np.tile(prisms, n)
                    sd[:, prisms] = self.prisms.points(pp, jj).reshape(n, len(prisms))
                for j in meshes:
                    sd[:, j] = [self._mesh_point(x, int(j)) for x in p]
                k = sd.argmin(axis=1)
                idx[s:s + n] = k
                d[s:s + n] = sd[np.arange(n), k]
            return d, idx
        k = min(8, self.M)
        _, kn = self.tree.query(P, k=k)
        kn = kn.reshape(N, k)
        sd = self.pair_points(np.repeat(P, k, axis=0), kn.ravel()).reshape(N, k)
        a = sd.argmin(axis=1)
        ub = sd[np.arange(N), a]
        best_i = kn[np.arange(N), a]
        # Every building that could beat ub has its centre within ub + r_max.
        rad = np.maximum(ub + self.rmax, 0.0)
        lists = self.tree.query_ball_point(P, rad, return_sorted=False)
        cnt = np.fromiter((len(x) for x in lists), dtype=np.int64, count=N)
        if cnt.sum() == 0:
            return ub, best_i
        J = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if len(x)])
        owner = np.repeat(np.arange(N), cnt)
        # Drop buildings whose bounding-sphere lower bound already exceeds ub.
        lbnd = np.linalg.norm(P[owner] - self.sc[J], axis=1) - self.sr[J]
        keep = lbnd < ub[owner]
        J, owner = J[keep], owner[keep]
        d = ub.copy()
        bi = best_i.copy()
        for s in range(0, len(J), _CHUNK_PAIRS):
            jj, oo = J[s:s + _CHUNK_PAIRS], owner[s:s + _CHUNK_PAIRS]
            _fold_min(d, bi, oo, self.pair_points(P[oo], jj), jj)
        return d, bi

    def _split(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cut long segments into pieces (same union) so culling stays local."""
        L = np.linalg.norm(B - A, axis=1)
        piece = self.__dict__.get("_piece")
        if piece is None:
            piece = self.__dict__["_piece"] = \
                max(20.0, 4.0 * float(np.median(self.sr))) if self.M else math.inf
        n = np.maximum(1, np.ceil(L / piece)).astype(np.int64)
        owner = np.repeat(np.arange(len(A)), n)
        k = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        t0 = (k / n[owner])[:, None]
        t1 = ((k + 1) / n[owner])[:, None]
        D = B[owner] - A[owner]
        return A[owner] + t0 * D, A[owner] + t1 * D, owner

    def _segment_pairs(self, A: np.ndarray, B: np.ndarray, cutoff: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """Candidate (segment, building) pairs whose lower bound is below ``cutoff[s]``."""
        S = len(A)
        mid = (A + B) / 2
        half = np.linalg.norm(B - A, axis=1) / 2
        if self.tree is None:
            owner = np.repeat(np.arange(S), self.M)
            J = np.tile(np.arange(self.M), S)
            lbnd = np.linalg.norm(mid[owner] - self.sc[J], axis=1) - half[owner] - self.sr[J]
            keep = lbnd < cutoff[owner]
            return owner[keep], J[keep]
        rad = np.maximum(np.minimum(cutoff + half + self.rmax, 1e300), 0.0)
        lists = self.tree.query_ball_point(mid, rad, return_sorted=False)
        cnt = np.fromiter((len(x) for x in lists), dtype=np.int64, count=S)
        if cnt.sum() == 0:
            return np.zeros(0, np.int64), np.zeros(0, np.int64)
        J = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists if len(x)])
        owner = np.repeat(np.arange(S), cnt)
        lbnd = np.linalg.norm(mid[owner] - self.sc[J], axis=1) - half[owner] - self.sr[J]
        keep = lbnd < cutoff[owner]
        return owner[keep], J[keep]

    def segments(self, A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        S0 = len(A)
        if self.M == 0 or S0 == 0:
            return np.full(S0, math.inf), np.full(S0, -1)
        a, b, seg_owner = self._split(A, B)
        S = len(a)
        if self.tree is None:
            # Upper bound: the exact distance at the pieces' endpoints (cheap point queries).
            da = self.query(a)[0]
            db = self.query(b)[0]
            ub = np.minimum(da, db)
        else:
            # Upper bound: exact distance to the buildings nearest each piece's midpoint.
            k = min(4, self.M)
            _, kn = self.tree.query((a + b) / 2, k=k)
            kn = kn.reshape(S, k)
            v = self.pair_segments(np.repeat(a, k, 0), np.repeat(b, k, 0), kn.ravel()).reshape(S, k)
            ub = v.min(axis=1)
        owner, J = self._segment_pairs(a, b, np.where(np.isfinite(ub), ub + 1e-9, ub))
        d = np.full(S, math.inf)
        bi = np.full(S, -1, dtype=np.int64)
        if self.tree is not None:
            d = ub.copy()
            bi = kn[np.arange(S), v.argmin(axis=1)]
        for s in range(0, len(J), _CHUNK_PAIRS):
            jj, oo = J[s:s + _CHUNK_PAIRS], owner[s:s + _CHUNK_PAIRS]
            _fold_min(d, bi, oo, self.pair_segments(a[oo], b[oo], jj), jj)
        # Back from pieces to the caller's segments.
        out = np.full(S0, math.inf)
        outi = np.full(S0, -1, dtype=np.int64)
        order = np.lexsort((d, seg_owner))
        so = seg_owner[order]
        first = np.r_[True, so[1:] != so[:-1]]
        out[so[first]] = d[order][first]
        outi[so[first]] = bi[order][first]
        return out, outi

    def segments_below(self, A: np.ndarray, B: np.ndarray, cutoff: float) -> np.ndarray:
        """Whether each segment comes closer than ``cutoff`` (m, signed distance) to some
        building: the exact kernels on the pairs the culling cannot rule out at that
        distance only, so far fewer pairs than :meth:`segments` needs for the minimum."""
        S0 = len(A)
        out = np.zeros(S0, dtype=bool)
        if self.M == 0 or S0 == 0:
            return out
        a, b, seg_owner = self._split(A, B)
        owner, J = self._segment_pairs(a, b, np.full(len(a), float(cutoff)))
        if len(J):
            # tighter than the pieces' bounding spheres: the distance from the segment
            # itself to the building's bounding sphere
            pa, ab = a[owner], b[owner] - a[owner]
            t = np.clip(((self.sc[J] - pa) * ab).sum(axis=1)
                        / np.maximum((ab * ab).sum(axis=1), 1e-300), 0.0, 1.0)
            near = np.linalg.norm(pa + t[:, None] * ab - self.sc[J], axis=1) - self.sr[J]
            keep = near < cutoff
            owner, J = owner[keep], J[keep]
        for s in range(0, len(J), _CHUNK_PAIRS):
            jj, oo = J[s:s + _CHUNK_PAIRS], owner[s:s + _CHUNK_PAIRS]
            hit = self.pair_segments(a[oo], b[oo], jj) < cutoff
            out[seg_owner[oo[hit]]] = True
        return out

    def per_building(self, A: np.ndarray, B: np.ndarray, cutoff: float) -> np.ndarray:
        res = np.full(self.M, math.inf)
        if self.M == 0 or len(A) == 0:
            return res
        a, b, _ = self._split(A, B)
        owner, J = self._segment_pairs(a, b, np.full(len(a), cutoff))
        for s in range(0, len(J), _CHUNK_PAIRS):
            jj, oo = J[s:s + _CHUNK_PAIRS], owner[s:s + _CHUNK_PAIRS]
            vals = self.pair_segments(a[oo], b[oo], jj)
            np.minimum.at(res, jj, vals)
        return res


def _fold_min(d: np.ndarray, bi: np.ndarray, owner: np.ndarray, vals: np.ndarray,
              idx: np.ndarray) -> None:
    """In place: ``d[o] = min(d[o], vals over pairs of owner o)``, ``bi[o]`` the building of
    that minimum (pairs = (owner, building idx, value))."""
    order = np.lexsort((vals, owner))
    oo_s, v_s, jj_s = owner[order], vals[order], idx[order]
    first = np.r_[True, oo_s[1:] != oo_s[:-1]]
    o1, v1, j1 = oo_s[first], v_s[first], jj_s[first]
    better = v1 < d[o1]
    d[o1[better]] = v1[better]
    bi[o1[better]] = j1[better]
