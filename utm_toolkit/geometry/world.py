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
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import trimesh


@dataclass(eq=False)
class Building:
    """One obstacle: a watertight mesh in world coordinates (m) with a regulation kind."""

    name: str
    kind: str
    mesh: trimesh.Trimesh
    is_box: bool = False
    box_extents: tuple[float, float, float] | None = None
    box_transform: np.ndarray | None = None

    @property
    def top_m(self) -> float:
        return float(self.mesh.bounds[1][2])


@dataclass(eq=False)
class World:
    """Buildings plus bounds and flight levels; see the module docstring for the contract."""

    buildings: list[Building]
    bounds: tuple[float, float, float, float, float, float]
    levels: tuple[float, ...] = ()
    source: str = ""
    meta: dict[str, object] = field(default_factory=dict)
