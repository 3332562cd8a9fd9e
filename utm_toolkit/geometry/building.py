"""Buildings: one obstacle as a watertight trimesh mesh with a regulation kind; pose helpers.

CONTRACT (shared by planners, sim, viz, compare; keep these names and meanings):

- ``Building(name, kind, mesh, is_box=False, box_extents=None, box_transform=None)``:
  ``mesh`` a watertight ``trimesh.Trimesh`` in world metres; ``kind`` a tag a regulation
  refers to (``"building"``, ``"helipad"``, ``"airport"``, ``"crowd"``, ...);
  ``top_m`` the highest z of the mesh.
- Boxes and cylinders also keep their exact shape (``box_extents``/``box_transform``,
  ``cylinder``/``cylinder_transform``), which the analytic distance kernels use.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import WorldError
from ..io.inputs import shown
from ..io.limits import MAX_COORD_M, MAX_SIZE_M, MIN_SIZE_M

if TYPE_CHECKING:  # pragma: no cover
    import trimesh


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
        name: str, footprint: Sequence[Sequence[float]], height: float, base: float = 0.0,
        kind: str = "building",
    ) -> Building:
        """A vertical prism: polygon ``footprint`` [(x, y), ...] (m) extruded from ``base`` to
        ``base + height`` (m). A rectangle aligned with the axes becomes a box."""
        import trimesh
        from shapely.geometry import Polygon

        pts = np.asarray(footprint, float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3 or not np.isfinite(pts).all() \
                or np.abs(pts).max() > MAX_COORD_M:
            raise WorldError(f"prism {name!r}: footprint must be >= 3 finite (x, y) points "
                             f"within +-{MAX_COORD_M:g} m")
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
