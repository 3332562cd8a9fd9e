"""Operational intents: each accepted flight's 4D trajectory covered by Volume4D-shaped
volumes (ASTM F3548 / InterUSS), and the 4D intersection test between intents.

A flight's trajectory is cut into time chunks of at most ``chunk_s`` seconds. The volume of
a chunk ``[t0, t1]`` is the horizontal track of the chunk grown by ``buffer_h`` (a polygon
circumscribing the exact buffer, or a circle when the drone only moves vertically), between
``altitude_lower = max(0, z_min - buffer_v)`` and ``altitude_upper = z_max + buffer_v``, over
``time_start = t0`` and ``time_end = t1``. The buffers are half the separation plus the
tracking-error allowance (``buffer_h = H / 2 + e_h``, ``buffer_v = V / 2 + e_v``): two
flights whose intents do not intersect keep (H, V) as long as each stays within its
allowance of its trajectory. Intents are the coarser, F3548-style view: trajectories that
keep separation may still have intersecting intents (a chunk's volume covers its whole
track for its whole duration, and the allowance eats into adjacent levels).

Exports: the project frame (x, y in m, times in s from the scenario start) and, for a
georeferenced world (``world.georef``), WGS84 ``lng``/``lat`` vertices like F3548 intents.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io.outputs import atomic_write

#: Longest time span (s) of one volume.
CHUNK_S = 15.0
#: Polygon vertices per quarter circle of a buffer's rounded ends.
QUAD_SEGS = 3


@dataclass(frozen=True)
class Volume4D:
    """One volume: ``polygon`` ((k, 2) m, closed ring without the repeat) or a circle
    (``center`` (2,), ``radius`` m); altitudes (m, above ground) and times (s)."""

    flight_id: str
    altitude_lower: float
    altitude_upper: float
    time_start: float
    time_end: float
    polygon: tuple[tuple[float, float], ...] = ()
    center: tuple[float, float] | None = None
    radius: float = 0.0

    def shape(self) -> Any:
        import shapely

        if self.center is not None:
            return shapely.Point(self.center).buffer(
                self.radius / math.cos(math.pi / (4 * QUAD_SEGS)), quad_segs=QUAD_SEGS)
        return shapely.Polygon(self.polygon)

    def bounds(self) -> tuple[float, float, float, float]:
        if self.center is not None:
            r = self.radius
            return (self.center[0] - r, self.center[1] - r, self.center[0] + r,
                    self.center[1] + r)
        p = np.asarray(self.polygon)
        return (float(p[:, 0].min()), float(p[:, 1].min()), float(p[:, 0].max()),
                float(p[:, 1].max()))

    def to_json(self, to_lonlat: Any = None) -> dict[str, Any]:
        """F3548 ``Volume4D`` shape; with ``to_lonlat`` (x, y -> lon, lat) in WGS84."""
        vol: dict[str, Any] = {
            "altitude_lower": {"value": self.altitude_lower, "reference": "AGL", "units": "M"},
            "altitude_upper": {"value": self.altitude_upper, "reference": "AGL", "units": "M"},
        }
        if self.center is not None:
            c = self.center
            if to_lonlat is None:
                center: dict[str, float] = {"x": c[0], "y": c[1]}
            else:
                lon, lat = to_lonlat(np.array([c[0]]), np.array([c[1]]))
                center = {"lng": float(lon[0]), "lat": float(lat[0])}
            vol["outline_circle"] = {"center": center,
                                     "radius": {"value": self.radius, "units": "M"}}
        else:
            p = np.asarray(self.polygon)
            if to_lonlat is None:
                verts = [{"x": float(x), "y": float(y)} for x, y in p]
            else:
                lon, lat = to_lonlat(p[:, 0], p[:, 1])
                verts = [{"lng": float(a), "lat": float(b)} for a, b in zip(lon, lat,
                                                                            strict=True)]
            vol["outline_polygon"] = {"vertices": verts}
        return {"volume": vol,
                "time_start": {"value": self.time_start, "format": "seconds"},
                "time_end": {"value": self.time_end, "format": "seconds"}}


@dataclass(frozen=True, eq=False)
class IntentSet:
    """Every accepted flight's volumes, with the buffers that made them."""

    volumes: tuple[Volume4D, ...]
    buffer_h_m: float
    buffer_v_m: float
    tracking_allowance_m: tuple[float, float]
    separation_m: tuple[float, float]
    georef: Any = field(default=None, repr=False)
    priorities: dict[str, int] = field(default_factory=dict, repr=False)

    def by_flight(self) -> dict[str, list[Volume4D]]:
        out: dict[str, list[Volume4D]] = {}
        for v in self.volumes:
            out.setdefault(v.flight_id, []).append(v)
        return out

    def conflicts(self) -> set[tuple[str, str]]:
        """Flight pairs whose intents intersect in 4D: some pair of their volumes overlaps
        in time (open intervals), in altitude (open) and in outline (positive area)."""
        return intersecting_pairs(self.volumes)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "frame": "project (x east, y north, m; times in s from the scenario start)",
            "separation_m": {"horizontal": self.separation_m[0],
                             "vertical": self.separation_m[1]},
            "buffers_m": {"horizontal": self.buffer_h_m, "vertical": self.buffer_v_m,
                          "tracking_allowance_horizontal": self.tracking_allowance_m[0],
                          "tracking_allowance_vertical": self.tracking_allowance_m[1]},
            "intents": _intent_list(self, None),
        }
        to_ll = wgs84_transform(self.georef)
        if to_ll is not None:
            out["wgs84"] = {"crs": "EPSG:4326 (lng, lat), altitudes above ground",
                            "intents": _intent_list(self, to_ll)}
        return out

    def write(self, path: str | Path) -> Path:
        p = Path(path)
        atomic_write(p, json.dumps(self.to_json(), allow_nan=False), "intents JSON")
        return p


def _intent_list(s: IntentSet, to_ll: Any) -> list[dict[str, Any]]:
    return [{"flight_id": fid, "priority": s.priorities.get(fid, 0), "state": "Accepted",
             "volumes": [v.to_json(to_ll) for v in vols]}
            for fid, vols in s.by_flight().items()]


def flight_volumes(flight_id: str, t: np.ndarray, p: np.ndarray, buffer_h: float,
                   buffer_v: float, chunk_s: float = CHUNK_S) -> list[Volume4D]:
    """The volumes covering one trajectory (rows ``t`` (n,) s, ``p`` (n, 3) m)."""
    import shapely

    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float)
    n = max(1, math.ceil((t[-1] - t[0]) / chunk_s - 1e-9))
    edges = np.linspace(t[0], t[-1], n + 1)
    grow = buffer_h / math.cos(math.pi / (4 * QUAD_SEGS))  # polygon around the exact buffer
    out: list[Volume4D] = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        inner = (t > a) & (t < b)
        ts = np.concatenate([[a], t[inner], [b]])
        ps = np.column_stack([np.interp(ts, t, p[:, k]) for k in range(3)])
        lo = max(0.0, float(ps[:, 2].min()) - buffer_v)
        hi = float(ps[:, 2].max()) + buffer_v
        xy = ps[:, :2]
        keep = np.concatenate([[True], np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-6])
        xy = xy[keep]
        if len(xy) == 1:
            out.append(Volume4D(flight_id, lo, hi, float(a), float(b),
                                center=(float(xy[0, 0]), float(xy[0, 1])), radius=buffer_h))
            continue
        poly = shapely.LineString(xy).buffer(grow, quad_segs=QUAD_SEGS)
        ring = np.asarray(poly.exterior.coords)[:-1]
        out.append(Volume4D(flight_id, lo, hi, float(a), float(b),
                            tuple((float(x), float(y)) for x, y in ring)))
    return out


def build_intents(result: Any, chunk_s: float = CHUNK_S) -> IntentSet:
    """The intents of a :class:`~.core.TrafficResult`'s accepted flights."""
    eh, ev = result.tracking_allowance_m
    bh = result.h_m / 2.0 + eh
    bv = result.v_m / 2.0 + ev
    vols: list[Volume4D] = []
    prio: dict[str, int] = {}
    for f in result.accepted:
        vols += flight_volumes(f.request.flight_id, f.t, f.xyz, bh, bv, chunk_s)
        prio[f.request.flight_id] = int(f.request.priority)
    return IntentSet(tuple(vols), bh, bv, (float(eh), float(ev)), (result.h_m, result.v_m),
                     getattr(result.world, "georef", None), prio)


def intersecting_pairs(volumes: Sequence[Volume4D]) -> set[tuple[str, str]]:
    """Flight pairs with intersecting volumes (see :meth:`IntentSet.conflicts`)."""
    import shapely

    from .separation import SpaceTimeIndex

    n = len(volumes)
    if n < 2:
        return set()
    lo = np.empty((n, 4))
    hi = np.empty((n, 4))
    for i, v in enumerate(volumes):
        x0, y0, x1, y1 = v.bounds()
        lo[i] = (x0, y0, v.altitude_lower, v.time_start)
        hi[i] = (x1, y1, v.altitude_upper, v.time_end)
    ext = float(np.median(hi[:, 0] - lo[:, 0])) if n else 50.0
    idx = SpaceTimeIndex(max(2.0 * ext, 20.0), 20.0, 30.0, 20)
    idx.insert(lo, hi, np.arange(n))
    ia: list[int] = []
    ib: list[int] = []
    fid = [v.flight_id for v in volumes]
    for i in range(n):
        for j in idx.query(lo[i], hi[i]).tolist():
            if j <= i or fid[j] == fid[i]:
                continue
            if (lo[i, 3] < hi[j, 3] and lo[j, 3] < hi[i, 3] and lo[i, 2] < hi[j, 2]
                    and lo[j, 2] < hi[i, 2] and lo[i, 0] < hi[j, 0] and lo[j, 0] < hi[i, 0]
                    and lo[i, 1] < hi[j, 1] and lo[j, 1] < hi[i, 1]):
                ia.append(i)
                ib.append(j)
    if not ia:
        return set()
    shapes = np.array([v.shape() for v in volumes], dtype=object)
    ga, gb = shapes[np.asarray(ia)], shapes[np.asarray(ib)]
    hit = shapely.intersects(ga, gb) & ~shapely.touches(ga, gb)
    out: set[tuple[str, str]] = set()
    for i, j in zip(np.asarray(ia)[hit].tolist(), np.asarray(ib)[hit].tolist(), strict=True):
        a, b = sorted((fid[i], fid[j]))
        out.add((a, b))
    return out


def wgs84_transform(georef: Any) -> Any:
    """``(x, y) -> (lon, lat)`` for a world's georeference
    (:class:`~utm_toolkit.geometry.georef.Georef`), or None for a synthetic world."""
    if georef is None:
        return None
    return georef.to_wgs84
