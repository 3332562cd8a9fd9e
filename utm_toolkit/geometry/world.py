"""World: buildings, bounds, flight levels; FCL clearance queries.

CONTRACT (shared by planners, sim, viz, compare; keep these names and meanings):

- ``World(buildings, bounds, levels=(), source="", meta={}, georef=None, zones=[],
  report=None)``: ``buildings`` a list of :class:`~utm_toolkit.geometry.building.Building`
  (its own contract is in that module), the physical obstacles; ``bounds`` is ``(xmin, ymin,
  zmin, xmax, ymax, zmax)`` in metres (zmax = flight ceiling); ``levels`` the flight-level
  altitudes (m).
- ``georef``: a :class:`~utm_toolkit.geometry.georef.Georef` (WGS84 origin and the local
  projection, x east / y north in metres) for worlds built from geodata; None for synthetic
  worlds.
- ``zones``: regulation areas that are not obstacles by themselves (aerodromes, military and
  populated areas, railways, ...), as Buildings with kinds; a
  :class:`~utm_toolkit.geometry.clearance.ClearanceModel` turns the ones its profile names
  into obstacles (a margin from them, or a column up to the ceiling for no-fly rules).
- ``report``: what a geodata loader counted (height sources, repairs, defaults), a
  :class:`LoadReport`; None for other sources.
- ``world.info()``: a :class:`WorldSummary` (``to_json()`` for the CLI).
- ``world.distance(points)``: (N, 3) -> (N,) signed 3D distance (m) to the nearest building
  surface, negative inside a building.
- ``world.nearest(point)``: ``(distance_m, building_index)``.
- ``world.segment_clearance(a, b)``: exact minimum distance (m) of the straight segment a-b to
  every building (not sampled), <= 0 when it touches or enters one.
- ``world.route_clearance(waypoints)``: minimum over the route's segments (m).
- margins, regulation profiles and no-fly elements are not the World's business: see
  :class:`~utm_toolkit.geometry.clearance.ClearanceModel`.

How the queries are computed
----------------------------
Boxes and cylinders analytically (:mod:`._kernels`), meshes and cylinder segments through
python-fcl, with buildings culled by a KD-tree of bounding spheres without losing exactness
(:mod:`._index`). The same buildings are also available as one FCL collision manager
(:meth:`World.fcl_manager`), which the tests use as the independent reference for the
analytic path.

Worlds are loaded from files and specs through :mod:`utm_toolkit.geometry.loaders`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError, ResourceError, WorldError
from ..io.inputs import shown
from ..io.limits import BUILDING_BYTES, MAX_BUILDINGS, MAX_COORD_M, MAX_LEVELS, check_memory
from .building import Building

if TYPE_CHECKING:  # pragma: no cover
    from ._index import _Index
    from .georef import Georef
    from .grid import OccupancyGrid

#: The 400 ft ceiling of the regulations (m).
CEILING_M = 400 * 0.3048
#: The paper's flight levels (m).
PAPER_LEVELS = tuple(float(h) for h in range(55, 116, 10))


@dataclass(frozen=True)
class LoadReport:
    """What a geodata loader read, repaired and defaulted; every count is in `utm world info`.

    ``features`` counts what the source held (``buildings``: outlines, ``building_parts``,
    ``elements``: other tagged features that became obstacles or zones). ``replaced_by_parts``
    outlines were replaced by their ``building:part`` pieces; ``remainders`` are the pieces of
    such outlines that no part covered, kept with the outline's heights (so nothing is lost).
    ``repairs`` counts geometry repairs and drops by cause, ``invalid_values`` unparsable tag
    values by tag (each then fell back to the next rule), ``defaults`` the defaults applied.
    """

    features: Mapping[str, int] = field(default_factory=dict)
    replaced_by_parts: int = 0
    remainders: int = 0
    repairs: Mapping[str, int] = field(default_factory=dict)
    invalid_values: Mapping[str, int] = field(default_factory=dict)
    defaults: Mapping[str, int] = field(default_factory=dict)
    level_height_m: float = 0.0
    default_height_m: float = 0.0

    def to_json(self) -> dict[str, Any]:
        """The report as JSON."""
        return {"features": dict(self.features), "replaced_by_parts": self.replaced_by_parts,
                "remainders": self.remainders, "repairs": dict(self.repairs),
                "invalid_values": dict(self.invalid_values), "defaults": dict(self.defaults),
                "level_height_m": self.level_height_m, "default_height_m": self.default_height_m}


#: Where a real-city building's height can come from (``Building.height_source``).
HEIGHT_SOURCES = ("tag", "levels", "default")


@dataclass(frozen=True)
class WorldSummary:
    """``world.info()``: counts, bounds, heights (m), areas (m^2), kinds, georeference.

    ``kinds`` counts buildings by their main kind; ``regulation_kinds`` counts every kind any
    building or zone carries (what a regulation profile can refer to); ``height_sources``
    counts buildings by ``height_source`` (empty for synthetic worlds).
    """

    source: str
    buildings: int
    boxes: int
    prisms: int
    kinds: Mapping[str, int]
    regulation_kinds: Mapping[str, int]
    zones: int
    zone_kinds: Mapping[str, int]
    bounds: tuple[float, ...]
    levels: tuple[float, ...]
    height_min_m: float | None
    height_max_m: float | None
    height_mean_m: float | None
    footprint_area_m2: float
    area_m2: float
    height_sources: Mapping[str, int]
    georef: Georef | None = None
    report: LoadReport | None = None

    @property
    def built_fraction(self) -> float:
        """Footprint area over the world's area."""
        return self.footprint_area_m2 / self.area_m2

    def to_json(self) -> dict[str, Any]:
        """One JSON-able dict; the keys of earlier versions are kept."""
        out: dict[str, Any] = {
            "source": self.source, "buildings": self.buildings, "boxes": self.boxes,
            "prisms": self.prisms, "kinds": dict(self.kinds),
            "regulation_kinds": dict(self.regulation_kinds), "zones": self.zones,
            "zone_kinds": dict(self.zone_kinds), "bounds": list(self.bounds),
            "levels": list(self.levels), "height_min_m": self.height_min_m,
            "height_max_m": self.height_max_m, "height_mean_m": self.height_mean_m,
            "footprint_area_m2": self.footprint_area_m2, "area_m2": self.area_m2,
            "built_fraction": self.built_fraction, "height_sources": dict(self.height_sources),
            "georef": None if self.georef is None else self.georef.to_json(),
        }
        if self.report is not None:
            out.update(self.report.to_json())
        return out


def _count(items: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for k in items:
        out[k] = out.get(k, 0) + 1
    return out


@dataclass(eq=False)
class World:
    """Buildings plus bounds and flight levels; see the module docstring for the contract."""

    buildings: list[Building]
    bounds: tuple[float, float, float, float, float, float]
    levels: tuple[float, ...] = ()
    source: str = ""
    meta: dict[str, object] = field(default_factory=dict)
    georef: Georef | None = None
    zones: list[Building] = field(default_factory=list)
    report: LoadReport | None = None

    def __post_init__(self) -> None:
        b = tuple(float(v) for v in self.bounds)
        if len(b) != 6 or not all(math.isfinite(v) and abs(v) <= MAX_COORD_M for v in b) \
                or not (b[0] < b[3] and b[1] < b[4] and b[2] < b[5]):
            raise WorldError(
                f"{self.source or 'world'}: bounds must be (xmin, ymin, zmin, xmax, ymax, "
                f"zmax) with min < max, each within +-{MAX_COORD_M:g} m, got "
                f"{shown(self.bounds)}"
            )
        self.bounds = b  # type: ignore[assignment]
        self.levels = tuple(float(v) for v in self.levels)
        if len(self.levels) > MAX_LEVELS or not all(math.isfinite(v) for v in self.levels):
            raise WorldError(f"{self.source or 'world'}: levels must be at most {MAX_LEVELS} "
                             f"finite altitudes, got {shown(self.levels)}")
        self.buildings = list(self.buildings)
        self.zones = list(self.zones)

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
        """Each building's regulation kind, in building order."""
        return tuple(b.kind for b in self.buildings)

    def info(self) -> WorldSummary:
        """The world's summary: counts, bounds, heights (m), footprint area (m^2), kinds,
        height sources, repairs and defaults, georeference."""
        blds = self.buildings
        tops = np.array([b.top_m for b in blds]) if blds else np.zeros(0)
        area = float(sum(b.footprint_area_m2 for b in blds))
        xmin, ymin, _, xmax, ymax, _ = self.bounds
        sources = _count(b.height_source for b in blds if b.height_source)
        if self.report is not None:
            sources = {k: sources.get(k, 0) for k in HEIGHT_SOURCES} | sources
        return WorldSummary(
            source=self.source, buildings=len(blds),
            boxes=sum(1 for b in blds if b.is_box), prisms=sum(1 for b in blds if b.is_prism),
            kinds=_count(b.kind for b in blds),
            regulation_kinds=_count(k for b in (*blds, *self.zones) for k in b.kinds),
            zones=len(self.zones), zone_kinds=_count(z.kind for z in self.zones),
            bounds=tuple(self.bounds), levels=tuple(self.levels),
            height_min_m=float(tops.min()) if len(tops) else None,
            height_max_m=float(tops.max()) if len(tops) else None,
            height_mean_m=float(tops.mean()) if len(tops) else None,
            footprint_area_m2=area, area_m2=float((xmax - xmin) * (ymax - ymin)),
            height_sources=sources, georef=self.georef, report=self.report)

    # ------------------------------------------------------------------ queries
    def _index(self) -> _Index:
        """The spatial index of the buildings (derived data of this World)."""
        from ._index import _Index  # compiled kernels: imported when first asked
        from .derived import derived

        return derived(self, "index", None, lambda: _Index(self.buildings))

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

    def segments_below(self, a: np.ndarray, b: np.ndarray, distance_m: float) -> np.ndarray:
        """Whether each segment ``a[k]-b[k]`` comes closer than ``distance_m`` (exact signed
        distance) to some building: ``segments_clearance(a, b) < distance_m``, decided on the
        buildings within that distance only."""
        A, B = _as_points(a), _as_points(b)
        if A.shape != B.shape:
            raise InputError(f"segment endpoints have shapes {A.shape} and {B.shape}")
        return self._index().segments_below(A, B, float(distance_m))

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

    # ------------------------------------------------------------------ FCL
    def fcl_manager(self) -> Any:
        """One python-fcl ``DynamicAABBTreeCollisionManager`` over all buildings (``fcl.Box``
        for boxes, ``fcl.Cylinder`` for cylinders, ``BVHModel`` for meshes); each object's
        user data is its building index."""
        return self._fcl()[0]

    def _fcl(self) -> tuple[Any, list[Any]]:
        def build() -> tuple[Any, list[Any]]:
            import fcl

            from ._fcl import _fcl_object

            objs = [_fcl_object(b) for b in self.buildings]
            mgr = fcl.DynamicAABBTreeCollisionManager()
            if objs:
                mgr.registerObjects(objs)
                mgr.setup()
            return mgr, objs

        from .derived import derived

        return derived(self, "fcl", None, build)  # type: ignore[no-any-return]

    def fcl_objects(self) -> list[Any]:
        """The FCL collision objects, one per building, in building order."""
        return list(self._fcl()[1])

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
                if not (b.analytic_box or b.is_cylinder) and b.mesh.contains(p[None])[0]:
                    d = -abs(d)
                out[n] = min(out[n], d)
        return out

    def segment_clearance_fcl(self, a: Sequence[float], b: Sequence[float]) -> float:
        """Segment distance computed by FCL alone (capsule of radius ~0; slow reference)."""
        import fcl

        from ._fcl import _fcl_segment

        seg = _fcl_segment(np.asarray(a, float), np.asarray(b, float))
        req = fcl.DistanceRequest(enable_signed_distance=True)
        return float(min(
            (fcl.distance(o, seg, req, fcl.DistanceResult()) for o in self.fcl_objects()),
            default=math.inf,
        ))

    # ------------------------------------------------------------------ derived worlds
    def subset(self, indices: Sequence[int]) -> World:
        """A world with only the given buildings (same bounds, levels and georeference; no
        zones, no load report)."""
        return World([self.buildings[i] for i in indices], self.bounds, self.levels,
                     self.source, dict(self.meta), self.georef)


def default_bounds(buildings: Sequence[Building], pad_m: float = 0.0,
                   zmax: float = CEILING_M) -> tuple[float, float, float, float, float, float]:
    """The buildings' ground extent (padded by ``pad_m``) from z = 0 to the ceiling."""
    if not buildings:
        return (-1.0, -1.0, 0.0, 1.0, 1.0, zmax)
    bb = np.array([b.bounds for b in buildings])
    lo, hi = bb[:, 0].min(axis=0), bb[:, 1].max(axis=0)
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
    # Every rectangle becomes a Building (a mesh of its own): refuse a noisy grid that
    # would make millions of them before making any.
    if len(rects) > MAX_BUILDINGS:
        raise ResourceError(f"{grid.source or 'grid'}: its occupied cells form {len(rects)} "
                            f"rectangles, more than the {MAX_BUILDINGS} buildings a world may "
                            "have; use a coarser grid (e.g. --reduce)")
    check_memory(len(rects) * BUILDING_BYTES,
                 f"{grid.source or 'grid'}: a world of {len(rects)} prisms")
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
