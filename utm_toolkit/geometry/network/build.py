"""Generating an air-route network: streets or a grid of lanes, heading-allocated cruise
layers, transition columns at the nodes, vertiport links; every edge certified.

The two styles differ only in where the ground tracks come from:

- ``streets``: the ``highway`` ways of the world's OpenStreetMap source
  (:func:`~utm_toolkit.geometry.loaders.highways.read_streets`), projected through the
  world's georeference. Intersections (a node shared by ways, or a way's end) are the
  nodes; intersections closer than ``merge_m`` are one node (dual carriageways, complex
  junctions), each street between two nodes is simplified (``simplify_m``) and split where
  it bends more than ``turn_deg``, so an edge runs in one direction;
- ``grid``: lanes ``spacing_m`` apart in x and y over the world, for any world (generated
  and SDF cities); the lanes' offsets are chosen where they cross the fewest obstacles of
  the lowest cruise layer.

Then, as in Metropolis 2 (Vienna): every street carries two one-way cruise edges, each at
the cruise layer of its heading (``sectors`` heading sectors, one per cruise layer, centred
on north, east, ...; opposite directions never share a layer). The cruise layers are every
other flight level from the lowest; the levels between them are transition layers: a drone
changes layer only at a node, through the vertical ``transition`` edges of its column (from
the lowest to the highest layer a cruise edge of that node uses). Vertiport links join each
pad to its nearest nodes (a climb column then a level leg to the node's lowest layer, and
the reverse to land).

Every candidate edge is certified against the clearance model by exact clearance (every
segment's excess ``e >= 0``, each obstacle's own margin, active zones included); its
``width_m`` is ``min(2 e, max_width_m)`` (the corridor around the centreline that keeps
the margin) and it is kept when that is at least ``min_width_m``. Its ``capacity`` is
``max(1, floor(length / headway_m))`` drones at once. Edges left dangling (into a node
nothing leaves, or out of one nothing enters, pads aside) are removed until none is.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InputError, WorldError
from .model import CRUISE, GROUND_M, KINDS, TRANSITION, VERTIPORT, EdgeSpec, Network

if TYPE_CHECKING:  # pragma: no cover
    from ..clearance import ClearanceModel
    from ..world import World

FORMAT = "utm-network/1"
STYLES = ("streets", "grid")
#: Vertiport links narrower than this (m) are refused (a pad very close to its margin).
MIN_LINK_WIDTH_M = 0.1


@dataclass(frozen=True)
class NetworkSpec:
    """How to build a network (lengths in m, angles in degrees).

    Parameters
    ----------
    style
        ``streets`` (OpenStreetMap highways) or ``grid`` (lanes).
    levels_m
        The layers' altitudes (default: the world's flight levels).
    sectors
        Heading sectors (0: one per cruise layer).
    spacing_m
        Grid: distance between lanes (0: about a 24th of the world's smaller side, rounded).
    merge_m, simplify_m, turn_deg
        Streets: intersections closer than ``merge_m`` are one node; streets simplified
        within ``simplify_m``; split where they bend more than ``turn_deg``.
    headway_m
        Along-track spacing of the drones on an edge: its capacity is ``max(1, floor(length
        / headway_m))``.
    min_width_m, max_width_m
        Narrowest corridor kept, widest recorded.
    link_nodes, link_radius_m
        Vertiport links: to the ``link_nodes`` nearest nodes within ``link_radius_m`` whose
        link keeps the margin.
    """

    style: str = "streets"
    levels_m: tuple[float, ...] = ()
    sectors: int = 0
    spacing_m: float = 0.0
    merge_m: float = 10.0
    simplify_m: float = 4.0
    turn_deg: float = 45.0
    headway_m: float = 30.0
    min_width_m: float = 2.0
    max_width_m: float = 20.0
    link_nodes: int = 8
    link_radius_m: float = 400.0

    def __post_init__(self) -> None:
        from ...io.inputs import check_number
        from ...io.limits import MAX_ALTITUDE_M, MAX_LEVELS, MAX_SIZE_M

        if self.style not in STYLES:
            raise InputError(f"network style {self.style!r}: expected one of "
                             f"{', '.join(STYLES)}")
        lv = tuple(sorted({float(check_number(z, "network level", 0.0, MAX_ALTITUDE_M,
                                                lo_open=True, unit="m"))
                           for z in self.levels_m}))
        if len(lv) > MAX_LEVELS:
            raise InputError(f"{len(lv)} network levels; at most {MAX_LEVELS}")
        object.__setattr__(self, "levels_m", lv)
        object.__setattr__(self, "sectors", int(check_number(
            self.sectors, "network sectors", 0, 360, integer=True)))
        for k, lo in (("spacing_m", 0.0), ("merge_m", 0.0), ("simplify_m", 0.0),
                      ("headway_m", MIN_SPACING_M), ("min_width_m", 0.0),
                      ("max_width_m", MIN_SPACING_M), ("link_radius_m", 0.0)):
            object.__setattr__(self, k, float(check_number(
                getattr(self, k), f"network {k}", lo, MAX_SIZE_M, unit="m")))
        if 0 < self.spacing_m < MIN_SPACING_M:
            raise InputError(f"network spacing_m {self.spacing_m:g}: expected 0 (automatic) "
                             f"or at least {MIN_SPACING_M:g} m")
        object.__setattr__(self, "turn_deg", float(check_number(
            self.turn_deg, "network turn_deg", 0.0, 180.0, unit="deg")))
        object.__setattr__(self, "link_nodes", int(check_number(
            self.link_nodes, "network link_nodes", 1, 100, integer=True)))
        if self.min_width_m > self.max_width_m:
            raise InputError(f"network min_width_m {self.min_width_m:g} exceeds max_width_m "
                             f"{self.max_width_m:g}")


#: The finest grid spacing and headway (m).
MIN_SPACING_M = 1.0


@dataclass(frozen=True)
class Layers:
    """The altitudes (m) of the layers, which are cruise layers, and the heading sectors."""

    levels: tuple[float, ...]
    cruise: tuple[float, ...]
    sectors: int

    @staticmethod
    def of(levels: Sequence[float], sectors: int = 0) -> Layers:
        """Every other level from the lowest is a cruise layer (all of them with fewer than
        three levels); one heading sector per cruise layer unless ``sectors`` is given."""
        lv = tuple(sorted(float(z) for z in levels))
        if not lv:
            raise InputError("a network needs at least one flight level")
        cruise = lv[::2] if len(lv) >= 3 else lv
        return Layers(lv, cruise, sectors or len(cruise))

    def sector(self, heading_deg: np.ndarray) -> np.ndarray:
        """The sector of each heading (deg clockwise from north): sector ``i`` is centred on
        ``i * 360 / sectors``."""
        w = 360.0 / self.sectors
        return (np.floor(((np.asarray(heading_deg, float) + w / 2) % 360.0) / w)
                .astype(np.int64) % self.sectors)

    def altitude(self, heading_deg: np.ndarray) -> np.ndarray:
        """The cruise altitude (m) of each heading: sector ``i`` flies layer ``i`` modulo the
        cruise layers."""
        return np.asarray(self.cruise)[self.sector(heading_deg) % len(self.cruise)]


def heading_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Headings (deg clockwise from north, in [0, 360)) from points a to b ((n, 2))."""
    d = np.asarray(b, float) - np.asarray(a, float)
    return np.degrees(np.arctan2(d[..., 0], d[..., 1])) % 360.0  # type: ignore[no-any-return]


# ----------------------------------------------------------------------------- ground tracks
@dataclass
class Tracks:
    """Ground tracks: node positions (xy, by id) and streets between nodes (polylines)."""

    xy: dict[str, np.ndarray]
    streets: list[tuple[str, str, np.ndarray]]
    notes: dict[str, Any]


def street_tracks(world: World, spec: NetworkSpec) -> Tracks:
    """The streets of ``world``'s OpenStreetMap source as ground tracks (module docstring).

    Raises
    ------
    WorldError
        A world without a georeference or an OpenStreetMap source, or without any street
        inside its bounds.
    """
    from ..loaders.highways import osm_path, read_streets

    src = str(world.source)
    if osm_path(src) is None or world.georef is None:
        raise WorldError(f"world {src or '(unnamed)'!r} has no streets: --style streets needs "
                         "a world loaded from OpenStreetMap (an .osm.pbf/.osm file or a shipped "
                         "city); use --style grid for other worlds")
    ways = read_streets(src)
    lon = np.concatenate([w.lon for w in ways])
    lat = np.concatenate([w.lat for w in ways])
    x, y = world.georef.to_local(lon, lat)
    ids = np.concatenate([w.node_ids for w in ways])
    sizes = np.array([len(w.node_ids) for w in ways])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    # intersections: nodes shared by ways (or met twice by one), and every way's ends
    uniq, counts = np.unique(ids, return_counts=True)
    shared = set(uniq[counts >= 2].tolist())
    xmin, ymin, _, xmax, ymax, _ = world.bounds
    inside = (x > xmin) & (x < xmax) & (y > ymin) & (y < ymax)
    raw: list[tuple[int, int, np.ndarray]] = []
    for s, n in zip(starts.tolist(), sizes.tolist(), strict=True):
        cut = [0] + [k for k in range(1, n - 1) if int(ids[s + k]) in shared] + [n - 1]
        for a, b in zip(cut[:-1], cut[1:], strict=True):
            sl = slice(s + a, s + b + 1)
            if not inside[sl].all():  # a street leaving the world is not flown
                continue
            raw.append((int(ids[s + a]), int(ids[s + b]), np.column_stack([x[sl], y[sl]])))
    if not raw:
        raise WorldError(f"{src}: no street lies inside the world's bounds")
    # consolidate intersections closer than merge_m into one node (their centroid)
    end_ids = sorted({i for a, b, _ in raw for i in (a, b)})
    pos = {}
    for a, b, p in raw:
        pos[a], pos[b] = p[0], p[-1]
    P = np.array([pos[i] for i in end_ids])
    label = _clusters(P, spec.merge_m)
    centre = np.zeros((label.max() + 1, 2))
    np.add.at(centre, label, P)
    centre /= np.bincount(label)[:, None]
    node_of = {i: f"n{label[k]}" for k, i in enumerate(end_ids)}
    xy = {f"n{c}": centre[c] for c in range(len(centre))}
    best: dict[tuple[str, str], np.ndarray] = {}
    for a, b, p in raw:
        na, nb = node_of[a], node_of[b]
        if na == nb:
            continue
        q = p.copy()
        q[0], q[-1] = xy[na], xy[nb]
        q = _simplify(q, spec.simplify_m)
        key = (na, nb) if na < nb else (nb, na)
        if key != (na, nb):
            q = q[::-1]
        if key not in best or _length(q) < _length(best[key]):
            best[key] = q  # parallel streets between two nodes: the shortest
    streets: list[tuple[str, str, np.ndarray]] = []
    bends = 0
    for (na, nb), q in sorted(best.items()):
        parts = _split_at_bends(q, spec.turn_deg)
        ends = [na] + [f"{na}~{nb}#{k}" for k in range(1, len(parts))] + [nb]
        for k, part in enumerate(parts):
            if k:
                xy[ends[k]] = part[0]
                bends += 1
            streets.append((ends[k], ends[k + 1], part))
    return Tracks(xy, streets, {"ways": len(ways), "street_pieces": len(raw),
                                "intersections": len(end_ids), "nodes_merged": len(centre),
                                "bend_nodes": bends})


def grid_tracks(world: World, model: ClearanceModel, spec: NetworkSpec, level_m: float
                ) -> Tracks:
    """Lanes over the world's bounds (module docstring): ``spacing_m`` apart (automatic: the
    spacing near :func:`auto_spacing` and the offsets) whose lanes at ``level_m`` cross the
    fewest obstacles, by their margin-grown bounding boxes (a heuristic: the lanes are then
    certified exactly)."""
    xmin, ymin, _, xmax, ymax, _ = (float(v) for v in world.bounds)
    s0 = spec.spacing_m or auto_spacing(min(xmax - xmin, ymax - ymin))
    boxes = _obstacle_boxes(model, level_m)
    spacings = [s0] if spec.spacing_m else sorted(
        {round(s0 * f, 3) for f in np.arange(0.75, 1.5001, 0.05)} | {s0})
    best: tuple[float, float, np.ndarray, np.ndarray] | None = None
    for s in spacings:
        xs, fx = _lanes(boxes, xmin, xmax, ymin, ymax, s, vertical=True)
        ys, fy = _lanes(boxes, ymin, ymax, xmin, xmax, s, vertical=False)
        if len(xs) < 2 or len(ys) < 2:
            continue
        score = (fx * len(xs) + fy * len(ys)) / (len(xs) + len(ys))
        if best is None or score > best[0] + 1e-9:
            best = (score, s, xs, ys)
    if best is None:
        raise InputError(f"grid spacing {s0:g} m leaves fewer than two lanes across the world "
                         f"({xmax - xmin:g} x {ymax - ymin:g} m); give a smaller spacing")
    _, s, xs, ys = best
    xy: dict[str, np.ndarray] = {}
    for i, xv in enumerate(xs):
        for j, yv in enumerate(ys):
            xy[f"g{i}_{j}"] = np.array([xv, yv])
    streets = []
    for i in range(len(xs)):
        for j in range(len(ys)):
            a = f"g{i}_{j}"
            for b in ((f"g{i + 1}_{j}",) if i + 1 < len(xs) else ()) + \
                    ((f"g{i}_{j + 1}",) if j + 1 < len(ys) else ()):
                streets.append((a, b, np.vstack([xy[a], xy[b]])))
    return Tracks(xy, streets, {"spacing_m": s, "lanes_x": len(xs), "lanes_y": len(ys)})


def auto_spacing(side_m: float) -> float:
    """About a 24th of ``side_m``, rounded down to 1, 2, 2.5 or 5 times a power of ten,
    between 5 and 100 m."""
    v = max(side_m / 24.0, 1e-9)
    p = 10.0 ** math.floor(math.log10(v))
    nice = max(m * p for m in (1.0, 2.0, 2.5, 5.0) if m * p <= v * (1 + 1e-9))
    return float(min(max(nice, 5.0), 100.0))


def _obstacle_boxes(model: ClearanceModel, z: float) -> np.ndarray:
    """(k, 4) ``xmin, ymin, xmax, ymax`` (m): the bounding boxes, grown by their margins, of
    the obstacles within their margin of altitude ``z`` (no-fly columns at any height)."""
    out = []
    for w, m, nf in model.groups:
        for b in w.buildings:
            lo, hi = b.bounds
            if nf or (lo[2] - m < z < hi[2] + m):
                out.append((lo[0] - m, lo[1] - m, hi[0] + m, hi[1] + m))
    return np.asarray(out, float).reshape(-1, 4)


def _lanes(boxes: np.ndarray, lo: float, hi: float, olo: float, ohi: float, s: float,
           vertical: bool) -> tuple[np.ndarray, float]:
    """Lane coordinates ``offset + k s`` inside ``(lo, hi)`` (a quarter spacing from the
    bounds) and their free share: the offset among 16 whose lanes the boxes cover least."""
    inset = min(s / 4.0, (hi - lo) / 4.0)
    c0, c1 = (0, 2) if vertical else (1, 3)  # the boxes' extent across the lanes
    a0, a1 = (1, 3) if vertical else (0, 2)  # and along them
    along = np.clip(boxes[:, a1], olo, ohi) - np.clip(boxes[:, a0], olo, ohi)
    best: tuple[float, np.ndarray] = (-1.0, np.zeros(0))
    for k in range(16):
        lanes = np.arange(lo + inset + k * s / 16.0, hi - inset + 1e-9, s)
        if len(lanes) < 2:
            continue
        hit = (boxes[None, :, c0] <= lanes[:, None]) & (lanes[:, None] <= boxes[None, :, c1])
        covered = np.minimum((hit * along[None, :]).sum(axis=1), ohi - olo)
        free = float(1.0 - covered.mean() / max(ohi - olo, 1e-9))
        if free > best[0] + 1e-12:
            best = (free, lanes)
    return best[1], max(best[0], 0.0)


# ----------------------------------------------------------------------------- the network
@dataclass
class _Cand:
    """Candidate edges (the lists grow as they are proposed)."""

    ids: list[str]
    src: list[str]
    dst: list[str]
    kind: list[int]
    pts: list[np.ndarray]


def build_network(world: World, model: ClearanceModel, spec: NetworkSpec | None = None,
                  pads: Sequence[tuple[str, float, float]] = ()) -> Network:
    """The network of ``world`` under ``model`` (module docstring), with vertiport links for
    ``pads`` (``(name, x, y)``, m, on the ground).

    Raises
    ------
    WorldError
        ``streets`` on a world without OpenStreetMap streets.
    InputError
        No edge keeps the margin (naming the margin and the levels).
    """
    t0 = time.perf_counter()
    spec = spec or NetworkSpec()
    layers = Layers.of(spec.levels_m or tuple(world.levels), spec.sectors)
    _check_levels(world, layers)
    tracks = (street_tracks(world, spec) if spec.style == "streets"
              else grid_tracks(world, model, spec, layers.cruise[0]))
    cand = _Cand([], [], [], [], [])
    # two one-way cruise edges per street, each at its heading's layer
    used: dict[str, set[float]] = {}
    for k, (a, b, q) in enumerate(tracks.streets):
        for sign, (u, v, p) in (("+", (a, b, q)), ("-", (b, a, q[::-1]))):
            z = float(layers.altitude(heading_deg(p[0], p[-1])))
            cand.ids.append(f"c{k}{sign}")
            cand.src.append(f"{u}@{z:g}")
            cand.dst.append(f"{v}@{z:g}")
            cand.kind.append(CRUISE)
            cand.pts.append(np.column_stack([p, np.full(len(p), z)]))
    keep, excess = _certify(model, cand.pts, spec.min_width_m)
    for i in np.flatnonzero(keep):
        for nid in (cand.src[i], cand.dst[i]):
            base, _, zs = nid.rpartition("@")
            used.setdefault(base, set()).add(float(zs))
    n_cruise = len(cand.ids)
    # transition columns: at each node, between consecutive levels it needs
    lv = np.asarray(layers.levels)
    for base in sorted(used):
        alts = used[base]
        col = lv[(lv >= min(alts) - 1e-9) & (lv <= max(alts) + 1e-9)]
        x, y = tracks.xy[base]
        for z0, z1 in zip(col[:-1], col[1:], strict=True):
            for tag, (za, zb) in (("u", (z0, z1)), ("d", (z1, z0))):
                cand.ids.append(f"t:{base}@{za:g}{tag}")
                cand.src.append(f"{base}@{za:g}")
                cand.dst.append(f"{base}@{zb:g}")
                cand.kind.append(TRANSITION)
                cand.pts.append(np.array([[x, y, za], [x, y, zb]]))
    k2, e2 = _certify(model, cand.pts[n_cruise:], 0.0)
    keep = np.concatenate([keep, k2 & (e2 > 0)])
    excess = np.concatenate([excess, e2])
    if not keep[:n_cruise].any():
        raise InputError(f"no {spec.style} edge of {world.source or 'the world'!r} keeps the "
                         f"margin ({model.max_margin_m:g} m) with a corridor of "
                         f"{spec.min_width_m:g} m on the cruise layers "
                         f"({', '.join(f'{z:g}' for z in layers.cruise)} m)")
    net = _network(cand, keep, excess, spec, world)
    refused = int((~keep).sum())
    net, pruned = prune(net)
    net = link_pads(net, model, pads, spec) if pads else net
    net, pruned2 = prune(net)
    linked = {str(net.node_ids[i])[4:] for i in net.pads}
    meta = {"format": FORMAT, "style": spec.style, "source": str(world.source),
            "margin_m": model.margin_m, "regulation": model.regulation,
            "levels_m": list(layers.levels), "cruise_levels_m": list(layers.cruise),
            "sectors": layers.sectors, "sector_deg": 360.0 / layers.sectors,
            "headway_m": spec.headway_m, "min_width_m": spec.min_width_m,
            "max_width_m": spec.max_width_m, "edges_refused": refused,
            "edges_pruned": pruned + pruned2,
            "pads_unlinked": sorted(n for n, _, _ in pads if n not in linked),
            **tracks.notes, "build_s": time.perf_counter() - t0}
    return replace(net, meta=meta)


def _check_levels(world: World, layers: Layers) -> None:
    zmax = float(world.bounds[5])
    high = [z for z in layers.levels if z > zmax + 1e-9]
    if high:
        raise InputError(f"network level {high[0]:g} m is above the world's ceiling "
                         f"({zmax:g} m)")


def _certify(model: ClearanceModel, pts: Sequence[np.ndarray], min_width: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Per polyline: kept (its exact minimum excess >= 0 and a corridor of ``min_width``),
    and that excess (m)."""
    if not pts:
        return np.zeros(0, bool), np.zeros(0)
    a = np.concatenate([p[:-1] for p in pts])
    b = np.concatenate([p[1:] for p in pts])
    e = model.excess_segments(a, b)
    n = np.array([len(p) - 1 for p in pts])
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    ex = np.minimum.reduceat(e, first)
    return (ex >= 0) & (2 * ex >= min_width), ex


def _network(cand: _Cand, keep: np.ndarray, excess: np.ndarray, spec: NetworkSpec,
             world: World) -> Network:
    idx = np.flatnonzero(keep)
    node_ids: list[str] = []
    index: dict[str, int] = {}
    pos: list[np.ndarray] = []
    src: list[int] = []
    dst: list[int] = []
    for i in idx:
        for nid, p, out in ((cand.src[i], cand.pts[i][0], src),
                            (cand.dst[i], cand.pts[i][-1], dst)):
            if nid not in index:
                index[nid] = len(node_ids)
                node_ids.append(nid)
                pos.append(p)
            out.append(index[nid])
    geoms = tuple(cand.pts[i] for i in idx)
    lengths = np.array([_length(g) for g in geoms])
    cap = np.maximum(1, np.floor(lengths / spec.headway_m + 1e-9)).astype(np.int64)
    kinds = np.array([cand.kind[i] for i in idx], np.int8)
    cap[kinds == TRANSITION] = 1
    width = np.minimum(2.0 * excess[idx], spec.max_width_m)
    return Network(tuple(node_ids), np.asarray(pos, float).reshape(-1, 3),
                   tuple(cand.ids[i] for i in idx), np.asarray(src, np.int64),
                   np.asarray(dst, np.int64), kinds, cap, width, geoms, {})


def prune(net: Network) -> tuple[Network, int]:
    """``net`` without dangling edges (into a node no edge leaves, or out of one no edge
    enters; pads excepted), removed until none is left, and how many were removed."""
    keep = np.ones(net.n_edges, bool)
    ground = net.nodes[:, 2] <= GROUND_M
    while True:
        n_in = np.bincount(net.dst[keep], minlength=net.n_nodes)
        n_out = np.bincount(net.src[keep], minlength=net.n_nodes)
        dead = ~ground & ((n_in == 0) | (n_out == 0))
        bad = keep & (dead[net.src] | dead[net.dst])
        if not bad.any():
            break
        keep &= ~bad
    removed = int((~keep).sum())
    return (net.subset(keep) if removed else net), removed


# ----------------------------------------------------------------------------- attaching
def access_nodes(net: Network) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nodes a ground point may be linked to: the network's non-pad nodes in its largest
    strongly connected component (of the cruise and transition edges: a link into a pocket
    of the network leads nowhere). ``(node indices (M,), their xy (M, 2), the index of their
    ground position (M,))``, by ground position then altitude."""
    air = net.nodes[:, 2] > GROUND_M
    if (net.kinds != VERTIPORT).any():
        lab = net.strong_components(exclude=net.kinds == VERTIPORT)
        c = net.kinds == CRUISE
        main = np.bincount(lab[np.concatenate([net.src[c], net.dst[c]])]).argmax() \
            if c.any() else np.bincount(lab[air]).argmax()
        air &= lab == main
    cand = np.flatnonzero(air)
    if not len(cand):
        return cand, np.zeros((0, 2)), cand
    key = np.round(net.nodes[cand, :2], 3)
    order = np.lexsort((net.nodes[cand, 2], key[:, 1], key[:, 0]))
    cand, key = cand[order], key[order]
    first = np.concatenate([[True], np.any(np.diff(key, axis=0) != 0, axis=1)])
    return cand, net.nodes[cand, :2], np.cumsum(first) - 1


def links(net: Network, model: ClearanceModel, name: str, x: float, y: float,
          spec: NetworkSpec | None = None, climb: bool = True, descend: bool = True,
          z: float = 0.0) -> list[EdgeSpec]:
    """Vertiport links of the point (x, y, z) (m; z = 0 on the ground) named ``name``: to
    the nodes (every altitude) of its ``spec.link_nodes`` nearest ground positions of the
    network (within ``spec.link_radius_m``) whose link (a column above the point to the
    node's altitude, then a level leg) keeps the margin (exact); a climb edge (``pad:NAME``
    -> node) and a descent edge (node -> ``pad:NAME``) each. A drone so changes altitude
    above its pad, not in a street's transition column. Empty when none keeps it."""
    spec = spec or NetworkSpec()
    idx, xy, group = _access(net)
    if not len(idx):
        return []
    d = np.hypot(xy[:, 0] - x, xy[:, 1] - y)
    near = np.flatnonzero(d <= spec.link_radius_m)
    near = near[np.argsort(d[near], kind="stable")]
    groups = list(dict.fromkeys(group[near].tolist()))[:max(4 * spec.link_nodes, 12)]
    chosen = set(groups)  # a few more positions, in case some links are refused
    pts = []
    for j in near:
        if int(group[j]) not in chosen:
            continue
        n = int(idx[j])
        nx, ny, nz = net.nodes[n]
        col = [(x, y, z)] + ([(x, y, float(nz))] if abs(nz - z) > 1e-9 else [])
        if math.hypot(nx - x, ny - y) > 1e-9:
            col.append((float(nx), float(ny), float(nz)))
        pts.append((n, int(group[j]), np.asarray(col, float)))
    if not pts:
        return []
    keep, excess = _certify(model, [p for *_, p in pts], 2 * MIN_LINK_WIDTH_M)
    out: list[EdgeSpec] = []
    pad = f"pad:{name}"
    made: set[int] = set()
    for (n, g, p), ok, e in zip(pts, keep, excess, strict=True):
        if not ok or len(p) < 2 or (g not in made and len(made) >= spec.link_nodes):
            continue
        made.add(g)
        nid = net.node_ids[n]
        w = float(min(2.0 * e, spec.max_width_m))
        if climb:
            out.append(EdgeSpec(f"v:{name}:{nid}:up", pad, nid, "vertiport", p, 1, w))
        if descend:
            out.append(EdgeSpec(f"v:{name}:{nid}:down", nid, pad, "vertiport", p[::-1].copy(),
                                1, w))
    return out


def _access(net: Network) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    from ..derived import derived

    return derived(net, "network.access", None, lambda: access_nodes(net))


def link_pads(net: Network, model: ClearanceModel, pads: Sequence[tuple[str, float, float]],
              spec: NetworkSpec | None = None) -> Network:
    """``net`` with the vertiport links of ``pads`` (``(name, x, y)``); a pad none of whose
    links keeps the margin is left out."""
    edges: list[EdgeSpec] = []
    for name, x, y in pads:
        edges.extend(links(net, model, str(name), float(x), float(y), spec))
    return net.with_edges(edges)


def kind_counts(net: Network) -> dict[str, int]:
    """Edges of the network by kind (``cruise``, ``transition``, ``vertiport``)."""
    return {k: int((net.kinds == i).sum()) for i, k in enumerate(KINDS)}


def _clusters(P: np.ndarray, radius: float) -> np.ndarray:
    """Labels (0..k-1) of the points ``P`` (n, 2) joined by chains of pairs closer than
    ``radius``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(P)
    if radius <= 0 or n < 2:
        return np.arange(n)
    pairs = cKDTree(P).query_pairs(radius, output_type="ndarray")
    g = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, lab = connected_components(g, directed=False)
    return lab  # type: ignore[no-any-return]


def _length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _simplify(p: np.ndarray, tol: float) -> np.ndarray:
    """Douglas-Peucker within ``tol`` (m), ends kept; repeated points removed."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
    p = p[keep]
    if len(p) < 2:
        return p
    if tol > 0 and len(p) > 2:
        import shapely

        q = np.asarray(shapely.simplify(shapely.LineString(p), tol).coords)
        if len(q) >= 2:
            p = q
    return p


def _split_at_bends(p: np.ndarray, turn_deg: float) -> list[np.ndarray]:
    """``p`` cut at every inner vertex where it turns by more than ``turn_deg``."""
    if len(p) < 3 or turn_deg >= 180.0:
        return [p]
    d = np.diff(p, axis=0)
    h = np.arctan2(d[:, 0], d[:, 1])
    turn = np.degrees(np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi))
    cuts = [0] + [k + 1 for k in np.flatnonzero(turn > turn_deg)] + [len(p) - 1]
    return [p[a:b + 1] for a, b in zip(cuts[:-1], cuts[1:], strict=True) if b > a]
