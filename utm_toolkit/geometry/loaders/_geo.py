"""Geodata features (WGS84, with OSM-style tags) -> a georeferenced World.

Every geodata loader (OpenStreetMap, GeoJSON, Overture GeoParquet) reads its file into
:class:`RawFeature` objects and calls :func:`build_world`, so clipping, projection, repairs,
``building:part`` replacement, heights and regulation kinds are the same for all of them:

1. ``--bbox`` clips every geometry to the box (in degrees, before projecting); features
   wholly outside are dropped and counted (``outside_bbox``), cut ones counted
   (``clipped_to_bbox``). A box that misses all the data is an error.
2. The world frame is a transverse Mercator centred on the box (or on the data's extent):
   :class:`~utm_toolkit.geometry.georef.Georef`. All coordinates are projected in one
   vectorised call.
3. Footprints are repaired with ``shapely.make_valid`` (self-intersections, bow-ties, wrong
   ring order: ``invalid_geometry``), unclosed building rings are closed
   (``unclosed_rings``), and footprints of less than :data:`MIN_AREA_M2` are dropped
   (``degenerate``). A building mapped as a node gets a circle of
   :data:`POINT_BUILDING_RADIUS_M` (``defaults["footprint"]``). Each repair and default is
   counted in the world's :class:`LoadReport`.
4. ``building:part`` outlines replace the building outline that contains them, with their
   own heights; the parts of the outline no part covers stay, with the outline's heights
   (``remainders``), except slivers thinner than :data:`SLIVER_M` (counted,
   ``sliver_remainders``).
5. Heights and kinds follow :mod:`._tags`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import WorldError
from ...io.limits import BUILDING_BYTES, MAX_BUILDINGS, MAX_GEODATA_FEATURES, check_memory
from ..building import Building, polygons_of
from ..georef import Georef, parse_bbox
from ..world import CEILING_M, PAPER_LEVELS, LoadReport, World
from . import LoadOptions
from ._tags import (
    DEFAULT_HEIGHT_M,
    ELEVATED_HELIPAD_M,
    LEVEL_HEIGHT_M,
    ZONE_HEIGHT_M,
    Counters,
    Match,
    building_kinds,
    match_element,
    parse_length,
    resolve_heights,
    underground,
)

#: Footprints smaller than this (m^2) are degenerate and dropped (counted).
MIN_AREA_M2 = 0.1
#: Pieces of a replaced outline thinner than this (m) are digitising slivers, not building.
SLIVER_M = 0.5
#: Radius (m) of the footprint given to a building mapped as a single node.
POINT_BUILDING_RADIUS_M = 5.0
#: Free border (m) around the data when no --bbox is given.
PAD_M = 10.0


@dataclass
class RawFeature:
    """One feature as read: an id for messages (``way/123``), its tags (OSM keys), its
    geometry in WGS84 (lon, lat): Point, LineString (closed or not), Polygon or
    MultiPolygon; ``part`` marks a building part of a source without OSM tags (Overture);
    ``kinds`` (with ``zone``) give an element's regulation kinds directly instead of the tag
    rules, its polygon taken as it is (worlds exported by ``utm world export``)."""

    ref: str
    tags: Mapping[str, Any]
    geom: Any
    part: bool = False
    kinds: tuple[str, ...] | None = None
    zone: bool = False


def geo_options(options: LoadOptions) -> tuple[tuple[float, float, float, float] | None,
                                               float, float, tuple[float, ...]]:
    """``(bbox, level_height_m, default_height_m, levels)`` from the load options, checked."""
    bbox = None if options.bbox is None else parse_bbox(options.bbox)

    def positive(v: float | None, default: float, what: str) -> float:
        if v is None:
            return default
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise WorldError(f"{what} {v!r}: expected a number of metres > 0") from None
        if not (math.isfinite(f) and 0 < f <= 1000):
            raise WorldError(f"{what} {v!r}: expected a number of metres > 0 (and <= 1000)")
        return f

    level = positive(options.level_height_m, LEVEL_HEIGHT_M, "--level-height")
    default = positive(options.default_height_m, DEFAULT_HEIGHT_M, "--default-height")
    from ..raster import parse_levels  # with the rasteriser's kernels: when asked

    levels = PAPER_LEVELS if options.levels is None else parse_levels(options.levels)
    return bbox, level, default, levels


def check_features(n: int, src: str, options: LoadOptions) -> None:
    """Refuse a file of ``n`` features before they are made (``n`` counted as the loader
    reads, or from the file's own metadata): more than :data:`MAX_BUILDINGS` without
    ``--bbox`` (each of them would be in the world), more than
    :data:`MAX_GEODATA_FEATURES` with one (what lies inside the box is counted by
    :func:`build_world`).

    Raises
    ------
    WorldError
        Naming the file, the count and what to do.
    """
    if options.bbox is None:
        check_world_size(n, src, inside=False)
    elif n > MAX_GEODATA_FEATURES:
        raise WorldError(f"{src}: more than {MAX_GEODATA_FEATURES} features, the most one "
                         "geodata file may give; cut it to the area first (for example "
                         "`osmium extract --bbox` or `ogr2ogr -spat`)")


def check_world_size(n: int, src: str, inside: bool) -> None:
    """Refuse a world of ``n`` buildings, parts and elements (all of a file, or those
    ``inside`` its ``--bbox``) above :data:`MAX_BUILDINGS` or the memory budget."""
    where, hint = (" inside --bbox", "a smaller --bbox") if inside else ("", "--bbox")
    if n > MAX_BUILDINGS:
        raise WorldError(f"{src}: more than {MAX_BUILDINGS} buildings and elements{where}, "
                         f"the most a world may have; load part of it with {hint}")
    check_memory(n * BUILDING_BYTES, f"{src}: a world of at least {n} buildings and "
                 f"elements{where}", hint=f"load part of it with {hint}")


def _is_building(f: RawFeature) -> tuple[bool, bool]:
    """(is a building outline, is a building part)."""
    def yes(k: str) -> bool:
        v = f.tags.get(k)
        if v is None:
            return False
        s = str(v).strip().lower()
        # a node tagged building=entrance is an old tagging of a door, not a building
        return s not in ("no", "false", "0", "") and not (
            s == "entrance" and getattr(f.geom, "geom_type", "") == "Point")

    if f.kinds is not None:
        return f.kinds[0] == "building" and not f.zone, False
    part = f.part or yes("building:part")
    return (not part and yes("building")), part


def _obj(items: Sequence[Any]) -> np.ndarray:
    arr = np.empty(len(items), dtype=object)
    arr[:] = list(items)
    return arr


def _polygonal(geom: Any) -> Any:
    """Only the polygonal parts of a geometry (make_valid may add lines and points)."""
    import shapely

    polys = polygons_of(geom)
    if not polys:
        return shapely.Polygon()
    return polys[0] if len(polys) == 1 else shapely.MultiPolygon(polys)


def _to_polygons(geoms: np.ndarray, counters: Counters) -> np.ndarray:
    """Area features' geometries as polygons: rings of ways (closed if they were not),
    polygons of relations as they are; None where a ring has fewer than 3 points."""
    import shapely

    out = np.full(len(geoms), None, dtype=object)
    if not len(geoms):
        return out
    tid = shapely.get_type_id(geoms)
    keep = np.isin(tid, (0, 3, 6, 7))  # points stay points (buffered once in metres)
    out[keep] = geoms[keep]
    lines = np.flatnonzero(tid == 1)
    if len(lines):
        coords, idx = shapely.get_coordinates(geoms[lines], return_index=True)
        n = np.bincount(idx, minlength=len(lines))
        end = np.cumsum(n) - 1
        start = end - n + 1
        closed = np.all(coords[start] == coords[end], axis=1)
        ok = n - closed.astype(int) >= 3
        counters.bump(counters.repairs, "unclosed_rings", int((ok & ~closed).sum()))
        if ok.any():
            sel = ok[idx]
            # shapely closes an unclosed ring itself (its first point repeated at the end)
            rings = shapely.linearrings(coords[sel], indices=(np.cumsum(ok) - 1)[idx[sel]])
            out[lines[ok]] = shapely.polygons(rings)
    return out


def _clean(geoms: np.ndarray, counters: Counters) -> np.ndarray:
    """Valid polygonal footprints of area >= MIN_AREA_M2 (m), None where degenerate;
    invalid ones repaired with ``make_valid``; repairs and drops counted."""
    import shapely

    out = geoms.copy()
    has = np.array([g is not None and not g.is_empty for g in out], bool)
    out[~has] = None
    if has.any():
        hi = np.flatnonzero(has)
        tid = shapely.get_type_id(out[hi])
        valid = shapely.is_valid(out[hi])
        counters.bump(counters.repairs, "invalid_geometry", int((~valid).sum()))
        for i in hi[~valid]:
            out[i] = _polygonal(shapely.make_valid(out[i]))
        for i in hi[valid & ~np.isin(tid, (3, 6))]:
            out[i] = _polygonal(out[i])
        small = hi[shapely.area(out[hi]) < MIN_AREA_M2]
        out[small] = None
        has[small] = False
    counters.bump(counters.repairs, "degenerate", int((~has).sum()))
    return out


def _rectangles(fps: np.ndarray) -> np.ndarray:
    """Which footprints are axis-aligned rectangles without holes (stored as boxes)."""
    import shapely

    if not len(fps):
        return np.zeros(0, bool)
    b = shapely.bounds(fps)
    box = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    area = shapely.area(fps)
    return ((shapely.get_type_id(fps) == 3) & (shapely.get_num_interior_rings(fps) == 0)
            & (np.abs(area - box) < 1e-9 * np.maximum(1.0, area)))


def build_world(features: Sequence[RawFeature], src: str, options: LoadOptions,
                counters: Counters, what: str = "feature tagged building or building:part"
                ) -> World:
    """The World of ``features`` (module docstring); ``counters`` carries the reader's own
    counts (incomplete ways, unassembled relations) into the report.

    Raises
    ------
    WorldError
        No building in the data (or inside ``--bbox``), or a ``--bbox`` that misses the data.
    """
    import shapely

    bbox, level_m, default_m, levels = geo_options(options)
    keep: list[RawFeature] = []
    for f in features:
        if underground(f.tags):
            Counters.bump(counters.repairs, "underground_skipped")
            continue
        keep.append(f)
    if not keep:
        raise WorldError(f"{src}: no {what}")
    kinds = [_is_building(f) for f in keep]
    matches: list[Match | None] = [
        None if (b or p) else match_element(f.tags) if f.kinds is None else
        Match(f.kinds, f.zone, ZONE_HEIGHT_M if f.zone else DEFAULT_HEIGHT_M, 0.0, False)
        for f, (b, p) in zip(keep, kinds, strict=True)]
    ignored = [i for i, ((b, p), m) in enumerate(zip(kinds, matches, strict=True))
               if not (b or p) and m is None]
    counters.bump(counters.features, "ignored", len(ignored))
    counters.bump(counters.features, "buildings", sum(1 for b, _ in kinds if b))
    counters.bump(counters.features, "building_parts", sum(1 for _, p in kinds if p))
    dropped_now = set(ignored)
    use = [i for i in range(len(keep)) if i not in dropped_now]
    keep = [keep[i] for i in use]
    kinds = [kinds[i] for i in use]
    matches = [matches[i] for i in use]
    if bbox is None:  # every one is in the world: counted before any geometry is made
        check_world_size(len(keep), src, inside=False)
    # Areas become polygons before clipping (a clipped ring is no longer closed).
    area = np.array([b or p or (m is not None and not m.lines) for (b, p), m in
                     zip(kinds, matches, strict=True)], bool)
    geoms = _obj([f.geom for f in keep])
    if area.any():
        geoms[area] = _to_polygons(geoms[area], counters)
    has = np.array([g is not None for g in geoms], bool)
    if not has.any():
        raise WorldError(f"{src}: no {what}")
    ext = shapely.total_bounds(geoms[has])
    if not (np.isfinite(ext).all() and ext[0] >= -180 and ext[2] <= 180 and ext[1] >= -90
            and ext[3] <= 90):
        raise WorldError(f"{src}: coordinates span x {ext[0]:g}..{ext[2]:g}, y {ext[1]:g}.."
                         f"{ext[3]:g}; expected WGS84 longitude/latitude in degrees (a "
                         "projected CRS?)")
    if bbox is not None:
        x0, y0, x1, y1 = bbox
        if not (ext[0] <= x1 and ext[2] >= x0 and ext[1] <= y1 and ext[3] >= y0):
            raise WorldError(
                f"{src}: --bbox {x0:g},{y0:g},{x1:g},{y1:g} does not overlap the data (lon "
                f"{ext[0]:.6f}..{ext[2]:.6f}, lat {ext[1]:.6f}..{ext[3]:.6f})")
        box = shapely.box(x0, y0, x1, y1)
        inside = np.zeros(len(geoms), bool)
        inside[has] = shapely.intersects(geoms[has], box)
        cut = inside.copy()
        cut[inside] = ~shapely.covered_by(geoms[inside], box)
        if cut.any():
            geoms[cut] = shapely.intersection(geoms[cut], box)
        counters.bump(counters.repairs, "clipped_to_bbox", int(cut.sum()))
        counters.bump(counters.repairs, "outside_bbox", int((has & ~inside).sum()))
        geoms[has & ~inside] = None
        lat0, lon0 = (y0 + y1) / 2, (x0 + x1) / 2
    else:
        lat0, lon0 = (ext[1] + ext[3]) / 2, (ext[0] + ext[2]) / 2
    georef = Georef.centred(lat0, lon0)

    def project(xy: np.ndarray) -> np.ndarray:
        x, y = georef.to_local(xy[:, 0], xy[:, 1])
        return np.column_stack([x, y])

    live = np.array([g is not None for g in geoms], bool)
    if bbox is not None:  # what the box keeps, before it is projected and repaired
        check_world_size(int(live.sum()), src, inside=True)
    local = np.full(len(geoms), None, dtype=object)
    if live.any():
        local[live] = shapely.transform(geoms[live], project)
    dropped = has & ~live  # outside --bbox: already counted
    bi = [i for i, (b, p) in enumerate(kinds) if (b or p) and not dropped[i]]
    bgeoms = local[bi] if bi else np.zeros(0, object)
    pts = np.array([g is not None and g.geom_type == "Point" for g in bgeoms], bool)
    if pts.any():
        # a building mapped as a node: a default footprint, so it is not lost
        bgeoms[pts] = shapely.buffer(bgeoms[pts], POINT_BUILDING_RADIUS_M, quad_segs=4)
        counters.bump(counters.defaults, "footprint", int(pts.sum()))
    fps = _clean(bgeoms, counters)
    outlines: list[tuple[RawFeature, Any]] = []
    parts: list[tuple[RawFeature, Any]] = []
    for i, fp in zip(bi, fps, strict=True):
        if fp is not None:
            (parts if kinds[i][1] else outlines).append((keep[i], fp))
    if not outlines and not parts:
        where = " inside --bbox" if bbox is not None else ""
        raise WorldError(f"{src}: no {what}{where}")

    # Outlines that contain parts give way to them; what no part covers stays.
    owner = _assign_parts([fp for _, fp in outlines], [fp for _, fp in parts])
    by_outline: dict[int, list[int]] = {}
    for j, i in enumerate(owner):
        if i >= 0:
            by_outline.setdefault(i, []).append(j)
    pieces: list[tuple[str, Mapping[str, Any], Any]] = []
    replaced = remainders = 0
    for i, (f, fp) in enumerate(outlines):
        mine = by_outline.get(i)
        if not mine:
            pieces.append((f.ref, f.tags, fp))
            continue
        replaced += 1
        rest = fp.difference(shapely.union_all([parts[j][1] for j in mine]))
        for k, piece in enumerate(polygons_of(rest)):
            # area / perimeter is about half the width of a thin strip
            if piece.area < 1.0 or 2 * piece.area / max(piece.length, 1e-12) < SLIVER_M:
                Counters.bump(counters.repairs, "sliver_remainders")
                continue
            remainders += 1
            pieces.append((f"{f.ref}/rest{k}", f.tags, piece))
    pieces.extend((f.ref, f.tags, fp) for f, fp in parts)
    rect = _rectangles(_obj([p[2] for p in pieces]))
    buildings: list[Building] = []
    given = {f.ref: f.kinds for f, _ in outlines if f.kinds is not None}
    for (ref, tags, fp), r in zip(pieces, rect, strict=True):
        h = resolve_heights(tags, level_m, default_m, counters)
        bk = given.get(ref) or building_kinds(tags)
        buildings.append(Building.extruded(ref, fp, h.base_m, h.top_m, "building",
                                           bk[1:], h.source, bool(r)))

    ei = [i for i, (b, p) in enumerate(kinds) if not (b or p) and not dropped[i]]
    clip = None
    if bbox is not None:
        corners = np.array([[bbox[0], bbox[1]], [bbox[2], bbox[1]], [bbox[2], bbox[3]],
                            [bbox[0], bbox[3]]])
        edge = np.concatenate([np.linspace(corners[k], corners[(k + 1) % 4], 17)[:-1]
                               for k in range(4)])
        bx, by = georef.to_local(edge[:, 0], edge[:, 1])
        clip = shapely.Polygon(np.column_stack([bx, by]))
        xy = (float(bx.min()), float(by.min()), float(bx.max()), float(by.max()))
    phys, zones = _elements([keep[i] for i in ei], [matches[i] for i in ei], local[ei],
                            counters, clip)
    _elevate_helipads(zones, buildings)
    if bbox is None:
        allb = shapely.total_bounds(_obj([b.footprint for b in (*buildings, *phys, *zones)]))
        xy = (float(allb[0]) - PAD_M, float(allb[1]) - PAD_M, float(allb[2]) + PAD_M,
              float(allb[3]) + PAD_M)
    obstacles = [*buildings, *phys]
    top = max([CEILING_M] + [b.top_m for b in obstacles])
    report = LoadReport(
        features=dict(counters.features), replaced_by_parts=replaced, remainders=remainders,
        repairs=dict(sorted(counters.repairs.items())),
        invalid_values=dict(sorted(counters.invalid_values.items())),
        defaults=dict(sorted(counters.defaults.items())), level_height_m=level_m,
        default_height_m=default_m)
    return World(obstacles, (xy[0], xy[1], 0.0, xy[2], xy[3], top), levels, src, {},
                 georef, zones, report)


def _assign_parts(outlines: Sequence[Any], parts: Sequence[Any]) -> list[int]:
    """For each part, the index of the smallest outline containing its representative point
    (-1 when none does: the part stands alone)."""
    import shapely

    if not outlines or not parts:
        return [-1] * len(parts)
    tree = shapely.STRtree(list(outlines))
    pts = shapely.point_on_surface(np.array(list(parts), dtype=object))
    hit_pt, hit_outline = tree.query(pts, predicate="within")
    areas = shapely.area(np.array(list(outlines), dtype=object))
    owner = [-1] * len(parts)
    for p, o in zip(hit_pt.tolist(), hit_outline.tolist(), strict=True):
        if owner[p] < 0 or areas[o] < areas[owner[p]]:
            owner[p] = o
    return owner


def _elements(feats: Sequence[RawFeature], matches: Sequence[Match | None], geoms: np.ndarray,
              counters: Counters, clip: Any = None) -> tuple[list[Building], list[Building]]:
    """Regulation elements: (physical obstacles, zones). Lines are buffered by the rule's
    half-width and points by its radius (one vectorised call), areas repaired like
    footprints; with ``clip`` (the --bbox in the world frame) what a buffer adds beyond it
    is cut off again."""
    import shapely

    if not len(feats):
        return [], []
    g = geoms
    ms = [m for m in matches if m is not None]
    ok = list(range(len(feats)))
    tid = shapely.get_type_id(g)
    linear = np.array([m.lines for m in ms], bool)
    radius = np.array([m.radius_m for m in ms])
    buf = linear | ((tid == 0) & (radius > 0))
    shapes = g.copy()
    if buf.any():
        src = g[buf].copy()
        ring = np.isin(shapely.get_type_id(src), (3, 6))
        src[ring] = shapely.boundary(src[ring])
        pts = shapely.get_type_id(src) == 0
        out = np.empty(len(src), dtype=object)
        if pts.any():
            out[pts] = shapely.buffer(src[pts], radius[buf][pts], quad_segs=4)
        if (~pts).any():
            # square caps and mitred joins contain the round buffer (never smaller) and
            # are cheaper to make
            out[~pts] = shapely.buffer(src[~pts], radius[buf][~pts], cap_style="square",
                                       join_style="mitre")
        if clip is not None:
            out = shapely.intersection(out, clip)
        shapes[buf] = out
    fps = _clean(shapes, counters)
    has = np.array([fp is not None for fp in fps], bool)
    rect = np.zeros(len(fps), bool)
    if has.any():
        rect[has] = _rectangles(fps[has])
    phys: list[Building] = []
    zones: list[Building] = []
    for k, m, fp, r in zip(ok, ms, fps, rect, strict=True):
        Counters.bump(counters.features, "zones" if m.zone else "elements")
        if fp is None:
            continue
        tags = feats[k].tags
        top = parse_length(tags.get("height"))
        if top is None or top <= 0:
            if "height" in tags:
                Counters.bump(counters.invalid_values, "height")
            top = m.height_m
            Counters.bump(counters.defaults, "zone_height" if m.zone else "element_height")
        base = parse_length(tags.get("min_height")) or 0.0
        if base >= top:
            base = 0.0
        b = Building.extruded(feats[k].ref, fp, base, top, m.kinds[0], m.kinds[1:],
                              rectangle=bool(r))
        (zones if m.zone else phys).append(b)
    return phys, zones


def _elevate_helipads(zones: list[Building], buildings: Sequence[Building]) -> None:
    """A helipad on a roof higher than 60 m is a ``helipad_elevated`` (Brazil's table)."""
    import shapely

    pads = [z for z in zones if "helipad" in z.kinds]
    if not pads or not buildings:
        return
    tree = shapely.STRtree([b.ground_shape() for b in buildings])
    for z in pads:
        idx = tree.query(z.ground_shape().point_on_surface(), predicate="within")
        roof = max((buildings[int(i)].top_m for i in idx), default=0.0)
        if max(roof, z.top_m) > ELEVATED_HELIPAD_M:
            kinds = ["helipad_elevated" if k == "helipad" else k for k in z.kinds]
            z.kind, z.also = kinds[0], tuple(kinds[1:])
