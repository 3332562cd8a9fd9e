"""Network files: a GeoJSON FeatureCollection of LineString edges, written and read back.

The format (the "Air-route network" contract of docs/ARCHITECTURE.md): one Feature per edge,
its geometry a LineString directed from the first coordinate to the last, its properties
``id``, ``from``, ``to`` (node ids), ``kind`` (``cruise``, ``transition``, ``vertiport``),
``capacity`` (drones at once, an integer >= 1) and ``width_m`` (> 0), plus ``length_m``.
Coordinates are WGS84 ``[lon, lat, z]`` (z in m above ground) for a georeferenced world;
otherwise the collection has ``"frame": "world"`` and coordinates are ``[x, y, z]`` in the
world frame (m). The collection's ``network`` member says how it was built (style, margin,
layers, ...).

Reading validates before anything is built, each error one line naming the file and the
edge: the shape of every feature, unique ids, a node's position the same for every edge that
names it, no dangling edge (every node but a pad on the ground has an edge in and an edge
out), capacities >= 1 and widths > 0; with a world, every edge inside its bounds and none
through a building (exact clearance).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InputError
from ...io.inputs import load_json, shown
from ...io.limits import (
    MAX_COORD_M,
    MAX_EDGE_POINTS,
    MAX_NETWORK_BYTES,
    MAX_NETWORK_EDGES,
)
from ...io.outputs import atomic_write, check_output_file, jsonable
from .model import GROUND_M, KINDS, Network

if TYPE_CHECKING:  # pragma: no cover
    from ..world import World

#: Two edges naming one node must put it within this distance (m).
NODE_TOL_M = 1e-3


class NetworkFileError(InputError):
    """A network file that cannot be read or does not validate."""


def network_geojson(net: Network, georef: Any = None) -> dict[str, Any]:
    """The GeoJSON document of ``net`` (WGS84 when ``georef`` is given)."""
    if net.n_edges:
        pts = np.concatenate(net.geometry)
        if georef is not None:
            pts = georef.points_to_wgs84(pts)
        sizes = np.cumsum([len(g) for g in net.geometry])[:-1]
        coords = np.split(pts, sizes)
    else:
        coords = []
    L = net.length_m
    feats = []
    for e in range(net.n_edges):
        feats.append({
            "type": "Feature",
            "geometry": {"type": "LineString", "coordinates": coords[e].tolist()},
            "properties": {"id": net.edge_ids[e], "from": net.node_ids[int(net.src[e])],
                           "to": net.node_ids[int(net.dst[e])], "kind": net.kind_of(e),
                           "capacity": int(net.capacity[e]),
                           "width_m": float(net.width_m[e]), "length_m": float(L[e])}})
    doc: dict[str, Any] = {"type": "FeatureCollection"}
    if georef is None:
        doc["frame"] = "world"
    meta = dict(net.meta)
    if georef is not None:
        meta["georef"] = georef.to_json()
    doc["network"] = jsonable(meta)
    doc["features"] = feats
    return doc


def write_network(path: str | os.PathLike[str], net: Network, georef: Any = None) -> Path:
    """Write ``net`` to ``path`` as GeoJSON (through a temporary file)."""
    check_output_file(path, "network file", create_parent=True)
    text = json.dumps(network_geojson(net, georef), allow_nan=False)
    return atomic_write(path, text, "network file")


def read_network(path: str | os.PathLike[str], world: World | None = None) -> Network:
    """Read and validate a network file (module docstring); with ``world``, WGS84
    coordinates are projected through its georeference and every edge is checked against
    its bounds and buildings.

    Raises
    ------
    NetworkFileError
        One line naming the file, the edge and what is wrong.
    """
    p = os.fspath(path)

    def fail(msg: str) -> NetworkFileError:
        return NetworkFileError(f"network file {p!r}: {msg}")

    doc = load_json(p, "network file", MAX_NETWORK_BYTES, error=NetworkFileError)
    if not isinstance(doc, dict) or doc.get("type") != "FeatureCollection":
        raise fail("expected a GeoJSON FeatureCollection of LineString edges")
    feats = doc.get("features")
    if not isinstance(feats, list) or not feats:
        raise fail("'features' must be a non-empty list of edges")
    if len(feats) > MAX_NETWORK_EDGES:
        raise fail(f"{len(feats)} edges; at most {MAX_NETWORK_EDGES}")
    frame = doc.get("frame", "wgs84")
    if frame not in ("world", "wgs84"):
        raise fail(f"frame {shown(frame)}: expected 'world' (or none: WGS84)")
    meta = doc.get("network", {})
    if not isinstance(meta, dict):
        raise fail("'network' must be a mapping")
    georef = None
    if frame == "wgs84":
        if world is None or world.georef is None:
            where = "" if world is None else f" ({world.source!r} has none)"
            raise fail("its coordinates are WGS84 [lon, lat, z]; read it with the "
                       f"georeferenced world it was built for{where}")
        georef = world.georef
    ids: list[str] = []
    seen: dict[str, int] = {}
    src_ids: list[str] = []
    dst_ids: list[str] = []
    kinds: list[int] = []
    caps: list[int] = []
    widths: list[float] = []
    coords: list[np.ndarray] = []
    for k, f in enumerate(feats):
        eid, props, c = _feature(f, k, frame, fail)
        if eid in seen:
            raise fail(f"edge {shown(eid)} (feature {k}) repeats the id of feature "
                       f"{seen[eid]}")
        seen[eid] = k
        ids.append(eid)
        src_ids.append(props["from"])
        dst_ids.append(props["to"])
        kinds.append(KINDS.index(props["kind"]))
        caps.append(props["capacity"])
        widths.append(props["width_m"])
        coords.append(c)
    pts = np.concatenate(coords)
    if georef is not None:
        pts = georef.points_to_local(pts)
    sizes = np.cumsum([len(c) for c in coords])[:-1]
    geoms = np.split(pts, sizes)
    node_ids: list[str] = []
    index: dict[str, int] = {}
    pos: list[np.ndarray] = []
    src: list[int] = []
    dst: list[int] = []
    for e, g in enumerate(geoms):
        for nid, q, out, end in ((src_ids[e], g[0], src, "starts"),
                                 (dst_ids[e], g[-1], dst, "ends")):
            if nid not in index:
                index[nid] = len(node_ids)
                node_ids.append(nid)
                pos.append(q)
            elif np.linalg.norm(pos[index[nid]] - q) > NODE_TOL_M:
                raise fail(f"edge {shown(ids[e])} {end} at {_xyz(q)} but its node "
                           f"{shown(nid)} is at {_xyz(pos[index[nid]])}")
            out.append(index[nid])
    net = Network(tuple(node_ids), np.asarray(pos), tuple(ids), np.asarray(src, np.int64),
                  np.asarray(dst, np.int64), np.asarray(kinds, np.int8),
                  np.asarray(caps, np.int64), np.asarray(widths, float), tuple(geoms), meta)
    _check_dangling(net, fail)
    if world is not None:
        check_world(net, world, fail)
    return net


def _feature(f: Any, k: int, frame: str, fail: Any) -> tuple[str, dict[str, Any], np.ndarray]:
    """One edge feature's id, checked properties and coordinates (n, 3)."""
    if not isinstance(f, dict) or f.get("type") != "Feature":
        raise fail(f"feature {k}: expected a GeoJSON Feature")
    props = f.get("properties")
    if not isinstance(props, dict):
        raise fail(f"feature {k}: 'properties' must be a mapping with id, from, to, kind, "
                   "capacity, width_m")
    eid = props.get("id")
    if not isinstance(eid, str) or not eid:
        raise fail(f"feature {k}: 'id' must be a non-empty string, got {shown(eid)}")
    what = f"edge {shown(eid)}"
    for key in ("from", "to"):
        v = props.get(key)
        if not isinstance(v, str) or not v:
            raise fail(f"{what}: {key!r} must be a node id (a non-empty string), got "
                       f"{shown(v)}")
    if props["from"] == props["to"]:
        raise fail(f"{what}: 'from' and 'to' are the same node {shown(props['from'])}")
    if props.get("kind") not in KINDS:
        raise fail(f"{what}: kind {shown(props.get('kind'))}: expected one of "
                   f"{', '.join(KINDS)}")
    cap = props.get("capacity")
    if isinstance(cap, bool) or not isinstance(cap, int) or cap < 1:
        raise fail(f"{what}: capacity {shown(cap)}: expected an integer >= 1 (drones at once)")
    w = props.get("width_m")
    if isinstance(w, bool) or not isinstance(w, int | float) or not math.isfinite(w) or w <= 0:
        raise fail(f"{what}: width_m {shown(w)}: expected a number of metres > 0")
    geom = f.get("geometry")
    if not isinstance(geom, dict) or geom.get("type") != "LineString":
        raise fail(f"{what}: the geometry must be a LineString")
    c = geom.get("coordinates")
    if not isinstance(c, list) or not 2 <= len(c) <= MAX_EDGE_POINTS:
        raise fail(f"{what}: a LineString needs 2 to {MAX_EDGE_POINTS} positions")
    try:
        arr = np.array(c, dtype=float)
    except (TypeError, ValueError):
        raise fail(f"{what}: every position must be 3 numbers [x, y, z]") from None
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise fail(f"{what}: every position must be 3 numbers "
                   f"[{'x, y' if frame == 'world' else 'lon, lat'}, z (m above ground)]")
    if not np.isfinite(arr).all():
        raise fail(f"{what}: a coordinate is not a finite number")
    if frame == "world":
        if np.abs(arr).max() > MAX_COORD_M:
            raise fail(f"{what}: a coordinate lies beyond +-{MAX_COORD_M:g} m")
    elif not (np.all(np.abs(arr[:, 0]) <= 180) and np.all(np.abs(arr[:, 1]) < 90)):
        raise fail(f"{what}: longitudes must be in [-180, 180] and latitudes in (-90, 90)")
    if arr[:, 2].min() < 0:
        raise fail(f"{what}: an altitude is below the ground (z < 0)")
    if np.linalg.norm(np.diff(arr, axis=0), axis=1).min() <= 0:
        raise fail(f"{what}: two consecutive positions are the same")
    props = dict(props, capacity=int(cap), width_m=float(w))
    return eid, props, arr


def _check_dangling(net: Network, fail: Any) -> None:
    n_in = np.bincount(net.dst, minlength=net.n_nodes)
    n_out = np.bincount(net.src, minlength=net.n_nodes)
    ground = net.nodes[:, 2] <= GROUND_M
    for e in range(net.n_edges):
        d, s = int(net.dst[e]), int(net.src[e])
        if not ground[d] and n_out[d] == 0:
            raise fail(f"edge {shown(net.edge_ids[e])} is dangling: no edge leaves its end "
                       f"node {shown(net.node_ids[d])}")
        if not ground[s] and n_in[s] == 0:
            raise fail(f"edge {shown(net.edge_ids[e])} is dangling: no edge enters its start "
                       f"node {shown(net.node_ids[s])}")


def check_world(net: Network, world: World, fail: Any = None) -> None:
    """Every edge of ``net`` inside ``world``'s bounds and through no building (exact
    segment clearance > 0).

    Raises
    ------
    InputError
        Naming the edge and the building (``fail`` makes the error).
    """
    fail = fail or (lambda m: InputError(f"network: {m}"))
    if not net.n_edges:
        return
    xmin, ymin, _, xmax, ymax, zmax = world.bounds
    eps = 1e-6
    for e, g in enumerate(net.geometry):
        if (g[:, 0].min() < xmin - eps or g[:, 0].max() > xmax + eps
                or g[:, 1].min() < ymin - eps or g[:, 1].max() > ymax + eps
                or g[:, 2].max() > zmax + eps):
            raise fail(f"edge {shown(net.edge_ids[e])} lies outside the world's bounds "
                       f"(x [{xmin:g}, {xmax:g}], y [{ymin:g}, {ymax:g}], z [0, {zmax:g}] m)")
    if not world.buildings:
        return
    a = np.concatenate([g[:-1] for g in net.geometry])
    b = np.concatenate([g[1:] for g in net.geometry])
    d, bi = world.segments_clearance(a, b, return_index=True)
    bad = np.flatnonzero(np.asarray(d) <= 0)
    if len(bad):
        seg_edge = np.repeat(np.arange(net.n_edges), [len(g) - 1 for g in net.geometry])
        k = int(bad[0])
        bld = world.buildings[int(np.asarray(bi)[k])]
        raise fail(f"edge {shown(net.edge_ids[int(seg_edge[k])])} passes through building "
                   f"{shown(bld.name)} (clearance {float(np.asarray(d)[k]):.3f} m)")


def _xyz(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{float(v):.3f}" for v in p) + ")"

