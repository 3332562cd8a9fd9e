"""Gazebo SDF worlds -> :class:`~utm_toolkit.geometry.world.World`.

What is read: every ``<model>`` of the ``<world>`` (nested models too), its links and their
``<collision>`` geometry (``<visual>`` only when a link has no collision): ``box``,
``cylinder``, ``sphere``, ``mesh`` (loaded with trimesh, ``<scale>`` applied) and
``polyline`` (vertical extrusions of 2D rings; rings inside others are holes, as Gazebo
triangulates them: exact prisms). Poses
compose model -> link -> collision with roll/pitch/yaw; a ``<state>`` block's model and link
poses (world frame) override the model's own, as Gazebo does when it loads a saved world.
``<plane>`` geometry is the ground and is skipped. Anything else (heightmap, polyline,
``<include>``, relative frames) is reported as an error rather than dropped, and nothing of a
world that failed to load is returned.

``<spherical_coordinates>`` (WGS84, ENU, heading 0) gives the world its georeference; the
toolkit's own ``utm:`` elements (namespace ``urn:utm-toolkit:sdf:1``, written by ``utm world
export --sdf``) restore names, regulation kinds, zones, bounds and levels.

The ``gazebo_occupancy_map`` plugin block (the paper's 2D-map plugin), if present, sets the
world's ground bounds (``map_size_x/y`` centred on the origin) and is kept in ``meta``.
"""

from __future__ import annotations

import math
import os
import warnings
import xml.etree.ElementTree as ET
from typing import Any

import numpy as np

from ...errors import WorldError
from ...io.inputs import check_file, check_number, read_bytes, shown
from ...io.limits import (
    MAX_ANGLE_RAD,
    MAX_BUILDINGS,
    MAX_COORD_M,
    MAX_DEPTH,
    MAX_SIZE_M,
    MIN_SIZE_M,
)
from ..building import Building, pose_matrix
from ..world import CEILING_M, PAPER_LEVELS, World, default_bounds
from . import LoadOptions, Source

#: SDF versions whose model/link/collision/geometry structure this loader follows.
SUPPORTED_VERSIONS = ("1.0", "1.2", "1.3", "1.4", "1.5", "1.6", "1.7", "1.8", "1.9", "1.10",
                      "1.11", "1.12")
#: Model-name prefixes that set a building's regulation kind (otherwise "building").
KIND_PREFIXES = ("helipad", "heliport", "airport", "aerodrome", "crowd", "people", "tower",
                 "powerline", "railway", "prison", "military", "industrial", "petrol")


def load_sdf(path: str, levels: tuple[float, ...] = PAPER_LEVELS) -> World:
    """Load a Gazebo ``.world``/``.sdf`` file.

    Parameters
    ----------
    path
        The file.
    levels
        Flight levels (m) to attach to the world (the paper's 55..115 m by default).

    Raises
    ------
    WorldError
        For malformed XML, an unknown SDF version, a model without geometry, unsupported
        geometry, a missing or unloadable mesh, a non-positive size or a NaN pose; the message
        names the file and the element.
    """
    if not os.path.lexists(path):
        raise WorldError(f"{path}: SDF world file does not exist")
    data = read_bytes(path, "SDF world", error=WorldError)
    root = _parse_xml(data, path)
    return _SdfReader(path, os.path.dirname(os.path.abspath(path))).load(root, levels)


def _parse_xml(data: bytes | str, name: str) -> ET.Element:
    """Parse SDF text; expat refuses entity-expansion bombs and never fetches external
    entities, so the errors are one line."""
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise WorldError(f"{name}: malformed XML ({str(exc)[:160]})") from None
    except (ValueError, RecursionError, MemoryError) as exc:
        raise WorldError(f"{name}: unreadable XML ({type(exc).__name__})") from None


class SdfLoader:
    """Gazebo ``.world``/``.sdf`` files -> :func:`load_sdf` (the paper's flight levels; the
    load options do not apply)."""

    name = "sdf"
    summary = "a Gazebo .world/.sdf file"

    def matches(self, src: str) -> bool:
        return src.lower().endswith((".world", ".sdf"))

    def load(self, src: str, options: LoadOptions) -> Source:
        return Source(load_sdf(src), None, src)


#: Namespace of the toolkit's own SDF elements (see :mod:`utm_toolkit.geometry.export`).
UTM_NS = "urn:utm-toolkit:sdf:1"


def _utm(tag: str) -> str:
    return f"{{{UTM_NS}}}{tag}"


def parse_sdf_string(text: str, name: str = "<string>",
                     levels: tuple[float, ...] = PAPER_LEVELS, base_dir: str = ".") -> World:
    """Like :func:`load_sdf` for SDF text (mesh URIs resolve against ``base_dir``)."""
    return _SdfReader(name, base_dir).load(_parse_xml(text, name), levels)


#: A <state> entry: model world pose (or None), link world poses, model scale.
_State = tuple[np.ndarray | None, dict[str, np.ndarray], list[float]]


class _SdfReader:
    def __init__(self, path: str, base_dir: str) -> None:
        self.path = path
        self.base = base_dir
        self.approx: list[str] = []

    def err(self, where: str, what: str) -> WorldError:
        return WorldError(f"{self.path}: {where}: {what}")

    # ---------------------------------------------------------------- parsing helpers
    def floats(
        self, el: ET.Element | None, n: int, where: str, default: list[float],
        limit: float = MAX_COORD_M, empty_ok: bool = True,
    ) -> list[float]:
        """``n`` numbers of an element's text, each finite with ``|v| <= limit``; the
        default when the element is absent (or empty, with ``empty_ok``)."""
        if el is None:
            return list(default)
        if el.text is None or not el.text.strip():
            if empty_ok:
                return list(default)
            raise self.err(where, f"<{el.tag}> is empty; expected {n} number(s)")
        text = el.text.strip()
        try:
            vals = [float(v) for v in text.split()]
        except ValueError:
            raise self.err(where, f"<{el.tag}> {shown(text)} is not numeric") from None
        if len(vals) != n:
            raise self.err(where, f"<{el.tag}> has {len(vals)} values, expected {n}")
        if not all(math.isfinite(v) for v in vals):
            raise self.err(where, f"<{el.tag}> {shown(text)} has NaN or infinite values")
        if any(abs(v) > limit for v in vals):
            raise self.err(where, f"<{el.tag}> {shown(text)}: values must lie within "
                           f"+-{limit:g}")
        return vals

    def pose(self, el: ET.Element | None, where: str) -> np.ndarray:
        if el is None:
            return np.eye(4)
        for attr in ("relative_to", "frame"):
            ref = el.get(attr)
            if ref not in (None, "", "world"):
                raise self.err(where, f"<pose {attr}={shown(ref)}> (named frames are not "
                               "supported)")
        v = self.floats(el, 6, where, [0.0] * 6, limit=max(MAX_COORD_M, MAX_ANGLE_RAD))
        if any(abs(x) > MAX_COORD_M for x in v[:3]) or any(abs(a) > MAX_ANGLE_RAD
                                                          for a in v[3:]):
            raise self.err(where, f"<pose> {shown(el.text)}: positions must lie within "
                           f"+-{MAX_COORD_M:g} m and angles within +-{MAX_ANGLE_RAD:g} rad")
        return pose_matrix(v[:3], v[3:])

    def size(self, el: ET.Element | None, n: int, where: str, default: list[float]
             ) -> list[float]:
        """A geometry size (m): absent -> SDF's default; present -> ``n`` numbers > 0."""
        return self.floats(el, n, where, default, limit=MAX_SIZE_M, empty_ok=False)

    # ---------------------------------------------------------------- world
    def load(self, root: ET.Element, levels: tuple[float, ...]) -> World:
        if root.tag != "sdf":
            raise self.err("root", f"expected <sdf>, found <{root.tag}>")
        ver = (root.get("version") or "").strip()
        if ver not in SUPPORTED_VERSIONS:
            raise self.err("<sdf>", f"unknown SDF version {ver!r}; supported: "
                           f"{', '.join(SUPPORTED_VERSIONS)}")
        worlds = root.findall("world")
        models_root: ET.Element
        if worlds:
            if len(worlds) > 1:
                raise self.err("<sdf>", f"{len(worlds)} <world> elements; expected one")
            models_root = worlds[0]
        elif root.findall("model"):
            models_root = root  # a bare model file
        else:
            raise self.err("<sdf>", "no <world> or <model> element")
        for inc in models_root.findall("include"):
            uri = (inc.findtext("uri") or "").strip()
            raise self.err(f"<include> {uri!r}",
                           "included models are not supported; inline the model")
        state = self._state(models_root)
        buildings: list[Building] = []
        statics: dict[str, bool] = {}
        self.zones: list[Building] = []
        for m in models_root.findall("model"):
            self._model(m, np.eye(4), "", state, buildings, statics, top=True)
        meta: dict[str, object] = {"sdf_version": ver, "static": statics}
        bounds = default_bounds(buildings, zmax=max([CEILING_M] + [b.top_m for b in buildings]))
        plug = self._map_plugin(models_root)
        if plug:
            meta["map_plugin"] = plug
            where = "<plugin gazebo_occupancy_map>"
            sx, sy = (check_number(plug.get(k, 10.0), f"{self.path}: {where} <{k}>", 0.0,
                                   2 * MAX_COORD_M, lo_open=True, unit="m", error=WorldError)
                      for k in ("map_size_x", "map_size_y"))
            cx, cy = (check_number(plug.get(k, 0.0), f"{self.path}: {where} <{k}>",
                                   -MAX_COORD_M, MAX_COORD_M, unit="m", error=WorldError)
                      for k in ("init_robot_x", "init_robot_y"))
            bounds = (cx - sx / 2, cy - sy / 2, 0.0, cx + sx / 2, cy + sy / 2, CEILING_M)
        if self.approx:
            meta["approximations"] = list(self.approx)
        georef = self._georef(models_root)
        mine = models_root.find(_utm("world"))
        if mine is not None:
            try:
                if mine.get("bounds"):
                    bounds = tuple(float(v) for v in mine.get("bounds", "").split())  # type: ignore[assignment]
                if mine.get("levels") is not None:
                    levels = tuple(float(v) for v in (mine.get("levels") or "").split())
            except ValueError:
                raise self.err("<utm:world>", "bounds and levels must be numbers") from None
        return World(buildings, bounds, tuple(levels), self.path, meta, georef, self.zones)

    def _georef(self, w: ET.Element) -> Any:
        sc = w.find("spherical_coordinates")
        if sc is None:
            return None
        from ..georef import Georef

        model = (sc.findtext("surface_model") or "EARTH_WGS84").strip()
        frame = (sc.findtext("world_frame_orientation") or "ENU").strip()
        where = "<spherical_coordinates>"
        if model != "EARTH_WGS84" or frame != "ENU":
            raise self.err(where, f"surface {model!r} / frame {frame!r}: only EARTH_WGS84 "
                           "with an ENU world frame is supported")
        lat = self.floats(sc.find("latitude_deg"), 1, where, [0.0])[0]
        lon = self.floats(sc.find("longitude_deg"), 1, where, [0.0])[0]
        heading = self.floats(sc.find("heading_deg"), 1, where, [0.0])[0]
        if abs(heading) > 1e-12:
            raise self.err(where, f"heading_deg {heading:g}: only 0 (x east) is supported")
        return Georef.centred(lat, lon)

    def _map_plugin(self, w: ET.Element) -> dict[str, float]:
        for p in w.findall("plugin"):
            if "2Dmap" in (p.get("filename") or "") or p.get("name") == "gazebo_occupancy_map":
                out: dict[str, float] = {}
                for child in p:
                    try:
                        out[child.tag] = float((child.text or "").strip())
                    except ValueError:
                        continue
                return out
        return {}

    def _state(self, w: ET.Element) -> dict[str, _State]:
        out: dict[str, _State] = {}
        for st in w.findall("state"):
            for m in st.findall("model"):
                name = m.get("name", "")
                where = f"<state> model {name!r}"
                pose = self.pose(m.find("pose"), where) if m.find("pose") is not None else None
                links = {
                    ln.get("name", ""): self.pose(
                        ln.find("pose"), f"{where} link {ln.get('name')!r}")
                    for ln in m.findall("link") if ln.find("pose") is not None
                }
                scale = self.floats(m.find("scale"), 3, where, [1.0, 1.0, 1.0],
                                    limit=MAX_SIZE_M)
                if not all(s > 0 for s in scale):
                    raise self.err(where, f"<scale> must be > 0, got {shown(scale)}")
                out[name] = (pose, links, scale)
        return out

    # ---------------------------------------------------------------- models
    def _model(self, m: ET.Element, parent: np.ndarray, prefix: str, state: dict[str, Any],
               out: list[Building], statics: dict[str, bool], top: bool,
               depth: int = 1) -> None:
        name = m.get("name")
        if not name:
            raise self.err("<model>", "a model has no name attribute")
        full = prefix + name
        where = f"model {shown(full)}"
        if depth > MAX_DEPTH:
            raise self.err(where, f"models nested deeper than {MAX_DEPTH} levels")
        T = parent @ self.pose(m.find("pose"), where)
        st = state.get(full) if top else None
        link_state: dict[str, np.ndarray] = {}
        scale = [1.0, 1.0, 1.0]
        if st is not None:
            if st[0] is not None:
                T = st[0]
            link_state = st[1]
            scale = st[2] or scale
        statics[full] = (m.findtext("static") or "0").strip().lower() in ("1", "true")
        n_before = len(out)
        ground_only = False
        kinds = (m.findtext(_utm("kinds")) or "").split()
        kind = kinds[0] if kinds else _kind_of(name)
        zone = (m.findtext(_utm("zone")) or "").strip().lower() == "true"
        if zone:
            sink, out = out, []
        for ln in m.findall("link"):
            lname = ln.get("name", "")
            lwhere = f"{where} link {lname!r}"
            LT = link_state.get(lname)
            if LT is None:
                LT = T @ self.pose(ln.find("pose"), lwhere)
            geoms = ln.findall("collision") or ln.findall("visual")
            for g in geoms:
                gwhere = f"{lwhere} {g.tag} {g.get('name', '')!r}"
                GT = LT @ self.pose(g.find("pose"), gwhere)
                bname = f"{full}/{lname}/{g.get('name', '')}"
                b = self._geometry(g.find("geometry"), GT, scale, bname, kind, gwhere)
                if b is None:
                    ground_only = True
                else:
                    out.append(b)
                    if len(out) > MAX_BUILDINGS:
                        raise self.err(where, f"more than {MAX_BUILDINGS} geometries; a "
                                       "world may have that many buildings")
        for sub in m.findall("model"):
            self._model(sub, T, full + "::", state, out, statics, top=False, depth=depth + 1)
        new = out[n_before:] if not zone else out
        if not new and not ground_only:
            raise self.err(where, "has no geometry (no link with a <collision> or <visual>)")
        own = (m.findtext(_utm("name")) or "").strip()
        source = (m.findtext(_utm("height_source")) or "").strip()
        for k, b in enumerate(new):
            b.also = tuple(x for x in kinds[1:] if x != b.kind)
            b.height_source = source
            if own:
                b.name = own if len(new) == 1 else f"{own}#{k}"
        if zone:
            self.zones.extend(out)
            out = sink

    def _geometry(self, geo: ET.Element | None, T: np.ndarray, scale: list[float], name: str,
                  kind: str, where: str) -> Building | None:
        if geo is None or len(geo) == 0:
            raise self.err(where, "has no <geometry>")
        shape = geo[0]
        if shape.tag == "polyline":
            return self._polyline(geo, T, scale, name, kind, where)
        S = np.diag([*scale, 1.0])
        try:
            if shape.tag == "plane":
                return None  # the ground
            if shape.tag == "box":
                size = self.size(shape.find("size"), 3, f"{where} <box>", [1.0, 1.0, 1.0])
                size = [s * k for s, k in zip(size, scale, strict=True)]
                if not all(s > 0 for s in size):
                    raise self.err(f"{where} <box>", f"<size> must be > 0 m, got "
                                   f"{shown(size)}")
                return Building.box(name, size, (0, 0, 0), kind=kind, transform=T)
            if shape.tag == "cylinder":
                r = self.size(shape.find("radius"), 1, f"{where} <cylinder>", [0.5])[0]
                L = self.size(shape.find("length"), 1, f"{where} <cylinder>", [1.0])[0]
                if r <= 0 or L <= 0:
                    raise self.err(f"{where} <cylinder>",
                                   f"radius and length must be > 0 m, got {r:g}, {L:g}")
                if abs(scale[0] - scale[1]) > 1e-12:
                    raise self.err(where, f"non-uniform x/y <scale> {scale} on a cylinder")
                return Building.cylinder_building(name, r * scale[0], L * scale[2], (0, 0, 0),
                                                  kind=kind, transform=T)
            if shape.tag == "sphere":
                import trimesh

                r = self.size(shape.find("radius"), 1, f"{where} <sphere>", [0.5])[0]
                if not MIN_SIZE_M <= r * max(scale) <= MAX_SIZE_M or r * min(scale) <= 0:
                    raise self.err(f"{where} <sphere>", f"radius must be in [{MIN_SIZE_M:g}, "
                                   f"{MAX_SIZE_M:g}] m, got {r:g}")
                mesh = trimesh.creation.icosphere(subdivisions=3, radius=r)
                # An icosphere is inscribed: scale so it contains the true sphere.
                mesh.apply_scale(1.0 / np.cos(np.pi / 5 / 4))
                mesh.apply_transform(T @ S)
                return Building.from_mesh(name, mesh, kind)
            if shape.tag == "mesh":
                return self._mesh(shape, T @ S, name, kind, where)
        except WorldError as exc:
            if str(exc).startswith(self.path):
                raise
            raise self.err(where, str(exc)) from None
        raise self.err(where, f"unsupported geometry <{shape.tag[:40]}>; supported: box, cylinder, "
                       "sphere, mesh, polyline, plane (ground)")

    def _polyline(self, geo: ET.Element, T: np.ndarray, scale: list[float], name: str,
                  kind: str, where: str) -> Building:
        """A prism from <polyline> rings (2D points, one height): rings inside an odd number
        of others are holes."""
        from shapely.geometry import MultiPolygon, Polygon

        if abs(T[2, 2] - 1.0) > 1e-9:
            raise self.err(where, "<polyline> must stand upright (its pose may only turn about "
                           "z)")
        rings: list[np.ndarray] = []
        heights: list[float] = []
        for k, pl in enumerate(geo.findall("polyline")):
            pw = f"{where} <polyline> {k + 1}"
            pts = [self.floats(p, 2, pw, [0.0, 0.0]) for p in pl.findall("point")]
            if len(pts) < 3:
                raise self.err(pw, f"needs >= 3 <point>s, got {len(pts)}")
            h = self.floats(pl.find("height"), 1, pw, [1.0])[0] * scale[2]
            if h <= 0:
                raise self.err(pw, f"<height> must be > 0 m, got {h:g}")
            xy = np.asarray(pts) * np.asarray(scale[:2])
            xy = xy @ T[:2, :2].T + T[:2, 3]
            rings.append(xy)
            heights.append(h)
        if len(set(heights)) > 1:
            raise self.err(where, f"<polyline>s of one geometry have different heights "
                           f"{sorted(set(heights))}; give each its own <collision>")
        polys = [Polygon(r) for r in rings]
        if not all(p.is_valid and p.area > 0 for p in polys):
            raise self.err(where, "a <polyline> ring is self-intersecting or has no area")
        order = sorted(range(len(polys)), key=lambda i: -polys[i].area)
        depth = {i: sum(1 for j in order if j != i and polys[j].area > polys[i].area
                        and polys[j].contains(polys[i])) for i in order}
        shells = []
        for i in order:
            if depth[i] % 2 == 0:
                holes = [rings[j] for j in order if depth[j] == depth[i] + 1
                         and polys[i].contains(polys[j])]
                shells.append(Polygon(rings[i], holes))
        fp = shells[0] if len(shells) == 1 else MultiPolygon(shells)
        if not fp.is_valid:
            raise self.err(where, "<polyline> rings overlap without nesting")
        return Building.prism(name, fp, heights[0], float(T[2, 3]), kind)

    def _mesh(self, shape: ET.Element, T: np.ndarray, name: str, kind: str, where: str) -> Building:
        import trimesh

        uri = (shape.findtext("uri") or "").strip()
        if not uri:
            raise self.err(f"{where} <mesh>", "has no <uri>")
        path = self._resolve(uri)
        if path is None:
            raise self.err(f"{where} <mesh>", f"mesh file {shown(uri)} does not exist")
        # a regular file within the cap before trimesh opens it ("mesh file PATH: is a FIFO")
        check_file(path, "mesh file", error=lambda m: self.err(f"{where} <mesh>", m))
        sc = self.floats(shape.find("scale"), 3, f"{where} <mesh>", [1.0, 1.0, 1.0],
                         limit=MAX_SIZE_M)
        if not all(s > 0 for s in sc):
            raise self.err(f"{where} <mesh>", f"<scale> must be > 0, got {shown(sc)}")
        try:
            # numpy warnings on absurd vertices would print lines of their own; the
            # vertices are checked just below
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                mesh = trimesh.load(path, force="mesh")
        except Exception as exc:  # trimesh raises many types for bad files
            raise self.err(f"{where} <mesh>", f"mesh file {shown(uri)} does not load "
                           f"({str(exc)[:100]})") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise self.err(f"{where} <mesh>", f"mesh file {shown(uri)} has no triangles")
        v = np.asarray(mesh.vertices, float)
        if not np.isfinite(v).all() or np.abs(v).max() > MAX_COORD_M:
            raise self.err(f"{where} <mesh>", f"mesh file {shown(uri)} has a NaN, infinite or "
                           f"farther than {MAX_COORD_M:g} m vertex")
        mesh.apply_transform(T @ np.diag([*sc, 1.0]))
        if not mesh.is_watertight:
            # Gazebo meshes are often open; the convex hull contains them, so clearances
            # measured against it are conservative. Recorded in meta['approximations'].
            # qhull fails on flat or degenerate point sets: those have no inside at all.
            sv = np.linalg.svd(mesh.vertices - mesh.vertices.mean(axis=0), compute_uv=False)
            if len(mesh.vertices) < 4 or not sv[2] > 1e-9 * sv[0]:
                raise self.err(f"{where} <mesh>", f"mesh file {shown(uri)} is open and flat "
                               "(its vertices do not span a volume); expected a solid")
            try:
                mesh = mesh.convex_hull
            except Exception as exc:  # scipy's QhullError and friends
                raise self.err(f"{where} <mesh>", f"convex hull of open mesh {shown(uri)} "
                               f"failed ({type(exc).__name__})") from None
            self.approx.append(f"{where}: open mesh {shown(uri)} replaced by its convex hull")
        return Building.from_mesh(name, mesh, kind)

    def _resolve(self, uri: str) -> str | None:
        if uri.startswith("file://"):
            cand = [uri[len("file://"):]]
        elif uri.startswith("model://"):
            rel = uri[len("model://"):]
            dirs = [os.path.join(self.base, "models"), self.base]
            dirs += [d for d in os.environ.get("GAZEBO_MODEL_PATH", "").split(os.pathsep) if d]
            cand = [os.path.join(d, rel) for d in dirs]
        else:
            cand = [uri]
        for c in cand:
            p = c if os.path.isabs(c) else os.path.join(self.base, c)
            if os.path.exists(p):  # a folder or device is refused by the caller, by name
                return p
        return None


def _kind_of(model_name: str) -> str:
    low = model_name.lower()
    for k in KIND_PREFIXES:
        if low.startswith(k):
            return k
    return "building"
