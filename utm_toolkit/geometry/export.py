"""Worlds and routes out to other tools: GeoJSON (WGS84), Gazebo SDF, glTF binary (GLB).

- :func:`route_geojson`: a planned route as a GeoJSON LineString of ``[lon, lat, z]`` (deg,
  deg, m above ground; docs/ARCHITECTURE.md, "Georeference"), its properties the ``utm plan --json``
  object.
- :func:`world_geojson`: every building and zone footprint as a (Multi)Polygon with its
  ``height``/``min_height`` (m) and kinds (``utm:kinds``, ``utm:zone``), which the GeoJSON
  loader reads back as the same world.
- :func:`write_sdf`: a Gazebo SDF world: boxes as ``<box>``, cylinders as ``<cylinder>``,
  prisms as ``<polyline>`` extrusions (one ``<polyline>`` per ring, holes included, as
  Gazebo triangulates them), other meshes as STL files beside it. The georeference goes into
  ``<spherical_coordinates>`` (Gazebo's own WGS84 anchor, ENU), kinds, zones, names, bounds
  and levels into ``utm:`` elements (namespace :data:`UTM_NS`, which Gazebo ignores), so the
  SDF loader rebuilds the same world.
- :func:`write_glb`: building meshes for Blender, three.js, Cesium: glTF is y-up, so the
  world's ENU (x east, y north, z up) becomes glTF (x east, y up, z south).

Coordinates are written with 6 decimals in SDF (1 um) and full float precision in GeoJSON
(far more than the 7 decimals, ~1 cm, asked for).
"""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..io.outputs import atomic_write, check_output_dir, check_output_file
from .building import Building, polygons_of, rpy_from_matrix

if TYPE_CHECKING:  # pragma: no cover
    from .georef import Georef
    from .world import World

#: XML namespace of the toolkit's own SDF elements.
UTM_NS = "urn:utm-toolkit:sdf:1"


def _need_georef(world: World, what: str) -> Georef:
    if world.georef is None:
        raise InputError(f"world {world.source or '(unnamed)'!r} has no georeference (it is "
                         f"synthetic); {what} needs a world loaded from geodata (OSM, GeoJSON, "
                         "GeoParquet, or an SDF with <spherical_coordinates>)")
    return world.georef


def _write_text(path: str | os.PathLike[str], text: str, what: str) -> Path:
    """``text`` to ``path`` through a temporary file (a failed write leaves nothing); its
    folder is created when missing. OutputError (one line) when it cannot be written."""
    check_output_file(path, what, create_parent=True)
    return atomic_write(path, text, what)


# ============================================================================ GeoJSON
def route_geojson(plan_json: Mapping[str, Any], georef: Georef) -> dict[str, Any]:
    """A FeatureCollection with the route of ``plan_json`` (the ``utm plan --json`` object)
    as a LineString of ``[lon, lat, z]``; its properties are the plan object and the frame.
    An unsolved plan gives a feature with a null geometry."""
    wps = plan_json.get("waypoints") or []
    geometry = None
    if len(wps):
        ll = georef.points_to_wgs84(np.asarray(wps, float))
        geometry = {"type": "LineString" if len(ll) > 1 else "Point",
                    "coordinates": ll.tolist() if len(ll) > 1 else ll[0].tolist()}
    props = dict(plan_json)
    props["frame"] = georef.to_json()
    return {"type": "FeatureCollection",
            "features": [{"type": "Feature", "geometry": geometry, "properties": props}]}


def write_route_geojson(path: str | os.PathLike[str], plan_json: Mapping[str, Any],
                        georef: Georef) -> Path:
    """Write :func:`route_geojson` to ``path``."""
    doc = route_geojson(plan_json, georef)
    return _write_text(path, json.dumps(doc, allow_nan=False), "the route GeoJSON")


def world_geojson(world: World) -> dict[str, Any]:
    """Every building and zone of a georeferenced world as GeoJSON features (WGS84)."""
    import shapely
    from shapely.geometry import mapping

    g = _need_georef(world, "a GeoJSON export")
    items = [(b, False) for b in world.buildings] + [(z, True) for z in world.zones]
    shapes = np.empty(len(items), dtype=object)
    shapes[:] = [b.ground_shape() for b, _ in items]

    def to_wgs(xy: np.ndarray) -> np.ndarray:
        lon, lat = g.to_wgs84(xy[:, 0], xy[:, 1])
        return np.column_stack([lon, lat])

    ll = shapely.transform(shapes, to_wgs) if len(shapes) else shapes
    feats = []
    for (b, zone), geom in zip(items, ll, strict=True):
        lo, hi = b.bounds
        props: dict[str, Any] = {"name": b.name, "utm:kinds": list(b.kinds),
                                 "utm:zone": zone, "height": float(hi[2]),
                                 "min_height": float(lo[2])}
        if b.kind == "building" and not zone:
            props["building"] = "yes"
        if b.height_source:
            props["height_source"] = b.height_source
        feats.append({"type": "Feature", "id": b.name, "geometry": mapping(geom),
                      "properties": props})
    return {"type": "FeatureCollection", "features": feats,
            "properties": {"source": world.source, "frame": g.to_json(),
                           "attribution": _attribution(world)}}


def _attribution(world: World) -> str:
    low = world.source.lower()
    if low.endswith((".pbf", ".osm", ".osm.gz", ".osm.bz2")) or low in ("helsinki",):
        return "© OpenStreetMap contributors, ODbL 1.0"
    return ""


def write_world_geojson(path: str | os.PathLike[str], world: World) -> Path:
    """Write :func:`world_geojson` to ``path``."""
    return _write_text(path, json.dumps(world_geojson(world), allow_nan=False),
                       "the world GeoJSON")


# ============================================================================ SDF
def _f(v: float) -> str:
    return f"{float(v):.6f}".rstrip("0").rstrip(".") if math.isfinite(v) else "0"


def _sub(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
    el = ET.SubElement(parent, tag)
    if text is not None:
        el.text = text
    return el


def _utm(tag: str) -> str:
    return f"{{{UTM_NS}}}{tag}"


def _pose(T: np.ndarray) -> str:
    r, p, y = rpy_from_matrix(T[:3, :3])
    return " ".join(_f(v) for v in (*T[:3, 3], r, p, y))


def _geometries(b: Building, mesh_file: str | None) -> list[tuple[ET.Element, str]]:
    """The <geometry> elements of a building with their <pose> texts (a prism is one
    geometry: all its rings share its base and height)."""
    out: list[tuple[ET.Element, str]] = []
    if b.analytic_box:
        assert b.box_transform is not None and b.box_extents is not None
        g = ET.Element("geometry")
        _sub(_sub(g, "box"), "size", " ".join(_f(v) for v in b.box_extents))
        out.append((g, _pose(b.box_transform)))
    elif b.is_cylinder:
        assert b.cylinder_transform is not None and b.cylinder is not None
        g = ET.Element("geometry")
        c = _sub(g, "cylinder")
        _sub(c, "radius", _f(b.cylinder[0]))
        _sub(c, "length", _f(b.cylinder[1]))
        out.append((g, _pose(b.cylinder_transform)))
    elif b.is_prism:
        g = ET.Element("geometry")
        h = _f(b.top_m - b.base_m)
        for poly in polygons_of(b.footprint):
            for ring in (poly.exterior, *poly.interiors):
                pl = _sub(g, "polyline")
                for x, y in np.asarray(ring.coords)[:-1, :2]:
                    _sub(pl, "point", f"{_f(x)} {_f(y)}")
                _sub(pl, "height", h)
        out.append((g, f"0 0 {_f(b.base_m)} 0 0 0"))
    else:
        assert mesh_file is not None
        g = ET.Element("geometry")
        _sub(_sub(g, "mesh"), "uri", mesh_file)
        out.append((g, "0 0 0 0 0 0"))
    return out


def world_sdf(world: World, mesh_dir: str | os.PathLike[str] | None = None,
              mesh_prefix: str = "") -> str:
    """The SDF text of ``world`` (module docstring). Mesh buildings are written as STL files
    into ``mesh_dir`` and referenced as ``mesh_prefix + name.stl``."""
    ET.register_namespace("utm", UTM_NS)
    root = ET.Element("sdf", {"version": "1.7"})
    w = _sub(root, "world")
    w.set("name", _node(Path(world.source).stem or "world") if world.source else "world")
    if world.georef is not None:
        sc = _sub(w, "spherical_coordinates")
        _sub(sc, "surface_model", "EARTH_WGS84")
        _sub(sc, "world_frame_orientation", "ENU")
        _sub(sc, "latitude_deg", repr(world.georef.origin_lat))
        _sub(sc, "longitude_deg", repr(world.georef.origin_lon))
        _sub(sc, "elevation", "0")
        _sub(sc, "heading_deg", "0")
    meta = _sub(w, _utm("world"))
    meta.set("bounds", " ".join(repr(float(v)) for v in world.bounds))
    meta.set("levels", " ".join(repr(float(v)) for v in world.levels))
    if world.georef is not None:
        meta.set("proj", world.georef.proj)
    used: set[str] = set()
    for zone, items in ((False, world.buildings), (True, world.zones)):
        for b in items:
            name = _node(b.name)
            k = 2
            base = name
            while name in used:
                name, k = f"{base}_{k}", k + 1
            used.add(name)
            m = _sub(w, "model")
            m.set("name", name)
            _sub(m, "static", "true")
            _sub(m, _utm("name"), b.name)
            _sub(m, _utm("kinds"), " ".join(b.kinds))
            if zone:
                _sub(m, _utm("zone"), "true")
            if b.height_source:
                _sub(m, _utm("height_source"), b.height_source)
            mesh_file = None
            if not (b.analytic_box or b.is_cylinder or b.is_prism):
                if mesh_dir is None:
                    raise InputError(f"building {b.name!r} is a mesh; an SDF export needs a "
                                     "directory for its STL file")
                check_output_dir(mesh_dir, "SDF mesh folder")
                stl = b.mesh.export(file_type="stl")  # binary STL: bytes
                assert isinstance(stl, bytes)
                atomic_write(Path(mesh_dir) / f"{name}.stl", stl, "SDF mesh file")
                mesh_file = f"{mesh_prefix}{name}.stl"
            link = _sub(m, "link")
            link.set("name", "link")
            for i, (geom, pose) in enumerate(_geometries(b, mesh_file)):
                # zones are regulation areas, not obstacles: drawn, never collided with
                for tag in (("visual",) if zone else ("collision", "visual")):
                    el = _sub(link, tag)
                    el.set("name", f"{tag}_{i}")
                    _sub(el, "pose", pose)
                    el.append(_copy(geom))
    ET.indent(root, space=" ")
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _copy(el: ET.Element) -> ET.Element:
    out = ET.Element(el.tag, el.attrib)
    out.text = el.text
    for c in el:
        out.append(_copy(c))
    return out


def _node(name: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", str(name)).strip("_") or "model"


def write_sdf(path: str | os.PathLike[str], world: World) -> Path:
    """Write :func:`world_sdf` to ``path`` (mesh buildings into ``<stem>_meshes/``)."""
    p = Path(path)
    mesh_dir = p.parent / f"{p.stem}_meshes"
    has_mesh = any(not (b.analytic_box or b.is_cylinder or b.is_prism)
                   for b in (*world.buildings, *world.zones))
    text = world_sdf(world, mesh_dir if has_mesh else None, f"{p.stem}_meshes/")
    return _write_text(p, text, "the SDF world")


# ============================================================================ GLB
def write_glb(path: str | os.PathLike[str], world: World) -> Path:
    """The buildings' meshes as one glTF binary scene (one node per building, named after
    it), turned from ENU z-up to glTF's y-up."""
    import trimesh

    if not world.buildings:
        raise InputError(f"world {world.source!r} has no buildings to export")
    scene = trimesh.Scene()
    for b in world.buildings:
        scene.add_geometry(b.mesh.copy(), node_name=_node(b.name), geom_name=_node(b.name))
    z_up_to_y_up = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], float)
    scene.apply_transform(z_up_to_y_up)
    check_output_file(path, "the GLB scene", create_parent=True)
    return atomic_write(path, scene.export(file_type="glb"), "the GLB scene")
