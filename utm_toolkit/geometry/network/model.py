"""The air-route network: nodes, one-way edges with a geometry, a width and a capacity.

A :class:`Network` is a directed graph whose edges are polylines in the world frame (m):

- ``cruise`` edges follow a street (or a lane of a grid) at one cruise layer, one way, the
  layer chosen by the edge's heading;
- ``transition`` edges are the vertical columns at a node between consecutive layers (a
  drone changes layer only there, at a turn);
- ``vertiport`` edges join a pad on the ground to the network: a climb column above the pad
  then a level leg to a node (or the reverse, to land).

Every edge keeps its clearance model's margin by exact clearance when it is built
(:mod:`.build`); ``width_m`` is the corridor around its centreline that keeps the margin too
(at most twice the edge's exact excess), and ``capacity`` how many drones may be on it at
once. Nodes have ids (``from``/``to`` of the edges) and positions; a node on the ground is a
pad. The file format is a GeoJSON FeatureCollection of LineString edges
(:mod:`utm_toolkit.geometry.network.io`).

:func:`edges_touching` says which edges a volume (a prism) closes; the ``corridors``
strategy closes the edges that a restricting constraint touches while it is active.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from ...errors import InputError

#: The kinds of edge, in the order of :attr:`Network.kinds` codes.
KINDS = ("cruise", "transition", "vertiport")
CRUISE, TRANSITION, VERTIPORT = 0, 1, 2
#: A node whose altitude is at most this (m) is on the ground: a pad.
GROUND_M = 1e-6


@dataclass(frozen=True, eq=False)
class Network:
    """An air-route network (see the module docstring); arrays are read-only.

    ``nodes`` (N, 3) m with ``node_ids``; per edge ``e``: ``edge_ids[e]``, ``src[e]`` ->
    ``dst[e]`` (node indices), ``kinds[e]`` (index into :data:`KINDS`), ``capacity[e]``
    (drones at once, >= 1), ``width_m[e]`` (m, > 0) and ``geometry[e]`` ((k, 3) m, from
    the source node's position to the destination's). ``meta`` says how it was built.
    """

    node_ids: tuple[str, ...]
    nodes: np.ndarray
    edge_ids: tuple[str, ...]
    src: np.ndarray
    dst: np.ndarray
    kinds: np.ndarray
    capacity: np.ndarray
    width_m: np.ndarray
    geometry: tuple[np.ndarray, ...]
    meta: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, dt in (("nodes", float), ("src", np.int64), ("dst", np.int64),
                         ("kinds", np.int8), ("capacity", np.int64), ("width_m", float)):
            a = np.array(getattr(self, name), dtype=dt)
            if name == "nodes":
                a = a.reshape(-1, 3)
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        geoms = []
        for g in self.geometry:
            a = np.array(g, dtype=float).reshape(-1, 3)
            a.flags.writeable = False
            geoms.append(a)
        object.__setattr__(self, "geometry", tuple(geoms))
        n_e = len(self.edge_ids)
        if not (len(self.src) == len(self.dst) == len(self.kinds) == len(self.capacity)
                == len(self.width_m) == len(self.geometry) == n_e):
            raise InputError("network: the edge arrays differ in length")
        if len(self.node_ids) != len(self.nodes):
            raise InputError("network: node ids and positions differ in number")

    # ------------------------------------------------------------------ sizes
    @property
    def n_nodes(self) -> int:
        """Number of nodes."""
        return len(self.node_ids)

    @property
    def n_edges(self) -> int:
        """Number of directed edges."""
        return len(self.edge_ids)

    @cached_property
    def length_m(self) -> np.ndarray:
        """Length (m) of each edge's polyline."""
        out = np.array([float(np.linalg.norm(np.diff(g, axis=0), axis=1).sum())
                        for g in self.geometry])
        out.flags.writeable = False
        return out

    @cached_property
    def _node_index(self) -> dict[str, int]:
        return {k: i for i, k in enumerate(self.node_ids)}

    @cached_property
    def _edge_index(self) -> dict[str, int]:
        return {k: i for i, k in enumerate(self.edge_ids)}

    def node(self, node_id: str) -> int:
        """The index of node ``node_id`` (KeyError when there is none)."""
        return self._node_index[node_id]

    def edge(self, edge_id: str) -> int:
        """The index of edge ``edge_id`` (KeyError when there is none)."""
        return self._edge_index[edge_id]

    def kind_of(self, e: int) -> str:
        """The kind of edge ``e`` (``cruise``, ``transition`` or ``vertiport``)."""
        return KINDS[int(self.kinds[e])]

    @cached_property
    def pads(self) -> np.ndarray:
        """Indices of the nodes on the ground (vertiport pads)."""
        return np.flatnonzero(self.nodes[:, 2] <= GROUND_M)

    @cached_property
    def cruise_levels(self) -> tuple[float, ...]:
        """The altitudes (m) of the cruise edges, lowest first."""
        c = self.kinds == CRUISE
        if not c.any():
            return ()
        return tuple(float(z) for z in np.unique(self.nodes[self.src[c], 2]))

    # ------------------------------------------------------------------ derived networks
    def subset(self, keep: np.ndarray, drop_nodes: bool = True) -> Network:
        """The network of the edges where ``keep`` (E,) is true (nodes no edge uses dropped
        when ``drop_nodes``)."""
        keep = np.asarray(keep, bool)
        idx = np.flatnonzero(keep)
        src, dst = self.src[idx], self.dst[idx]
        if drop_nodes:
            used = np.unique(np.concatenate([src, dst]))
            remap = np.full(self.n_nodes, -1, np.int64)
            remap[used] = np.arange(len(used))
            node_ids = tuple(self.node_ids[i] for i in used)
            nodes = self.nodes[used]
            src, dst = remap[src], remap[dst]
        else:
            node_ids, nodes = self.node_ids, self.nodes
        return Network(node_ids, nodes, tuple(self.edge_ids[i] for i in idx), src, dst,
                       self.kinds[idx], self.capacity[idx], self.width_m[idx],
                       tuple(self.geometry[i] for i in idx), dict(self.meta))

    def with_edges(self, edges: Sequence[EdgeSpec]) -> Network:
        """This network and ``edges`` (new node ids are added at their ends' positions;
        an id already here is refused)."""
        if not edges:
            return self
        node_ids = list(self.node_ids)
        nodes = [self.nodes]
        index = dict(self._node_index)
        extra: list[np.ndarray] = []
        src, dst = [], []
        for e in edges:
            if e.id in self._edge_index:
                raise InputError(f"network: edge id {e.id!r} is taken")
            g = np.asarray(e.points, float).reshape(-1, 3)
            ends = []
            for nid, p in ((e.src, g[0]), (e.dst, g[-1])):
                if nid not in index:
                    index[nid] = len(node_ids)
                    node_ids.append(nid)
                    extra.append(p)
                ends.append(index[nid])
            src.append(ends[0])
            dst.append(ends[1])
        if extra:
            nodes.append(np.asarray(extra, float))
        return Network(tuple(node_ids), np.concatenate(nodes),
                       self.edge_ids + tuple(e.id for e in edges),
                       np.concatenate([self.src, src]), np.concatenate([self.dst, dst]),
                       np.concatenate([self.kinds, [KINDS.index(e.kind) for e in edges]]),
                       np.concatenate([self.capacity, [e.capacity for e in edges]]),
                       np.concatenate([self.width_m, [e.width_m for e in edges]]),
                       self.geometry + tuple(np.asarray(e.points, float) for e in edges),
                       dict(self.meta))

    # ------------------------------------------------------------------ graph
    def pair_edges(self, weight: np.ndarray | None = None,
                   exclude: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Per ordered node pair the lightest edge: ``(edge indices (P,), weights (P,))``,
        edges in ``exclude`` (E,) bool left out. ``weight`` defaults to the length."""
        w = self.length_m if weight is None else np.asarray(weight, float)
        ok = np.ones(self.n_edges, bool) if exclude is None else ~np.asarray(exclude, bool)
        idx = np.flatnonzero(ok)
        if not len(idx):
            return idx, np.zeros(0)
        order = np.lexsort((w[idx], self.dst[idx], self.src[idx]))
        idx = idx[order]
        first = np.concatenate([[True], (np.diff(self.src[idx]) != 0)
                                | (np.diff(self.dst[idx]) != 0)])
        idx = idx[first]
        return idx, w[idx]

    def strong_components(self, exclude: np.ndarray | None = None) -> np.ndarray:
        """The strongly connected component label of every node (N,)."""
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import connected_components

        idx, _ = self.pair_edges(exclude=exclude)
        n = self.n_nodes
        g = csr_matrix((np.ones(len(idx)), (self.src[idx], self.dst[idx])), shape=(n, n))
        _, labels = connected_components(g, directed=True, connection="strong")
        return labels  # type: ignore[no-any-return]

    def cruise_nodes(self) -> np.ndarray:
        """Indices of the nodes a cruise edge starts or ends at."""
        c = self.kinds == CRUISE
        return np.unique(np.concatenate([self.src[c], self.dst[c]]))

    def largest_component_share(self) -> float:
        """The share of cruise nodes in the largest strongly connected component of the
        cruise and transition edges (1.0 without cruise nodes)."""
        cn = self.cruise_nodes()
        if not len(cn):
            return 1.0
        labels = self.strong_components(exclude=self.kinds == VERTIPORT)[cn]
        return float(np.bincount(labels).max() / len(cn))

    def summary(self) -> dict[str, Any]:
        """Counts and sizes (what ``utm network info`` prints)."""
        k = self.kinds
        L = self.length_m
        out: dict[str, Any] = {
            "nodes": self.n_nodes, "edges": self.n_edges,
            "edges_by_kind": {name: int((k == i).sum()) for i, name in enumerate(KINDS)},
            "length_km_by_kind": {name: float(L[k == i].sum() / 1e3)
                                  for i, name in enumerate(KINDS)},
            "pads": int(len(self.pads)),
            "cruise_levels_m": list(self.cruise_levels),
            "cruise_nodes": int(len(self.cruise_nodes())),
            "largest_scc_share": self.largest_component_share(),
            "capacity_total": int(self.capacity.sum()),
            "width_m": {"min": float(self.width_m.min()) if self.n_edges else None,
                        "mean": float(self.width_m.mean()) if self.n_edges else None},
        }
        out.update({k2: v for k2, v in self.meta.items() if k2 not in out})
        return out


@dataclass(frozen=True)
class EdgeSpec:
    """An edge to add (:meth:`Network.with_edges`): ids of its ends, its kind, points (m)."""

    id: str
    src: str
    dst: str
    kind: str
    points: np.ndarray
    capacity: int
    width_m: float


def edges_touching(network: Network, outline_xy: np.ndarray | Sequence[Sequence[float]],
                   z_lo: float, z_hi: float) -> frozenset[str]:
    """The ids of the edges whose polyline meets the prism of ``outline_xy`` (a polygon,
    (k, 2) m) between altitudes ``z_lo`` and ``z_hi`` (m): what a volume closes.

    A segment meets the prism when its part within the altitude range crosses the outline
    (exact: the segment is clipped to the altitude slab, then intersected with the
    polygon)."""
    import shapely

    poly = shapely.Polygon(np.asarray(outline_xy, float))
    out = set()
    for e, g in enumerate(network.geometry):
        for a, b in zip(g[:-1], g[1:], strict=True):
            seg = _clip_slab(a, b, float(z_lo), float(z_hi))
            if seg is None:
                continue
            p, q = seg
            geom = (shapely.Point(p[:2]) if np.allclose(p[:2], q[:2]) else
                    shapely.LineString([p[:2], q[:2]]))
            if poly.intersects(geom):
                out.add(network.edge_ids[e])
                break
    return frozenset(out)


def _clip_slab(a: np.ndarray, b: np.ndarray, lo: float, hi: float
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """The part of segment a-b with ``lo <= z <= hi``, or None."""
    za, zb = float(a[2]), float(b[2])
    if abs(zb - za) < 1e-12:
        return (a, b) if lo <= za <= hi else None
    t0, t1 = (lo - za) / (zb - za), (hi - za) / (zb - za)
    t0, t1 = max(0.0, min(t0, t1)), min(1.0, max(t0, t1))
    if t0 > t1:
        return None
    return a + t0 * (b - a), a + t1 * (b - a)
