"""Buildings: one obstacle (box, cylinder, vertical prism or watertight mesh) with regulation
kinds; pose helpers.

CONTRACT (shared by planners, sim, viz, compare; keep these names and meanings):

- ``Building(name, kind, mesh=None, is_box=False, box_extents=None, box_transform=None,
  cylinder=None, cylinder_transform=None, *, footprint=None, base_m=0.0, top_m=None,
  also=(), height_source="")``: ``kind`` a tag a regulation refers to (``"building"``,
  ``"helipad"``, ``"aerodrome"``, ``"crowd"``, ...), ``also`` further kinds the same element
  carries (a building that is also a tower); ``kinds`` is ``(kind, *also)``.
- The shape is exact and analytic where it can be: a box (``box_extents`` full side lengths,
  ``box_transform`` the 4x4 pose of its centre), a cylinder (``cylinder = (radius_m,
  length_m)``, axis = local z, posed by ``cylinder_transform``), a vertical prism
  (``footprint`` a valid shapely Polygon or MultiPolygon in world x, y, holes allowed,
  extruded from ``base_m`` to ``top_m``) or a watertight ``trimesh.Trimesh`` (``mesh``).
- ``mesh`` is always available: for boxes, cylinders and prisms it is built the first time
  something asks for it (viz, FCL references, exports), so a world of 35 000 buildings
  loads without building 35 000 meshes. ``bounds`` (``[[xmin, ymin, zmin], [xmax, ymax,
  zmax]]``), ``top_m`` and ``footprint_area_m2`` never need the mesh.
- ``height_source`` says where a real-city building's height came from: ``"tag"``
  (``height``), ``"levels"`` (``building:levels`` x level height) or ``"default"``; empty for
  synthetic worlds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import WorldError
from ..io.inputs import shown
from ..io.limits import MAX_COORD_M, MAX_SIZE_M, MIN_SIZE_M

if TYPE_CHECKING:  # pragma: no cover
    import trimesh
    from shapely.geometry.base import BaseGeometry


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


def rpy_from_matrix(R: np.ndarray) -> tuple[float, float, float]:
    """Roll-pitch-yaw (rad) of a rotation matrix, the inverse of :func:`rpy_matrix`."""
    sp = -float(np.clip(R[2, 0], -1.0, 1.0))
    pitch = math.asin(sp)
    if abs(sp) < 1.0 - 1e-12:
        roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
        yaw = math.atan2(float(R[1, 0]), float(R[0, 0]))
    else:  # gimbal lock: roll and yaw share one axis; put it all in yaw
        roll = 0.0
        yaw = math.atan2(-float(R[0, 1]), float(R[1, 1]))
    return roll, pitch, yaw


def pose_matrix(xyz: Sequence[float], rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """4x4 homogeneous transform from a position (m) and roll-pitch-yaw (rad)."""
    T = np.eye(4)
    r, p, y = (float(v) for v in rpy)
    if r or p or y:
        T[:3, :3] = rpy_matrix(r, p, y)
    T[:3, 3] = [float(v) for v in xyz]
    return T


class Building:
    """One obstacle with its regulation kinds; see the module docstring for the contract."""

    __slots__ = ("name", "kind", "is_box", "box_extents", "box_transform", "cylinder",
                 "cylinder_transform", "footprint", "base_m", "also", "height_source",
                 "_mesh", "_bounds", "_top")

    def __init__(
        self, name: str, kind: str, mesh: trimesh.Trimesh | None = None, is_box: bool = False,
        box_extents: tuple[float, float, float] | None = None,
        box_transform: np.ndarray | None = None,
        cylinder: tuple[float, float] | None = None,
        cylinder_transform: np.ndarray | None = None, *,
        footprint: BaseGeometry | None = None, base_m: float = 0.0, top_m: float | None = None,
        also: Sequence[str] = (), height_source: str = "",
    ) -> None:
        self.name = name
        self.kind = kind
        self.is_box = bool(is_box)
        self.box_extents = box_extents
        self.box_transform = box_transform
        self.cylinder = cylinder
        self.cylinder_transform = cylinder_transform
        self.footprint = footprint
        self.base_m = float(base_m)
        self.also = tuple(a for a in also if a != kind)
        self.height_source = height_source
        self._mesh = mesh
        self._bounds: np.ndarray | None = None
        self._top = None if top_m is None else float(top_m)
        if footprint is not None and self._top is None:
            raise WorldError(f"prism {name!r}: a footprint needs top_m")
        if mesh is None and not (self.analytic_box or self.is_cylinder or self.is_prism):
            raise WorldError(f"building {name!r}: give a mesh, a box, a cylinder or a footprint")

    def __repr__(self) -> str:
        shape = ("box" if self.analytic_box else "cylinder" if self.is_cylinder
                 else "prism" if self.is_prism else "mesh")
        return f"Building({self.name!r}, {self.kind!r}, {shape}, top {self.top_m:g} m)"

    # ------------------------------------------------------------------ shape
    @property
    def analytic_box(self) -> bool:
        """A box whose exact shape is known (extents and pose)."""
        return self.is_box and self.box_extents is not None and self.box_transform is not None

    @property
    def is_cylinder(self) -> bool:
        """Whether the building is an analytic cylinder."""
        return self.cylinder is not None and self.cylinder_transform is not None

    @property
    def is_prism(self) -> bool:
        """A vertical prism of a (multi)polygon footprint (not reduced to a box)."""
        return self.footprint is not None and not self.analytic_box

    @property
    def kinds(self) -> tuple[str, ...]:
        """Every regulation kind of the element, its main ``kind`` first."""
        return (self.kind, *self.also)

    @property
    def mesh(self) -> trimesh.Trimesh:
        """The watertight triangle mesh (m), built on first use for analytic shapes."""
        if self._mesh is None:
            self._mesh = self._make_mesh()
        return self._mesh

    @mesh.setter
    def mesh(self, value: trimesh.Trimesh) -> None:
        self._mesh = value
        if not (self.analytic_box or self.is_cylinder or self.is_prism):
            self._bounds = None
            self._top = None

    def _make_mesh(self) -> trimesh.Trimesh:
        import trimesh

        if self.analytic_box:
            assert self.box_extents is not None
            return trimesh.creation.box(extents=self.box_extents, transform=self.box_transform)
        if self.is_cylinder:
            assert self.cylinder is not None
            r, L = self.cylinder
            return trimesh.creation.cylinder(radius=r, height=L, sections=48,
                                             transform=self.cylinder_transform)
        assert self.footprint is not None and self._top is not None
        h = self._top - self.base_m
        parts = [trimesh.creation.extrude_polygon(p, h) for p in polygons_of(self.footprint)]
        mesh: trimesh.Trimesh = parts[0] if len(parts) == 1 else \
            trimesh.util.concatenate(parts)  # type: ignore[assignment]
        mesh.apply_translation((0.0, 0.0, self.base_m))
        return mesh

    @property
    def bounds(self) -> np.ndarray:
        """``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` (m), exact, without the mesh."""
        if self._bounds is None:
            if self.analytic_box:
                T = self.box_transform
                assert T is not None and self.box_extents is not None
                half = np.abs(T[:3, :3]) @ (np.asarray(self.box_extents) / 2)
                c = T[:3, 3]
                self._bounds = np.array([c - half, c + half])
            elif self.is_cylinder:
                T = self.cylinder_transform
                assert T is not None and self.cylinder is not None
                r, L = self.cylinder
                a = T[:3, 2]
                half = np.abs(a) * L / 2 + r * np.sqrt(np.maximum(0.0, 1.0 - a * a))
                c = T[:3, 3]
                self._bounds = np.array([c - half, c + half])
            elif self.footprint is not None:
                assert self._top is not None
                x0, y0, x1, y1 = self.footprint.bounds
                self._bounds = np.array([[x0, y0, self.base_m], [x1, y1, self._top]])
            else:
                self._bounds = np.asarray(self.mesh.bounds, float).copy()
        return self._bounds

    @property
    def top_m(self) -> float:
        """The highest z (m) of the building."""
        if self._top is None:
            self._top = float(self.bounds[1][2])
        return self._top

    @property
    def footprint_area_m2(self) -> float:
        """Area (m^2) of the building's footprint (its ground projection)."""
        if self.analytic_box:
            assert self.box_transform is not None and self.box_extents is not None
            if abs(abs(self.box_transform[2, 2]) - 1.0) < 1e-9:
                return float(self.box_extents[0] * self.box_extents[1])
        if self.is_cylinder and abs(abs(self.cylinder_transform[2, 2]) - 1.0) < 1e-9:  # type: ignore[index]
            return math.pi * self.cylinder[0] ** 2  # type: ignore[index]
        if self.footprint is not None:
            return float(self.footprint.area)
        from shapely.geometry import MultiPoint

        return float(MultiPoint(self.mesh.vertices[:, :2]).convex_hull.area)

    def ground_shape(self) -> BaseGeometry:
        """A shapely geometry containing the building's ground projection: the footprint of
        prisms and upright boxes (exact), else the convex hull of the mesh (a superset)."""
        from shapely.geometry import MultiPoint, Polygon

        if self.footprint is not None and not self.analytic_box:
            return self.footprint
        if self.analytic_box:
            T = self.box_transform
            assert T is not None and self.box_extents is not None
            if abs(abs(T[2, 2]) - 1.0) < 1e-12:
                ex, ey, _ = (v / 2 for v in self.box_extents)
                corners = np.array([[-ex, -ey, 0], [ex, -ey, 0], [ex, ey, 0], [-ex, ey, 0]])
                xy = corners @ T[:3, :3].T + T[:3, 3]
                return Polygon(xy[:, :2])
        return MultiPoint(self.mesh.vertices[:, :2]).convex_hull

    # ------------------------------------------------------------------ constructors
    @staticmethod
    def box(
        name: str, size: Sequence[float], center: Sequence[float],
        rpy: Sequence[float] = (0.0, 0.0, 0.0), kind: str = "building",
        transform: np.ndarray | None = None,
    ) -> Building:
        """A box building of full side lengths ``size`` (m) centred at ``center`` (m),
        rotated by roll-pitch-yaw ``rpy`` (rad), or posed by a 4x4 ``transform``."""
        ext = _check_sizes(size, 3, f"box {name!r}")
        if transform is None:
            T = pose_matrix(center, rpy)
            if not np.isfinite(T).all():
                raise WorldError(f"box {name!r}: pose must be finite (got NaN or infinite "
                                 "values)")
        else:
            T = np.asarray(transform, float)
            _check_transform(T, f"box {name!r}")
        return Building(name, kind, None, True, (ext[0], ext[1], ext[2]), T)

    @staticmethod
    def boxes(names: Sequence[str], sizes: np.ndarray, centers: np.ndarray,
              kind: str = "building") -> list[Building]:
        """Axis-aligned upright boxes in bulk: ``sizes`` and ``centers`` (N, 3) arrays (m).
        Checked once for the whole array, which is what makes 35 000 boxes cheap."""
        S = np.asarray(sizes, float).reshape(-1, 3)
        C = np.asarray(centers, float).reshape(-1, 3)
        if len(S) != len(C) or len(S) != len(names):
            raise WorldError(f"boxes: {len(names)} names, {len(S)} sizes, {len(C)} centres")
        if not (np.isfinite(S).all() and (S > 0).all()):
            raise WorldError("boxes: sizes must be finite and > 0 m")
        if not np.isfinite(C).all():
            raise WorldError("boxes: centres must be finite")
        T = np.zeros((len(S), 4, 4))
        T[:, [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
        T[:, :3, 3] = C
        return [Building(str(n), kind, None, True, (float(s[0]), float(s[1]), float(s[2])), t)
                for n, s, t in zip(names, S.tolist(), T, strict=True)]

    @staticmethod
    def posed_boxes(names: Sequence[str], sizes: np.ndarray, transforms: np.ndarray,
                    kinds: Sequence[str] | None = None,
                    also: Sequence[Sequence[str]] | None = None,
                    height_sources: Sequence[str] | None = None) -> list[Building]:
        """Posed boxes in bulk: ``sizes`` (N, 3) full side lengths (m), ``transforms``
        (N, 4, 4) poses of their centres (m), per box its kind (default ``"building"``),
        further kinds and height source. Checked once for the whole array as :meth:`box`
        checks one box (sizes in [MIN_SIZE_M, MAX_SIZE_M], finite poses within MAX_COORD_M,
        orthonormal rotations), raising its message for the first box that fails; the
        bounds of unrotated boxes are computed here in bulk, the numbers :attr:`bounds`
        gives."""
        S = np.asarray(sizes, float).reshape(-1, 3)
        T = np.asarray(transforms, float).reshape(-1, 4, 4)
        n = len(names)
        kinds = ["building"] * n if kinds is None else kinds
        also = [()] * n if also is None else also
        height_sources = [""] * n if height_sources is None else height_sources
        if not len(S) == len(T) == n == len(kinds) == len(also) == len(height_sources):
            raise WorldError(f"boxes: {n} names, {len(S)} sizes, {len(T)} poses, "
                             f"{len(kinds)} kinds")
        bad = ~(np.isfinite(S).all(axis=1) & (S >= MIN_SIZE_M).all(axis=1)
                & (S <= MAX_SIZE_M).all(axis=1))
        if bad.any():
            i = int(np.argmax(bad))
            _check_sizes(S[i].tolist(), 3, f"box {names[i]!r}")
        R = T[:, :3, :3]
        upright = (np.eye(3) == R).all(axis=(1, 2))
        bad = ~np.isfinite(T).all(axis=(1, 2)) | (np.abs(T[:, :3, 3]) > MAX_COORD_M).any(axis=1)
        turned = np.flatnonzero(~upright)
        if len(turned):
            Rt = R[turned]
            err = np.abs(np.einsum("nki,nkj->nij", Rt, Rt) - np.eye(3)).max(axis=(1, 2))
            bad[turned] |= ~(err <= 1e-6)
        if bad.any():
            i = int(np.argmax(bad))
            _check_transform(T[i], f"box {names[i]!r}")
        half = S / 2
        B = np.stack((T[:, :3, 3] - half, T[:, :3, 3] + half), axis=1)
        new = Building.__new__
        out: list[Building] = []
        for i, (name, s, up) in enumerate(zip(names, S.tolist(), upright.tolist(),
                                              strict=True)):
            # checked above for the whole array: the slots set as __init__ sets them
            b = new(Building)
            b.name, b.kind, b.is_box = name, kinds[i], True
            b.box_extents, b.box_transform = (s[0], s[1], s[2]), T[i]
            b.cylinder = b.cylinder_transform = b.footprint = b._mesh = None
            b.base_m = 0.0
            b.also = tuple(a for a in also[i] if a != b.kind) if also[i] else ()
            b.height_source = height_sources[i]
            b._bounds = B[i] if up else None
            b._top = None
            out.append(b)
        return out

    @staticmethod
    def cylinder_building(
        name: str, radius: float, length: float, center: Sequence[float],
        rpy: Sequence[float] = (0.0, 0.0, 0.0), kind: str = "building",
        transform: np.ndarray | None = None,
    ) -> Building:
        """A cylinder of ``radius`` and ``length`` (m), axis along its local z."""
        r, L = _check_sizes((radius, length), 2, f"cylinder {name!r}")
        T = pose_matrix(center, rpy) if transform is None else np.asarray(transform, float)
        _check_transform(T, f"cylinder {name!r}")
        return Building(name, kind, cylinder=(r, L), cylinder_transform=T)

    @staticmethod
    def from_mesh(name: str, mesh: trimesh.Trimesh, kind: str = "building") -> Building:
        """A mesh building; the mesh must be watertight (its inside must be defined)."""
        v = np.asarray(mesh.vertices, float)
        if len(v) == 0 or len(mesh.faces) == 0:
            raise WorldError(f"mesh {name!r} has no triangles")
        if not np.isfinite(v).all():
            raise WorldError(f"mesh {name!r} has NaN or infinite vertices")
        if np.abs(v).max() > MAX_COORD_M:
            raise WorldError(f"mesh {name!r} has a vertex beyond +-{MAX_COORD_M:g} m of the "
                             "origin")
        sv = np.linalg.svd(v - v.mean(axis=0), compute_uv=False)
        if len(sv) < 3 or not sv[2] > 1e-9 * sv[0]:
            raise WorldError(f"mesh {name!r} is flat or degenerate (its vertices do not span "
                             "a volume)")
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
        name: str, footprint: Sequence[Sequence[float]] | BaseGeometry, height: float,
        base: float = 0.0, kind: str = "building", also: Sequence[str] = (),
        height_source: str = "",
    ) -> Building:
        """A vertical prism: ``footprint`` (a polygon [(x, y), ...] in m, or a valid shapely
        Polygon/MultiPolygon, holes allowed) extruded from ``base`` to ``base + height`` (m).
        A rectangle aligned with the axes becomes a box (exact either way)."""
        from shapely.geometry import MultiPolygon, Polygon

        if isinstance(footprint, Polygon | MultiPolygon):
            poly = footprint
            if poly.is_empty or not np.isfinite(np.asarray(poly.bounds)).all():
                raise WorldError(f"prism {name!r}: footprint is empty or not finite")
        else:
            pts = np.asarray(footprint, float)
            if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all():
                raise WorldError(f"prism {name!r}: footprint must be >= 3 finite (x, y) points")
            poly = Polygon(pts)
        if np.abs(np.asarray(poly.bounds)).max() > MAX_COORD_M:
            raise WorldError(f"prism {name!r}: footprint lies beyond +-{MAX_COORD_M:g} m of the "
                             "origin")
        (h,) = _check_sizes((height,), 1, f"prism {name!r}")
        if not math.isfinite(base):
            raise WorldError(f"prism {name!r}: base {base!r} must be finite")
        if not poly.is_valid or poly.area <= 0:
            raise WorldError(f"prism {name!r}: footprint is not a simple polygon of area > 0")
        x0, y0, x1, y1 = poly.bounds
        if (isinstance(poly, Polygon) and not poly.interiors
                and abs(poly.area - (x1 - x0) * (y1 - y0)) < 1e-9 * max(1.0, poly.area)):
            b = Building.box(name, (x1 - x0, y1 - y0, h),
                             ((x0 + x1) / 2, (y0 + y1) / 2, base + h / 2), kind=kind)
            b.footprint, b.base_m, b.also = poly, float(base), tuple(a for a in also if a != kind)
            b.height_source = height_source
            return b
        return Building(name, kind, footprint=poly, base_m=base, top_m=base + h, also=also,
                        height_source=height_source)


    @staticmethod
    def extruded(name: str, footprint: BaseGeometry, base_m: float, top_m: float,
                 kind: str = "building", also: Sequence[str] = (), height_source: str = "",
                 rectangle: bool = False) -> Building:
        """A prism from a footprint a loader has already checked (valid, area > 0, finite;
        ``base_m < top_m``): no checks, so a city's thousands of footprints stay cheap.
        ``rectangle``: the footprint is an axis-aligned rectangle, stored as a box."""
        if rectangle:
            x0, y0, x1, y1 = footprint.bounds
            T = np.eye(4)
            T[:3, 3] = ((x0 + x1) / 2, (y0 + y1) / 2, (base_m + top_m) / 2)
            return Building(name, kind, None, True, (x1 - x0, y1 - y0, top_m - base_m), T,
                            footprint=footprint, base_m=base_m, top_m=top_m, also=also,
                            height_source=height_source)
        return Building(name, kind, footprint=footprint, base_m=base_m, top_m=top_m, also=also,
                        height_source=height_source)


def polygons_of(geom: Any) -> list[Any]:
    """The polygons of a shapely Polygon or MultiPolygon (other geometries: none)."""
    gt = getattr(geom, "geom_type", "")
    if gt == "Polygon":
        return [] if geom.is_empty else [geom]
    if gt in ("MultiPolygon", "GeometryCollection"):
        out: list[Any] = []
        for g in geom.geoms:
            out.extend(polygons_of(g))
        return out
    return []


def _check_sizes(size: Sequence[float], n: int, what: str) -> tuple[float, ...]:
    # FCL, trimesh and qhull get these numbers: bounded here so absurd ones never reach them.
    try:
        vals = tuple(float(v) for v in size)
    except (TypeError, ValueError, OverflowError):
        raise WorldError(f"{what}: size {shown(size)} is not {n} numbers") from None
    if len(vals) != n:
        raise WorldError(f"{what}: size {shown(size)} has {len(vals)} values, expected {n}")
    if not all(math.isfinite(v) and MIN_SIZE_M <= v <= MAX_SIZE_M for v in vals):
        raise WorldError(f"{what}: sizes must be numbers of metres in [{MIN_SIZE_M:g}, "
                         f"{MAX_SIZE_M:g}], got {shown(list(vals))}")
    return vals


def _check_transform(T: np.ndarray, what: str) -> None:
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise WorldError(f"{what}: pose must be finite (got NaN or infinite values)")
    if np.abs(T[:3, 3]).max() > MAX_COORD_M:
        raise WorldError(f"{what}: position {shown(T[:3, 3].tolist())} lies beyond "
                         f"+-{MAX_COORD_M:g} m of the origin")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-6):
        raise WorldError(f"{what}: pose rotation is not orthonormal")
