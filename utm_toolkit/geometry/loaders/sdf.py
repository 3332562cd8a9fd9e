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

Two readers, one result: the streaming reader (:class:`_StreamReader`) reads each model as
its element ends (ElementTree's incremental parse, the element then cleared) and converts,
checks and poses the boxes of the whole world at once; anything it does not read the same
way (nested models, a saved state it meets after the models it names, includes, values out
of bounds, errors) goes to the element-tree reader (:class:`_SdfReader`), which reads the
file again and gives the World or the error it always gave.
"""

from __future__ import annotations

import gc
import math
import os
import warnings
import xml.etree.ElementTree as ET
from itertools import chain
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
    return _load_bytes(data, path, levels, os.path.dirname(os.path.abspath(path)))


def _load_bytes(data: bytes | str, name: str, levels: tuple[float, ...], base_dir: str
                ) -> World:
    """The streaming reader when it accepts the file, else the element-tree reader (which
    raises the exact error of a file the streaming reader refused)."""
    fast = _StreamReader(name, base_dir).read(data, levels)
    if fast is not None:
        return fast
    return _SdfReader(name, base_dir).load(_parse_xml(data, name), levels)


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
        """Whether ``src`` names a ``.world`` or ``.sdf`` file."""
        return src.lower().endswith((".world", ".sdf"))

    def load(self, src: str, options: LoadOptions) -> Source:
        """The world of a Gazebo ``.world``/``.sdf`` file."""
        return Source(load_sdf(src), None, src)


#: Namespace of the toolkit's own SDF elements (see :mod:`utm_toolkit.geometry.export`).
UTM_NS = "urn:utm-toolkit:sdf:1"


def _utm(tag: str) -> str:
    return f"{{{UTM_NS}}}{tag}"


def parse_sdf_string(text: str, name: str = "<string>",
                     levels: tuple[float, ...] = PAPER_LEVELS, base_dir: str = ".") -> World:
    """Like :func:`load_sdf` for SDF text (mesh URIs resolve against ``base_dir``)."""
    return _load_bytes(text, name, levels, base_dir)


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
        return self.finish(models_root, buildings, {"sdf_version": ver, "static": statics},
                           levels)

    def finish(self, models_root: ET.Element, buildings: list[Building],
               meta: dict[str, object], levels: tuple[float, ...]) -> World:
        """The World of the models read: bounds, the map plugin, georeference and our own
        elements of ``models_root``."""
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
            out.update(self.state_entries(st))
        return out

    def state_entries(self, st: ET.Element) -> dict[str, _State]:
        """The model entries of one ``<state>`` element, by model name."""
        out: dict[str, _State] = {}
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


# ==================================================================== streaming reader
class _RefusedError(Exception):
    """The streaming reader leaves the file to the element-tree reader."""


#: Elements the streaming reader leaves to the element-tree reader (refused there, by name).
_TREE_ONLY = frozenset({"include"})
_U_NAME, _U_KINDS, _U_ZONE, _U_SOURCE = (_utm(t) for t in ("name", "kinds", "zone",
                                                             "height_source"))
_ZERO6 = (0.0,) * 6
_ONE3 = (1.0, 1.0, 1.0)
_FRAMES_OK = (None, "", "world")


class _ModelRecord:
    """A top-level model as the streaming reader read it: either its boxes (the range
    ``start:stop`` of the reader's box rows) or the buildings and zones the element-tree
    reader made of it (``built``)."""

    __slots__ = ("name", "static", "zone", "kinds", "also", "source", "own", "start", "stop",
                 "built", "built_zones")

    def __init__(self, name: str, start: int) -> None:
        self.name = name
        self.start = self.stop = start
        self.static = self.zone = False
        self.kinds: tuple[str, ...] = ("building",)
        self.also: tuple[str, ...] = ()
        self.source = self.own = ""
        self.built: list[Building] | None = None
        self.built_zones: list[Building] = []


class _StreamReader:
    """One incremental pass over the file (ElementTree's ``iterparse``): each model is read
    when its element ends and then cleared, so the document is never held as a tree. Boxes,
    what city worlds are made of, stay text until the end, where their numbers are converted,
    checked and posed for the whole world at once (:meth:`Building.posed_boxes`); a model of
    other geometry goes through the element-tree reader's own code. Anything it does not
    handle the same way (nested models, a saved state, includes, a value out of bounds,
    malformed XML) makes :meth:`read` return None: the element-tree reader then reads the
    file and raises its exact error, if any."""

    def __init__(self, path: str, base_dir: str) -> None:
        self.path = path
        self.tree = _SdfReader(path, base_dir)
        self.records: dict[int, tuple[ET.Element, _ModelRecord | None]] = {}
        self.state: dict[str, _State] = {}
        self.done: set[str] = set()
        # one row per box: the texts of its model, link and collision poses, its size text
        # and its name
        self.pm: list[str | None] = []
        self.pl: list[str | None] = []
        self.pc: list[str | None] = []
        self.size: list[str | None] = []
        self.names: list[str] = []

    def read(self, data: bytes | str, levels: tuple[float, ...]) -> World | None:
        import io

        src: io.BytesIO | io.StringIO = (io.BytesIO(data) if isinstance(data, bytes)
                                         else io.StringIO(data))
        # The parse allocates a million small objects and frees them by reference counts;
        # the cycle collector would walk the growing heap again and again (twice the time)
        # and finds nothing to collect here.
        paused = gc.isenabled()
        gc.disable()
        try:
            it = ET.iterparse(src, events=("end",))
            for _, el in it:
                tag = el.tag
                if tag == "model":
                    if self._model(el):
                        el.clear()
                elif tag == "state":
                    self._saved_state(el)
                elif tag in _TREE_ONLY:
                    return None
            return self._world(it.root, levels)  # type: ignore[attr-defined]
        except (_RefusedError, WorldError, ET.ParseError, ValueError, RecursionError, MemoryError):
            return None
        finally:
            if paused:
                gc.enable()

    # ---------------------------------------------------------------- one model
    def _saved_state(self, st: ET.Element) -> None:
        """A ``<state>``: the models after it that it names go through the tree reader's
        code with it; one it names that was read before it refuses the stream."""
        entries = self.tree.state_entries(st)
        if not self.done.isdisjoint(entries):
            raise _RefusedError
        self.state.update(entries)

    def _model(self, m: ET.Element) -> bool:
        """Read a model element that just ended; False when it must be kept whole (a
        model without geometry: a ``<state>``'s entry, or an error of the tree reader's)."""
        name = m.get("name")
        if not name:
            raise _RefusedError
        rec = _ModelRecord(name, len(self.names))
        pose: str | None = None
        texts: dict[str, str] = {}
        links: list[ET.Element] = []
        have_pose = False
        for c in m:
            tag = c.tag
            if tag == "link":
                links.append(c)
            elif tag == "pose":
                if not have_pose:
                    pose, have_pose = _pose_text(c), True
            elif tag == "model":
                raise _RefusedError  # nested models compose poses: the tree reader's
            elif tag not in texts:
                texts[tag] = c.text or ""
        rec.static = texts.get("static", "0").strip().lower() in ("1", "true")
        kinds = texts.get(_U_KINDS, "").split()
        rec.kinds = tuple(kinds) if kinds else (_kind_of(name),)
        rec.also = tuple(x for x in kinds[1:] if x != kinds[0]) if len(kinds) > 1 else ()
        rec.zone = texts.get(_U_ZONE, "").strip().lower() == "true"
        rec.source = texts.get(_U_SOURCE, "").strip()
        rec.own = texts.get(_U_NAME, "").strip()
        if name in self.state:
            self._built(m, rec)
            return True
        ground_only = False
        boxes = 0
        for ln in links:
            lname = ln.get("name", "")
            lpose: str | None = None
            lp = ln.find("pose")
            if lp is not None:
                lpose = _pose_text(lp)
            geoms = ln.findall("collision") or ln.findall("visual")
            for g in geoms:
                geo = g.find("geometry")
                if geo is None or len(geo) == 0:
                    raise _RefusedError
                shape = geo[0]
                if shape.tag == "plane":
                    ground_only = True
                    continue
                if shape.tag != "box":
                    self._built(m, rec)
                    return True
                gp = g.find("pose")
                se = shape.find("size")
                self.pm.append(pose)
                self.pl.append(lpose)
                self.pc.append(None if gp is None else _pose_text(gp))
                self.size.append(None if se is None else (se.text or ""))
                self.names.append(f"{name}/{lname}/{g.get('name', '')}")
                boxes += 1
        if not boxes and not ground_only:
            self.records[id(m)] = (m, None)
            return False
        rec.stop = len(self.names)
        if rec.stop > MAX_BUILDINGS:
            raise _RefusedError
        self.records[id(m)] = (m, rec)
        if boxes:  # a saved pose changes nothing of the ground
            self.done.add(name)
        return True

    def _built(self, m: ET.Element, rec: _ModelRecord) -> None:
        """A model of other geometry than boxes: the element-tree reader's own code."""
        del self.pm[rec.start:], self.pl[rec.start:], self.pc[rec.start:]
        del self.size[rec.start:], self.names[rec.start:]
        rec.start = rec.stop = len(self.names)
        out: list[Building] = []
        self.tree.zones = []
        self.tree._model(m, np.eye(4), "", self.state, out, {}, top=True)
        rec.built, rec.built_zones = out, self.tree.zones
        self.records[id(m)] = (m, rec)
        if out or rec.built_zones:
            self.done.add(rec.name)

    # ---------------------------------------------------------------- the world
    def _world(self, root: ET.Element, levels: tuple[float, ...]) -> World:
        if root.tag != "sdf" or (root.get("version") or "").strip() not in SUPPORTED_VERSIONS:
            raise _RefusedError
        worlds = root.findall("world")
        if len(worlds) > 1 or not (worlds or root.findall("model")):
            raise _RefusedError
        models_root = worlds[0] if worlds else root
        used: list[_ModelRecord] = []
        for m in models_root.findall("model"):
            rec = self.records[id(m)][1]
            if rec is None:
                raise _RefusedError  # a model without geometry: the tree reader's message
            used.append(rec)
        rows: list[int] = []
        names: list[str] = []
        kinds: list[str] = []
        also: list[tuple[str, ...]] = []
        sources: list[str] = []
        for rec in used:
            n = rec.stop - rec.start
            if rec.built is not None or not n:
                continue
            if n == 1:  # the common case, kept cheap
                rows.append(rec.start)
                names.append(rec.own or self.names[rec.start])
                kinds.append(rec.kinds[0])
                also.append(rec.also)
                sources.append(rec.source)
                continue
            rows.extend(range(rec.start, rec.stop))
            if rec.own:
                names.extend(f"{rec.own}#{k}" for k in range(n))
            else:
                names.extend(self.names[rec.start:rec.stop])
            kinds.extend([rec.kinds[0]] * n)
            also.extend([rec.also] * n)
            sources.extend([rec.source] * n)
        boxes = self._boxes(rows, names, kinds, also, sources)
        buildings: list[Building] = []
        zones: list[Building] = []
        statics: dict[str, bool] = {}
        at = 0
        for rec in used:
            statics[rec.name] = rec.static
            if rec.built is not None:
                buildings.extend(rec.built)
                zones.extend(rec.built_zones)
                continue
            n = rec.stop - rec.start
            (zones if rec.zone else buildings).extend(boxes[at:at + n])
            at += n
        if len(buildings) > MAX_BUILDINGS:
            raise _RefusedError
        # the rest of the world (state, plugins, georeference, our own elements) is small
        # and still in the tree: read it as the tree reader does
        tree = self.tree
        tree.zones = zones
        meta: dict[str, object] = {"sdf_version": (root.get("version") or "").strip(),
                                   "static": statics}
        return tree.finish(models_root, buildings, meta, levels)

    def _boxes(self, rows: list[int], names: list[str], kinds: list[str],
               also: list[tuple[str, ...]], sources: list[str]) -> list[Building]:
        """The box rows ``rows`` converted, checked against the tree reader's bounds and
        posed; a value it would refuse refuses the stream."""
        n = len(rows)
        if n == 0:
            return []
        P = np.empty((3, n, 6))
        for k, texts in enumerate((self.pm, self.pl, self.pc)):
            P[k] = _numbers([texts[i] for i in rows], 6, _ZERO6)
        S = _numbers([self.size[i] for i in rows], 3, _ONE3)
        pos, ang = P[:, :, :3], P[:, :, 3:]
        if not (np.isfinite(P).all() and np.abs(pos).max() <= MAX_COORD_M
                and np.abs(ang).max() <= MAX_ANGLE_RAD):
            raise _RefusedError
        T = np.zeros((n, 4, 4))
        T[:, [0, 1, 2, 3], [0, 1, 2, 3]] = 1.0
        # without rotations the composed pose is the sum of the translations, the same
        # numbers as the 4x4 products of the tree reader; with one, those products
        T[:, :3, 3] = (pos[0] + pos[1]) + pos[2]
        for i in np.flatnonzero((ang != 0).any(axis=(0, 2))).tolist():
            Q = P[:, i].tolist()
            M = pose_matrix(Q[0][:3], Q[0][3:]) @ pose_matrix(Q[1][:3], Q[1][3:])
            T[i] = M @ pose_matrix(Q[2][:3], Q[2][3:])
        try:
            return Building.posed_boxes(names, S, T, kinds, also, sources)
        except WorldError:
            raise _RefusedError from None


def _pose_text(el: ET.Element) -> str | None:
    """A pose's text (None for an empty one, which is the identity); a pose in another
    frame than the world's refuses the stream."""
    if el.attrib and (el.get("relative_to") not in _FRAMES_OK
                      or el.get("frame") not in _FRAMES_OK):
        raise _RefusedError
    t = el.text
    return t if t is not None and t.strip() else None


def _numbers(texts: list[str | None], n: int, default: tuple[float, ...]) -> np.ndarray:
    """(len(texts), n) floats of texts of ``n`` numbers each (None: ``default``), the numbers
    ``float`` gives, as the tree reader converts them."""
    out = np.empty((len(texts), n))
    out[:] = default
    given = [i for i, t in enumerate(texts) if t is not None]
    if given:
        toks = [texts[i].split() for i in given]  # type: ignore[union-attr]
        if set(map(len, toks)) != {n}:
            raise _RefusedError
        # numpy converts text as float() does (the same numbers, the same refusals)
        out[given] = np.array(list(chain.from_iterable(toks)), dtype=np.float64).reshape(-1, n)
    return out
