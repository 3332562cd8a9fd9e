"""World: buildings as trimesh meshes with a kind, bounds, flight levels; FCL clearance queries.

CONTRACT (shared by planners, sim, viz, compare; keep these names and meanings):

- ``Building(name, kind, mesh, is_box=False, box_extents=None, box_transform=None)``:
  ``mesh`` a watertight ``trimesh.Trimesh`` in world metres; ``kind`` a tag a regulation
  refers to (``"building"``, ``"helipad"``, ``"airport"``, ``"crowd"``, ...);
  ``top_m`` the highest z of the mesh.
- ``World(buildings, bounds, levels=(), source="")``: ``bounds`` is
  ``(xmin, ymin, zmin, xmax, ymax, zmax)`` in metres (zmax = flight ceiling);
  ``levels`` the flight-level altitudes (m).
- ``world.distance(points)``: (N, 3) -> (N,) signed 3D distance (m) to the nearest building
  surface, negative inside a building.
- ``world.nearest(point)``: ``(distance_m, building_index)``.
- ``world.segment_clearance(a, b)``: exact minimum distance (m) of the straight segment a-b to
  every building (not sampled), <= 0 when it touches or enters one.
- ``world.route_clearance(waypoints)``: minimum over the route's segments (m).
- ``world.building_margins(margin_m, regulation=None)``: per-building margin array (m).

How the queries are computed
----------------------------
Boxes (``is_box``, any rotation) and cylinders are evaluated analytically and vectorised in
numpy: the signed distance of a point to a box is the textbook exact formula; the distance of
a segment to a box is minimised exactly, because the squared outside distance along the
segment is a convex piecewise quadratic whose pieces are delimited by the segment's crossings
of the six face planes (each piece is minimised in closed form), and inside the box the
signed distance is a maximum of six affine functions of the segment parameter (minimised at
an endpoint or a pairwise crossing). Meshes go through python-fcl (``BVHModel`` surface
distance, which is unsigned, combined with trimesh's watertight ``contains`` for the sign);
cylinder segments use an FCL capsule-cylinder distance (GJK) minus a 1e-5 relative
tolerance, so it stays a lower bound. The same buildings are
also available as one FCL collision manager (:meth:`World.fcl_manager`), which the tests use
as the independent reference for the analytic path.

Buildings are culled with a KD-tree over bounding spheres; culling only discards buildings
whose lower bound exceeds an exact distance already found, so results stay exact.
For points inside several overlapping buildings the (negative) value is the depth inside the
deepest single building.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError, WorldError

if TYPE_CHECKING:  # pragma: no cover
    import trimesh

    from .grid import OccupancyGrid

#: The 400 ft ceiling of the regulations (m).
CEILING_M = 400 * 0.3048
#: The paper's flight levels (m).
PAPER_LEVELS = tuple(float(h) for h in range(55, 116, 10))

_BOX, _CYL, _MESH = 0, 1, 2
#: Below this many buildings every pair is evaluated (no KD-tree).
_BRUTE_MAX = 160
#: Relative accuracy bound (m per m) subtracted from FCL's GJK distances (cylinders).
_GJK_TOL = 1e-5
#: Max number of (point, building) pairs evaluated at once (memory bound).
_CHUNK_PAIRS = 400_000


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Rotation of Gazebo/ROS fixed-axis roll-pitch-yaw (rad): ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def pose_matrix(xyz: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 homogeneous transform from a position (m) and roll-pitch-yaw (rad)."""
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(*(float(v) for v in rpy))
    T[:3, 3] = [float(v) for v in xyz]
    return T


@dataclass(eq=False)
class Building:
    """One obstacle: a watertight mesh in world coordinates (m) with a regulation kind.

    ``box_extents`` are the full side lengths (m) of a box building and ``box_transform`` the
    4x4 pose of its centre. ``cylinder`` is ``(radius_m, length_m)`` of a cylinder building
    (axis = local z) posed by ``cylinder_transform``.
    """

    name: str
    kind: str
    mesh: trimesh.Trimesh
    is_box: bool = False
    box_extents: tuple[float, float, float] | None = None
    box_transform: np.ndarray | None = None
    cylinder: tuple[float, float] | None = None
    cylinder_transform: np.ndarray | None = None

    @property
    def top_m(self) -> float:
        return float(self.mesh.bounds[1][2])

    @property
    def footprint_area_m2(self) -> float:
        """Area (m^2) of the building's footprint (its mesh projected on the ground)."""
        if self.is_box and self.box_extents is not None and self.box_transform is not None:
            R = self.box_transform[:3, :3]
            if abs(abs(R[2, 2]) - 1.0) < 1e-9:
                return float(self.box_extents[0] * self.box_extents[1])
        if (self.cylinder is not None and self.cylinder_transform is not None
                and abs(abs(self.cylinder_transform[2, 2]) - 1.0) < 1e-9):
            return math.pi * self.cylinder[0] ** 2
        from shapely.geometry import MultiPoint

        return float(MultiPoint(self.mesh.vertices[:, :2]).convex_hull.area)

    # ------------------------------------------------------------------ constructors
    @staticmethod
    def box(
        name: str, size: Sequence[float], center: Sequence[float],
        rpy: Sequence[float] = (0.0, 0.0, 0.0), kind: str = "building",
        transform: np.ndarray | None = None,
    ) -> Building:
        """A box building of full side lengths ``size`` (m) centred at ``center`` (m),
        rotated by roll-pitch-yaw ``rpy`` (rad), or posed by a 4x4 ``transform``."""
        import trimesh

        ext = _check_sizes(size, 3, f"box {name!r}")
        T = pose_matrix(center, rpy) if transform is None else np.asarray(transform, float)
        _check_transform(T, f"box {name!r}")
        mesh = trimesh.creation.box(extents=ext, transform=T)
        return Building(name, kind, mesh, True, (ext[0], ext[1], ext[2]), T)

    @staticmethod
    def cylinder_building(
        name: str, radius: float, length: float, center: Sequence[float],
        rpy: Sequence[float] = (0.0, 0.0, 0.0), kind: str = "building",
        transform: np.ndarray | None = None,
    ) -> Building:
        """A cylinder of ``radius`` and ``length`` (m), axis along its local z."""
        import trimesh

        r, L = _check_sizes((radius, length), 2, f"cylinder {name!r}")
        T = pose_matrix(center, rpy) if transform is None else np.asarray(transform, float)
        _check_transform(T, f"cylinder {name!r}")
        mesh = trimesh.creation.cylinder(radius=r, height=L, sections=48, transform=T)
        return Building(name, kind, mesh, cylinder=(r, L), cylinder_transform=T)

    @staticmethod
    def from_mesh(name: str, mesh: trimesh.Trimesh, kind: str = "building") -> Building:
        """A mesh building; the mesh must be watertight (its inside must be defined)."""
        v = np.asarray(mesh.vertices, float)
        if len(v) == 0 or len(mesh.faces) == 0:
            raise WorldError(f"mesh {name!r} has no triangles")
        if not np.isfinite(v).all():
            raise WorldError(f"mesh {name!r} has NaN or infinite vertices")
        if not mesh.is_watertight:
            raise WorldError(
                f"mesh {name!r} is not watertight; a closed surface is needed to tell inside "
                "from outside"
            )
        if mesh.volume < 0:
            mesh = mesh.copy()
            mesh.invert()
        return Building(name, kind, mesh)

    @staticmethod
    def prism(
        name: str, footprint: Sequence[Sequence[float]], height: float, base: float = 0.0,
        kind: str = "building",
    ) -> Building:
        """A vertical prism: polygon ``footprint`` [(x, y), ...] (m) extruded from ``base`` to
        ``base + height`` (m). A rectangle aligned with the axes becomes a box."""
        import trimesh
        from shapely.geometry import Polygon

        pts = np.asarray(footprint, float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all():
            raise WorldError(f"prism {name!r}: footprint must be >= 3 finite (x, y) points")
        (h,) = _check_sizes((height,), 1, f"prism {name!r}")
        poly = Polygon(pts)
        if not poly.is_valid or poly.area <= 0:
            raise WorldError(f"prism {name!r}: footprint is not a simple polygon of area > 0")
        x0, y0, x1, y1 = poly.bounds
        if abs(poly.area - (x1 - x0) * (y1 - y0)) < 1e-9 * max(1.0, poly.area):
            return Building.box(
                name, (x1 - x0, y1 - y0, h), ((x0 + x1) / 2, (y0 + y1) / 2, base + h / 2),
                kind=kind,
            )
        mesh = trimesh.creation.extrude_polygon(poly, h)
        mesh.apply_translation((0, 0, base))
        return Building.from_mesh(name, mesh, kind)


def _check_sizes(size: Sequence[float], n: int, what: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in size)
    except (TypeError, ValueError):
        raise WorldError(f"{what}: size {size!r} is not {n} numbers") from None
    if len(vals) != n:
        raise WorldError(f"{what}: size {size!r} has {len(vals)} values, expected {n}")
    if not all(math.isfinite(v) and v > 0 for v in vals):
        raise WorldError(f"{what}: sizes must be finite and > 0 m, got {list(vals)}")
    return vals


def _check_transform(T: np.ndarray, what: str) -> None:
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise WorldError(f"{what}: pose must be finite (got NaN or infinite values)")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
        raise WorldError(f"{what}: pose rotation is not orthonormal")


# ============================================================================ analytic kernels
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


# ============================================================================ the world
@dataclass(eq=False)
class World:
    """Buildings plus bounds and flight levels; see the module docstring for the contract."""

    buildings: list[Building]
    bounds: tuple[float, float, float, float, float, float]
    levels: tuple[float, ...] = ()
    source: str = ""
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        b = tuple(float(v) for v in self.bounds)
        if len(b) != 6 or not all(math.isfinite(v) for v in b) or not (
            b[0] < b[3] and b[1] < b[4] and b[2] < b[5]
        ):
            raise WorldError(
                f"{self.source or 'world'}: bounds must be finite (xmin, ymin, zmin, xmax, "
                f"ymax, zmax) with min < max, got {self.bounds}"
            )
        self.bounds = b  # type: ignore[assignment]
        self.levels = tuple(float(v) for v in self.levels)
        self.buildings = list(self.buildings)
        self._idx: _Index | None = None
        self._fcl: Any = None

    # ------------------------------------------------------------------ constructors
    @staticmethod
    def from_boxes(
        boxes: Iterable[Sequence[float] | dict[str, Any] | Building],
        bounds: Sequence[float] | None = None,
        levels: Sequence[float] = (),
        source: str = "boxes",
        kind: str = "building",
    ) -> World:
        """A world of boxes, for tests and scripts.

        Each item is a :class:`Building`, an axis-aligned ``(xmin, ymin, zmin, xmax, ymax,
        zmax)`` tuple (m), or a dict ``{"size": (sx, sy, sz), "center": (x, y, z), "rpy":
        (r, p, y), "kind": ..., "name": ...}`` (rotated box; sizes m, angles rad).
        ``bounds`` default to the buildings' extent on the ground, up to the 400 ft ceiling.
        """
        out: list[Building] = []
        for i, item in enumerate(boxes):
            if isinstance(item, Building):
                out.append(item)
            elif isinstance(item, dict):
                out.append(Building.box(
                    str(item.get("name", f"box_{i}")), item["size"], item["center"],
                    item.get("rpy", (0.0, 0.0, 0.0)), str(item.get("kind", kind)),
                ))
            else:
                v = [float(x) for x in item]
                if len(v) != 6:
                    raise InputError(f"box {i}: expected (xmin, ymin, zmin, xmax, ymax, zmax)")
                size = (v[3] - v[0], v[4] - v[1], v[5] - v[2])
                ctr = ((v[0] + v[3]) / 2, (v[1] + v[4]) / 2, (v[2] + v[5]) / 2)
                out.append(Building.box(f"box_{i}", size, ctr, kind=kind))
        return World(out, default_bounds(out) if bounds is None else tuple(bounds),  # type: ignore[arg-type]
                     tuple(levels), source)

    # ------------------------------------------------------------------ summaries
    def __len__(self) -> int:
        return len(self.buildings)

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(b.kind for b in self.buildings)

    def info(self) -> dict[str, Any]:
        """A JSON-able summary: counts, bounds, heights (m), footprint area (m^2), kinds."""
        tops = np.array([b.top_m for b in self.buildings]) if self.buildings else np.zeros(0)
        kinds: dict[str, int] = {}
        for b in self.buildings:
            kinds[b.kind] = kinds.get(b.kind, 0) + 1
        area = float(sum(b.footprint_area_m2 for b in self.buildings))
        xmin, ymin, _, xmax, ymax, _ = self.bounds
        return {
            "source": self.source,
            "buildings": len(self.buildings),
            "boxes": sum(1 for b in self.buildings if b.is_box),
            "kinds": kinds,
            "bounds": list(self.bounds),
            "levels": list(self.levels),
            "height_min_m": float(tops.min()) if len(tops) else None,
            "height_max_m": float(tops.max()) if len(tops) else None,
            "height_mean_m": float(tops.mean()) if len(tops) else None,
            "footprint_area_m2": area,
            "area_m2": float((xmax - xmin) * (ymax - ymin)),
            "built_fraction": area / float((xmax - xmin) * (ymax - ymin)),
        }

    # ------------------------------------------------------------------ queries
    def _index(self) -> _Index:
        if self._idx is None:
            self._idx = _Index(self.buildings)
        return self._idx

    def distance(self, points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Signed 3D distance (m) of each point (N, 3) to the nearest building surface,
        negative inside a building; ``inf`` in a world without buildings."""
        return self._index().query(_as_points(points))[0]

    def nearest(self, point: Sequence[float]) -> tuple[float, int]:
        """``(signed distance_m, building_index)`` of the building nearest ``point`` (-1 if
        there are none)."""
        d, i = self._index().query(_as_points(point))
        return float(d[0]), int(i[0])

    def segments_clearance(
        self, a: np.ndarray, b: np.ndarray, return_index: bool = False,
    ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
        """Exact signed minimum distance (m) of each segment ``a[k]-b[k]`` ((S, 3) arrays) to
        the buildings; optionally also the index of the building attaining it."""
        A, B = _as_points(a), _as_points(b)
        if A.shape != B.shape:
            raise InputError(f"segment endpoints have shapes {A.shape} and {B.shape}")
        d, i = self._index().segments(A, B)
        return (d, i) if return_index else d

    def segment_clearance(self, a: Sequence[float], b: Sequence[float]) -> float:
        """Exact minimum distance (m) of the straight segment a-b to every building (not
        sampled); <= 0 when it touches or enters one."""
        A, B = np.asarray(a, float)[None], np.asarray(b, float)[None]
        return float(self.segments_clearance(A, B)[0])  # type: ignore[index]

    def route_clearance(self, waypoints: np.ndarray | Sequence[Sequence[float]]) -> float:
        """Minimum over the route's segments (m); a single waypoint is a point query."""
        p = _as_points(waypoints)
        if len(p) == 0:
            return math.inf
        if len(p) == 1:
            return float(self.distance(p)[0])
        return float(np.min(self.segments_clearance(p[:-1], p[1:])))  # type: ignore[arg-type]

    def route_building_clearance(
        self, waypoints: np.ndarray | Sequence[Sequence[float]], cutoff_m: float = math.inf,
    ) -> np.ndarray:
        """Per building (M,), the exact minimum distance (m) of the route to it; buildings
        farther than ``cutoff_m`` from the whole route may be reported as ``inf``."""
        p = _as_points(waypoints)
        if len(p) == 1:
            p = np.vstack([p, p])
        return self._index().per_building(p[:-1], p[1:], float(cutoff_m))

    def building_margins(
        self, margin_m: float, regulation: Any = None, altitude_m: float | None = None,
    ) -> np.ndarray:
        """Per-building margin (m): ``margin_m`` for every building, or with a regulation
        profile (name, path or :class:`~utm_toolkit.geometry.regulations.Profile`) the larger
        of ``margin_m`` and the profile's distance for the building's kind.

        The profile's altitude bands are resolved at ``altitude_m``, or (default) as the
        largest distance over the world's altitude range ``[zmin, zmax]`` (conservative).
        """
        m = float(margin_m)
        if not math.isfinite(m) or m < 0:
            raise InputError(f"margin {margin_m!r} must be a finite number of metres >= 0")
        out = np.full(len(self.buildings), m)
        if regulation is None:
            return out
        from .regulations import get_profile

        prof = get_profile(regulation)
        cache: dict[str, float] = {}
        for i, b in enumerate(self.buildings):
            if b.kind not in cache:
                if altitude_m is None:
                    cache[b.kind] = prof.max_margin(b.kind, self.bounds[2], self.bounds[5])
                else:
                    cache[b.kind] = prof.margin_for(b.kind, altitude_m)
            out[i] = max(m, cache[b.kind])
        return out

    # ------------------------------------------------------------------ FCL
    def fcl_manager(self) -> Any:
        """One python-fcl ``DynamicAABBTreeCollisionManager`` over all buildings (``fcl.Box``
        for boxes, ``fcl.Cylinder`` for cylinders, ``BVHModel`` for meshes); each object's
        user data is its building index."""
        if self._fcl is None:
            import fcl

            objs = [_fcl_object(b) for b in self.buildings]
            mgr = fcl.DynamicAABBTreeCollisionManager()
            if objs:
                mgr.registerObjects(objs)
                mgr.setup()
            self._fcl = (mgr, objs)
        return self._fcl[0]

    def fcl_objects(self) -> list[Any]:
        """The FCL collision objects, one per building, in building order."""
        self.fcl_manager()
        return list(self._fcl[1])

    def distance_fcl(self, points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """Signed point distances computed by FCL alone (slow reference path)."""
        import fcl

        P = _as_points(points)
        objs = self.fcl_objects()
        out = np.full(len(P), math.inf)
        req = fcl.DistanceRequest(enable_signed_distance=True)
        for n, p in enumerate(P):
            s = fcl.CollisionObject(fcl.Sphere(1e-12), fcl.Transform(p))
            for b, o in zip(self.buildings, objs, strict=True):
                d = fcl.distance(o, s, req, fcl.DistanceResult())
                if not (b.is_box or b.cylinder is not None) and b.mesh.contains(p[None])[0]:
                    d = -abs(d)
                out[n] = min(out[n], d)
        return out

    def segment_clearance_fcl(self, a: Sequence[float], b: Sequence[float]) -> float:
        """Segment distance computed by FCL alone (capsule of radius ~0; slow reference)."""
        import fcl

        seg = _fcl_segment(np.asarray(a, float), np.asarray(b, float))
        req = fcl.DistanceRequest(enable_signed_distance=True)
        return float(min(
            (fcl.distance(o, seg, req, fcl.DistanceResult()) for o in self.fcl_objects()),
            default=math.inf,
        ))

    # ------------------------------------------------------------------ derived worlds
    def subset(self, indices: Sequence[int]) -> World:
        """A world with only the given buildings (same bounds and levels)."""
        return World([self.buildings[i] for i in indices], self.bounds, self.levels,
                     self.source, dict(self.meta))


def no_fly_columns(world: World, indices: Sequence[int]) -> World:
    """The buildings ``indices`` as columns from their base up to the world's ceiling (what a
    no-fly zone forbids: overflying it). Upright boxes stay boxes; other shapes become
    prisms of their ground projection's convex hull (a superset)."""
    from shapely.geometry import MultiPoint

    zmax = world.bounds[5]
    out: list[Building] = []
    for i in indices:
        b = world.buildings[int(i)]
        lo, hi = b.mesh.bounds
        height = max(zmax, float(hi[2])) - float(lo[2])
        T = b.box_transform
        if b.is_box and T is not None and b.box_extents is not None and abs(T[2, 2]) > 1 - 1e-12:
            T2 = T.copy()
            T2[2, 3] = float(lo[2]) + height / 2
            out.append(Building.box(b.name, (b.box_extents[0], b.box_extents[1], height),
                                    (0, 0, 0), kind=b.kind, transform=T2))
        else:
            hull = MultiPoint(b.mesh.vertices[:, :2]).convex_hull
            out.append(Building.prism(b.name, list(hull.exterior.coords)[:-1], height,
                                      float(lo[2]), b.kind))
    return World(out, world.bounds, world.levels, world.source)


def default_bounds(buildings: Sequence[Building], pad_m: float = 0.0,
                   zmax: float = CEILING_M) -> tuple[float, float, float, float, float, float]:
    """The buildings' ground extent (padded by ``pad_m``) from z = 0 to the ceiling."""
    if not buildings:
        return (-1.0, -1.0, 0.0, 1.0, 1.0, zmax)
    lo = np.min([b.mesh.bounds[0] for b in buildings], axis=0)
    hi = np.max([b.mesh.bounds[1] for b in buildings], axis=0)
    return (float(lo[0] - pad_m), float(lo[1] - pad_m), 0.0,
            float(hi[0] + pad_m), float(hi[1] + pad_m), float(zmax))


def _as_points(points: Any) -> np.ndarray:
    try:
        P = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"points {points!r} are not numeric") from None
    if P.ndim == 1:
        P = P[None]
    if P.ndim != 2 or P.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {P.shape}")
    if not np.isfinite(P).all():
        raise InputError("points contain NaN or infinite coordinates")
    return P


def _fcl_object(b: Building) -> Any:
    import fcl

    if b.is_box and b.box_extents is not None and b.box_transform is not None:
        T = b.box_transform
        return fcl.CollisionObject(fcl.Box(*b.box_extents), fcl.Transform(T[:3, :3], T[:3, 3]))
    if b.cylinder is not None and b.cylinder_transform is not None:
        T = b.cylinder_transform
        return fcl.CollisionObject(fcl.Cylinder(*b.cylinder), fcl.Transform(T[:3, :3], T[:3, 3]))
    bvh = fcl.BVHModel()
    bvh.beginModel(len(b.mesh.vertices), len(b.mesh.faces))
    bvh.addSubModel(np.asarray(b.mesh.vertices, float), np.asarray(b.mesh.faces, np.int32))
    bvh.endModel()
    return fcl.CollisionObject(bvh, fcl.Transform())


def _fcl_segment(a: np.ndarray, b: np.ndarray) -> Any:
    """An FCL capsule of radius ~0 along a-b (a segment FCL can measure against)."""
    import fcl

    d = b - a
    L = float(np.linalg.norm(d))
    if L < 1e-12:
        return fcl.CollisionObject(fcl.Sphere(1e-12), fcl.Transform(a))
    z = d / L
    # Any rotation taking local z to d.
    h = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
    x = np.cross(h, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    return fcl.CollisionObject(fcl.Capsule(1e-12, L), fcl.Transform(R, (a + b) / 2))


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
        for i, b in enumerate(buildings):
            if b.is_box and b.box_extents is not None and b.box_transform is not None:
                self.typ[i] = _BOX
                self.c[i] = b.box_transform[:3, 3]
                self.R[i] = b.box_transform[:3, :3]
                self.e[i] = np.asarray(b.box_extents) / 2
                cs[i], rs[i] = self.c[i], float(np.linalg.norm(self.e[i]))
            elif b.cylinder is not None and b.cylinder_transform is not None:
                self.typ[i] = _CYL
                self.c[i] = b.cylinder_transform[:3, 3]
                self.R[i] = b.cylinder_transform[:3, :3]
                r, L = b.cylinder
                self.e[i] = (r, r, L / 2)
                cs[i], rs[i] = self.c[i], math.hypot(r, L / 2)
            else:
                lo, hi = b.mesh.bounds
                cs[i], rs[i] = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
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
        prim = self.typ[J] != _MESH
        if prim.any():
            Jp = J[prim]
            q = np.einsum("ki,kij->kj", P[prim] - self.c[Jp], self.R[Jp])
            out[prim] = _sd_points(q, self.e[Jp], self.typ[Jp])
        for k in np.flatnonzero(~prim):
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
            out[box] = _sd_segments_box(a, d, self.e[Jb])
        for k in np.flatnonzero(~box):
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
            prim = self.typ != _MESH
            meshes = np.flatnonzero(~prim)
            for s in range(0, N, step):
                p = P[s:s + step]
                n = len(p)
                q = np.einsum("nmi,mij->nmj", p[:, None, :] - self.c[None], self.R)
                sd = _sd_points(q, self.e[None], self.typ[None])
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
        piece = max(20.0, 4.0 * float(np.median(self.sr))) if self.M else math.inf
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


def world_from_grid(grid: OccupancyGrid, source: str = "") -> World:
    """A world of prisms from an occupancy stack: each occupied cell column rises from the
    ground to the highest level at which it is occupied.

    A stack of maps says an obstacle at level ``L`` may reach anywhere below the next level,
    so the prism's roof is put just below level ``L + 1`` (``1e-6`` m under it, so a route
    flying at that level over it is not reported as touching), and up to the ceiling
    (``max(400 ft, top level)``) for the top level. Rasterising the result at the grid's
    levels gives back the grid where its columns are monotone (occupied levels contiguous
    from the bottom), which is the case for maps of buildings.

    Cells of equal height are merged into rectangles (greedy: runs along x, then equal runs
    stacked along y), so a 200 x 200 map becomes a few hundred boxes, not 40 000.
    """
    data = np.asarray(grid.data, bool)
    nl, ny, nx = data.shape
    lv = np.asarray(grid.levels, float)
    # Height index per column: 1 + highest occupied level, 0 for free columns.
    any_occ = data.any(axis=0)
    top = np.where(any_occ, nl - np.argmax(data[::-1], axis=0), 0)
    res = grid.resolution
    ox, oy = grid.origin
    buildings: list[Building] = []
    open_runs: dict[tuple[int, int, int], int] = {}  # (x0, x1, h) -> y start
    rects: list[tuple[int, int, int, int, int]] = []
    for iy in range(ny + 1):
        runs: set[tuple[int, int, int]] = set()
        if iy < ny:
            row = top[iy]
            change = np.flatnonzero(np.diff(row)) + 1
            starts = np.r_[0, change]
            ends = np.r_[change, nx]
            for s, e in zip(starts, ends, strict=True):
                if row[s] > 0:
                    runs.add((int(s), int(e), int(row[s])))
        for key in list(open_runs):
            if key not in runs:
                rects.append((key[0], key[1], open_runs.pop(key), iy, key[2]))
        for key in runs:
            open_runs.setdefault(key, iy)
    zmax = max(CEILING_M, float(lv[-1]) if nl else 0.0)
    if nl and zmax <= lv[-1]:
        zmax = float(lv[-1]) + (float(lv[-1] - lv[-2]) if nl > 1 else 1.0)
    roof = [float(lv[k + 1]) - 1e-6 if k + 1 < nl else zmax for k in range(nl)]
    for n, (x0, x1, y0, y1, h) in enumerate(rects):
        height = roof[h - 1]
        if height <= 0:
            continue
        buildings.append(Building.box(
            f"cells_{n}", ((x1 - x0) * res, (y1 - y0) * res, height),
            (ox + (x0 + x1) / 2 * res, oy + (y0 + y1) / 2 * res, height / 2),
        ))
    xmin, ymin, xmax, ymax = grid.extent
    return World(buildings, (xmin, ymin, 0.0, xmax, ymax, zmax), tuple(grid.levels),
                 source or grid.source, {"from_grid": True})


def load_world(src: str) -> World:
    """Load a world from ``*.world``/``*.sdf`` (Gazebo), ``city:SEED[:SIZE_M]`` (generated),
    a maps directory (map_server YAML/PGM stack) or a ``.npy`` occupancy stack.

    Raises
    ------
    WorldError / InputError
        Naming the source and what was expected.
    """
    import os

    s = str(src)
    if s.startswith("city:"):
        from .city import city_from_spec

        return city_from_spec(s)
    low = s.lower()
    if low.endswith((".world", ".sdf")):
        from .sdf import load_sdf

        return load_sdf(s)
    if os.path.isdir(s) or low.endswith((".npy", ".yaml", ".yml", ".pgm")):
        if not os.path.exists(s):
            raise WorldError(f"world source {s!r} does not exist")
        from .occupancy import load_grid

        return world_from_grid(load_grid(s), source=s)
    raise WorldError(
        f"world source {s!r} not understood; expected a .world/.sdf file, city:SEED[:SIZE_M], "
        "a maps directory or a .npy occupancy stack"
    )
