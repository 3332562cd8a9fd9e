"""Operational intents: each accepted flight's 4D trajectory wholly contained in ASTM F3548
``Volume4D`` volumes, as small as practical, and their exact 4D intersection test.

Volumes (the "Intents" contract of docs/ARCHITECTURE.md). A flight's trajectory is cut
into pieces along its rows, wherever its horizontal travel reaches a multiple of
``chunk_h`` (a third of the horizontal buffer), its vertical travel a multiple of ``chunk_v``
(the vertical buffer) or its time a multiple of ``chunk_s`` (the cut instants interpolated
on the piecewise-linear trajectory), so no piece travels more. A piece's volume
is its horizontal track grown by the horizontal buffer ``b_h`` (a polygon circumscribing the
exact buffer, or a circle where the drone only moves vertically), from ``max(0, z_min -
b_v)`` to ``z_max + b_v`` over the piece's closed time span. Every instant of the trajectory
is inside the volume of its piece, with at least ``b_h`` horizontally and ``b_v``
vertically (clipped at the ground) around it. The buffers are half the separation plus the
tracking allowance (``b_h = H / 2 + e_h``, ``b_v = V / 2 + e_v``), so that disjoint intents
alone keep two flights' planned trajectories (H + 2 e_h, V + 2 e_v) apart, and their flown
ones (H, V) while each stays within its allowance. With these piece lengths the 4D measure of
a flight's volumes is within a small factor of its trajectory swept by the buffers
(:func:`tightness`). Conversely two trajectories at least ``2 GROW b_h + 2 chunk_h`` apart
horizontally (or ``2 b_v + 2 chunk_v`` vertically) at every instant have disjoint intents:
at an instant both pieces span, every point of one piece's track is within ``chunk_h`` of
its drone.

Intersection (F3548 at ``IntersectionMinimumPrecisionCm``): two volumes intersect when
their time spans overlap by a positive duration, their altitude ranges by at least the
precision (1 cm) and their outlines by a region at least that wide (the outlines, each
shrunk by half the precision, still intersect). Intents intersect when some pair of their
volumes does. Volumes that touch do not intersect.

Files: ``intents.json`` holds, for a georeferenced world, every volume as
``uas_standards.astm.f3548.v21.api.Volume4D`` (outlines in ``lat``/``lng``, altitudes
``W84`` in metres: the ground's ellipsoid height, 0 unless the world knows it, plus the
height above ground; RFC3339 times from the traffic's epoch); ``intents_local.json`` the same
volumes in the world frame (``x``/``y`` outlines, heights above ground, seconds from the
epoch).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.outputs import atomic_write

#: Longest time span (s) of one volume (a drone at rest, hovering or waiting).
CHUNK_S = 60.0
#: A piece's horizontal travel, at most, as a share of the horizontal buffer (the vertical:
#: the vertical buffer).
CHUNK_SHARE_H = 1.0 / 3.0
#: Polygon vertices per quarter circle of a buffer's rounded ends.
QUAD_SEGS = 3
#: The circumscribed polygon's growth over the exact buffer radius.
GROW = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS))
#: The traffic's default epoch (the start of its seconds), RFC3339.
DEFAULT_EPOCH = "2026-01-01T00:00:00Z"


def precision_m() -> float:
    """F3548's ``IntersectionMinimumPrecisionCm`` in metres (uas_standards)."""
    from uas_standards.astm.f3548.v21.constants import IntersectionMinimumPrecisionCm

    return float(IntersectionMinimumPrecisionCm) / 100.0


def parse_epoch(text: str | _dt.datetime | None) -> _dt.datetime:
    """An RFC3339 time with its zone (``2026-01-01T00:00:00Z``) as an aware datetime.

    Raises
    ------
    InputError
        For a text that is not an RFC3339 date-time with a time zone.
    """
    from ..io.inputs import shown

    if text is None:
        text = DEFAULT_EPOCH
    if isinstance(text, _dt.datetime):
        if text.tzinfo is None:
            raise InputError(f"epoch {text.isoformat()}: expected a time zone (RFC3339)")
        return text.astimezone(_dt.UTC)
    s = str(text).strip()
    import re

    if not re.fullmatch(r"\d{4}-\d{2}-\d{2}[Tt]\d{2}:\d{2}:\d{2}(\.\d+)?([Zz]|[+-]\d{2}:\d{2})",
                        s):
        raise InputError(f"epoch {shown(text)}: expected an RFC3339 date-time with a zone, "
                         "e.g. 2026-01-01T00:00:00Z")
    try:
        t = _dt.datetime.fromisoformat(s.replace("z", "Z").replace("Z", "+00:00"))
    except ValueError:
        raise InputError(f"epoch {shown(text)}: not a valid date and time (RFC3339, e.g. "
                         "2026-01-01T00:00:00Z)") from None
    return t.astimezone(_dt.UTC)


def rfc3339(epoch: _dt.datetime, seconds: float) -> str:
    """``epoch + seconds`` as an RFC3339 string in UTC ('Z'), microseconds kept."""
    t = epoch + _dt.timedelta(seconds=float(seconds))
    return t.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


@dataclass(frozen=True, eq=False)
class Volume:
    """One ``Volume4D`` in the world frame: ``polygon`` ((k, 2) m array, a ring without the
    repeat) or a circle (``center`` (2,), ``radius`` m); heights above ground (m) and times
    (s from the epoch)."""

    flight_id: str
    altitude_lower: float
    altitude_upper: float
    time_start: float
    time_end: float
    polygon: np.ndarray | None = None
    center: tuple[float, float] | None = None
    radius: float = 0.0

    def shape(self) -> Any:
        """The outline as a shapely geometry (a circle as its circumscribed polygon; made
        once)."""
        g = self.__dict__.get("_shape")
        if g is None:
            import shapely

            if self.center is not None:
                g = shapely.Point(self.center).buffer(self.radius * GROW, quad_segs=QUAD_SEGS)
            else:
                g = shapely.Polygon(self.polygon)
            self.__dict__["_shape"] = g
        return g

    def bounds(self) -> tuple[float, float, float, float]:
        """The outline's bounding box (m; made once)."""
        b = self.__dict__.get("_bounds")
        if b is None:
            if self.center is not None:
                r = self.radius * GROW
                b = (self.center[0] - r, self.center[1] - r, self.center[0] + r,
                     self.center[1] + r)
            else:
                p = np.asarray(self.polygon)
                b = (float(p[:, 0].min()), float(p[:, 1].min()), float(p[:, 0].max()),
                     float(p[:, 1].max()))
            self.__dict__["_bounds"] = b
        return b  # type: ignore[no-any-return]

    def area(self) -> float:
        """Outline area (m^2); a circle's exact area."""
        if self.center is not None:
            return math.pi * self.radius ** 2
        return float(self.shape().area)

    def measure(self) -> float:
        """4D measure (m^3 s): area x height x duration."""
        return self.area() * (self.altitude_upper - self.altitude_lower) * \
            (self.time_end - self.time_start)

    # ------------------------------------------------------------------ JSON
    def to_local(self) -> dict[str, Any]:
        """The world-frame ``Volume4D`` shape (``x``/``y``, heights above ground, seconds)."""
        vol: dict[str, Any] = {
            "altitude_lower": {"value": self.altitude_lower, "reference": "AGL", "units": "M"},
            "altitude_upper": {"value": self.altitude_upper, "reference": "AGL", "units": "M"},
        }
        if self.center is not None:
            vol["outline_circle"] = {"center": {"x": self.center[0], "y": self.center[1]},
                                     "radius": {"value": self.radius, "units": "M"}}
        else:
            vol["outline_polygon"] = {"vertices": [{"x": x, "y": y}
                                                   for x, y in np.asarray(self.polygon).tolist()]}
        return {"volume": vol,
                "time_start": {"value": self.time_start, "format": "seconds"},
                "time_end": {"value": self.time_end, "format": "seconds"}}

    def to_f3548(self, georef: Any, epoch: _dt.datetime, ground_m: float = 0.0) -> Any:
        """This volume as ``uas_standards.astm.f3548.v21.api.Volume4D`` (WGS84 outline,
        W84 altitudes: ``ground_m`` plus the height above ground, RFC3339 times)."""
        from uas_standards.astm.f3548.v21 import api

        if self.center is not None:
            lon, lat = georef.to_wgs84(np.array([self.center[0]]), np.array([self.center[1]]))
            circle = api.Circle(center=api.LatLngPoint(lat=float(lat[0]), lng=float(lon[0])),
                                radius=api.Radius(value=float(self.radius), units="M"))
            v3 = api.Volume3D(outline_circle=circle)
        else:
            p = np.asarray(self.polygon)
            lon, lat = georef.to_wgs84(p[:, 0], p[:, 1])
            v3 = api.Volume3D(outline_polygon=api.Polygon(vertices=[
                api.LatLngPoint(lat=float(b), lng=float(a)) for a, b in zip(lon, lat,
                                                                            strict=True)]))
        v3.altitude_lower = api.Altitude(value=float(ground_m + self.altitude_lower),
                                         reference="W84", units="M")
        v3.altitude_upper = api.Altitude(value=float(ground_m + self.altitude_upper),
                                         reference="W84", units="M")
        return api.Volume4D(volume=v3,
                            time_start=api.Time(value=rfc3339(epoch, self.time_start),
                                                format="RFC3339"),
                            time_end=api.Time(value=rfc3339(epoch, self.time_end),
                                              format="RFC3339"))


# ============================================================================ building
def _crossings(C: np.ndarray, t: np.ndarray, step: float) -> np.ndarray:
    """Instants at which the non-decreasing piecewise-linear ``C(t)`` (values at ``t``)
    first reaches each multiple of ``step`` above ``C[0]``."""
    targets = C[0] + step * np.arange(1, int(math.floor((C[-1] - C[0]) / step)) + 1)
    if len(targets) == 0:
        return np.zeros(0)
    k = np.clip(np.searchsorted(C, targets, side="left"), 1, len(C) - 1)
    c0, c1 = C[k - 1], C[k]
    f = np.where(c1 > c0, (targets - c0) / np.where(c1 > c0, c1 - c0, 1.0), 1.0)
    return t[k - 1] + f * (t[k] - t[k - 1])


def _cuts(t: np.ndarray, p: np.ndarray, chunk_h: float, chunk_v: float,
          chunk_s: float) -> np.ndarray:
    """Instants at which a piece ends (the first and last row's included): wherever the
    horizontal travel reaches a multiple of ``chunk_h`` m, the vertical travel a multiple of
    ``chunk_v`` m or the time a multiple of ``chunk_s`` s from the start (travel is
    piecewise linear in time: the instants are exact), so no piece travels more."""
    H = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(p[:, 0]), np.diff(p[:, 1])))])
    Z = np.concatenate([[0.0], np.cumsum(np.abs(np.diff(p[:, 2])))])
    cuts = np.concatenate([[t[0], t[-1]], _crossings(H, t, chunk_h),
                           _crossings(Z, t, chunk_v),
                           t[0] + chunk_s * np.arange(1, int((t[-1] - t[0]) / chunk_s) + 1)])
    cuts = np.unique(cuts[(cuts >= t[0]) & (cuts <= t[-1])])
    keep = np.concatenate([[True], np.diff(cuts) > 1e-6])
    cuts = cuts[keep]
    cuts[-1] = t[-1]
    return cuts


def chunks(buffer_h: float, buffer_v: float) -> tuple[float, float]:
    """The longest horizontal and vertical travel (m) of one piece for these buffers."""
    return max(buffer_h * CHUNK_SHARE_H, 1.0), max(buffer_v, 1.0)


def flight_volumes(flight_id: str, t: np.ndarray, p: np.ndarray, buffer_h: float,
                   buffer_v: float, chunk_h: float | None = None, chunk_v: float | None = None,
                   chunk_s: float = CHUNK_S) -> list[Volume]:
    """The volumes wholly containing one trajectory (rows ``t`` (n,) s, ``p`` (n, 3) m) with
    the buffers around it (see the module docstring). ``chunk_h``/``chunk_v`` default to
    :func:`chunks`."""
    import shapely

    t = np.asarray(t, dtype=float)
    p = np.asarray(p, dtype=float).reshape(-1, 3)
    dh, dv = chunks(buffer_h, buffer_v)
    ch = float(chunk_h) if chunk_h else dh
    cv = float(chunk_v) if chunk_v else dv
    edges = _cuts(t, p, ch, cv, chunk_s) if len(t) > 1 else np.array([t[0], t[0]])
    a, b = edges[:-1], edges[1:]
    n = len(a)
    # each piece: its ends (interpolated) and the rows strictly inside it, in order
    lo_i = np.searchsorted(t, a, side="right")
    hi_i = np.searchsorted(t, b, side="left")
    inner = np.maximum(hi_i - lo_i, 0)
    counts = inner + 2
    piece = np.repeat(np.arange(n), counts)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    pos = np.arange(len(piece)) - start[piece]
    row = lo_i[piece] + pos - 1  # the row of an inner point
    ends = (pos == 0) | (pos == counts[piece] - 1)
    tt = np.where(pos == 0, a[piece], np.where(pos == counts[piece] - 1, b[piece],
                                               t[np.clip(row, 0, len(t) - 1)]))
    P = np.empty((len(tt), 3))
    P[~ends] = p[row[~ends]]
    for k in range(3):
        P[ends, k] = np.interp(tt[ends], t, p[:, k])
    zlo = np.minimum.reduceat(P[:, 2], start)
    zhi = np.maximum.reduceat(P[:, 2], start)
    xlo = np.minimum.reduceat(P[:, 0], start)
    xhi = np.maximum.reduceat(P[:, 0], start)
    ylo = np.minimum.reduceat(P[:, 1], start)
    yhi = np.maximum.reduceat(P[:, 1], start)
    lower = np.maximum(0.0, zlo - buffer_v)
    upper = zhi + buffer_v
    still = (xhi - xlo <= 1e-6) & (yhi - ylo <= 1e-6)  # only vertical motion: a circle
    out: list[Volume | None] = [None] * n
    for k in np.flatnonzero(still).tolist():
        out[k] = Volume(flight_id, float(lower[k]), float(upper[k]), float(a[k]), float(b[k]),
                        center=(float(P[start[k], 0]), float(P[start[k], 1])),
                        radius=buffer_h)
    moving = np.flatnonzero(~still)
    if len(moving):
        sel = np.isin(piece, moving)
        lines = shapely.linestrings(P[sel, :2], indices=np.searchsorted(moving, piece[sel]))
        polys = shapely.buffer(lines, buffer_h * GROW, quad_segs=QUAD_SEGS)
        coords, idx = shapely.get_coordinates(shapely.get_exterior_ring(polys),
                                              return_index=True)
        bounds = np.concatenate([[0], np.flatnonzero(np.diff(idx)) + 1, [len(idx)]])
        box = shapely.bounds(polys)
        for j, k in enumerate(moving.tolist()):
            ring = coords[bounds[j]:bounds[j + 1] - 1]  # without the closing repeat
            v = Volume(flight_id, float(lower[k]), float(upper[k]), float(a[k]), float(b[k]),
                       ring)
            v.__dict__["_shape"] = polys[j]
            v.__dict__["_bounds"] = tuple(box[j].tolist())
            out[k] = v
    return [v for v in out if v is not None]


def swept_measure(t: np.ndarray, p: np.ndarray, buffer_h: float, buffer_v: float) -> float:
    """4D measure (m^3 s) of the trajectory swept by the buffers: at each instant a disc of
    radius ``buffer_h`` times the height ``min(z + b_v, z + b_v) - max(0, z - b_v)``."""
    t = np.asarray(t, float)
    z = np.asarray(p, float)[:, 2]
    total = 0.0
    for k in range(len(t) - 1):
        # the height is piecewise linear in z (kink at z = b_v): integrate exactly
        za, zb, d = z[k], z[k + 1], t[k + 1] - t[k]
        if d <= 0:
            continue
        pts = [0.0, 1.0]
        if (za - buffer_v) * (zb - buffer_v) < 0:
            pts.insert(1, (buffer_v - za) / (zb - za))
        for u0, u1 in zip(pts[:-1], pts[1:], strict=True):
            zm = za + 0.5 * (u0 + u1) * (zb - za)
            hgt = (zm + buffer_v) - max(0.0, zm - buffer_v)
            total += hgt * (u1 - u0) * d
    return math.pi * buffer_h ** 2 * total


def tightness(volumes: Sequence[Volume], t: np.ndarray, p: np.ndarray, buffer_h: float,
              buffer_v: float) -> float:
    """The 4D measure of ``volumes`` (summed: an upper bound of their union's) over that
    of the trajectory swept by the buffers (>= 1; 1 is as tight as an extruded outline
    can be)."""
    swept = swept_measure(t, p, buffer_h, buffer_v)
    return sum(v.measure() for v in volumes) / swept if swept > 0 else math.inf


def contains(volumes: Sequence[Volume], t: np.ndarray, p: np.ndarray, tol_m: float = 1e-6
             ) -> np.ndarray:
    """Whether each point ``p[k]`` (m) at time ``t[k]`` (s) lies in one of ``volumes``
    whose time span holds ``t[k]`` (bool (n,)); ``tol_m`` forgives round-off."""
    import shapely

    t = np.asarray(t, float)
    p = np.asarray(p, float).reshape(-1, 3)
    inside = np.zeros(len(t), dtype=bool)
    for v in volumes:
        sel = np.flatnonzero(~inside & (t >= v.time_start - 1e-9) & (t <= v.time_end + 1e-9)
                             & (p[:, 2] >= v.altitude_lower - tol_m)
                             & (p[:, 2] <= v.altitude_upper + tol_m))
        if len(sel) == 0:
            continue
        shape = v.shape().buffer(tol_m) if tol_m > 0 else v.shape()
        ok = shapely.contains_xy(shape, p[sel, 0], p[sel, 1])
        inside[sel[ok]] = True
    return inside


# ============================================================================ intersection
class IntentIndex:
    """Accepted flights' volumes in a space-time index, with the exact F3548 intersection
    test at :func:`precision_m` (see the module docstring)."""

    def __init__(self, cell_m: float = 60.0, zcell_m: float = 20.0, tcell_s: float = 30.0
                 ) -> None:
        from .separation import SpaceTimeIndex

        self.index = SpaceTimeIndex(cell_m, zcell_m, tcell_s, 20)
        self.volumes: list[Volume] = []
        self.eps = precision_m()
        cap = 1 << 12
        self.lo = np.empty((cap, 4))
        self.hi = np.empty((cap, 4))
        self.priority = np.empty(cap, np.int64)
        self.owner = np.empty(cap, np.int64)  # an index into self.flights
        self.shrunk = np.empty(cap, dtype=object)  # outlines shrunk by half the precision
        self.flights: list[str] = []
        self.n = 0

    def _room(self, need: int) -> None:
        cap = len(self.priority)
        if need <= cap:
            return
        while cap < need:
            cap *= 2
        for name in ("lo", "hi", "priority", "owner", "shrunk"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def add(self, volumes: Sequence[Volume], priority: int) -> None:
        """Index one accepted flight's volumes."""
        import shapely

        if not volumes:
            return
        lo, hi = _boxes(volumes)
        m = len(volumes)
        self._room(self.n + m)
        s = slice(self.n, self.n + m)
        self.lo[s], self.hi[s] = lo, hi
        self.priority[s] = int(priority)
        self.owner[s] = len(self.flights)
        self.flights.append(volumes[0].flight_id)
        shrunk = shapely.buffer(np.array([v.shape() for v in volumes], dtype=object),
                                -0.5 * self.eps)
        shapely.prepare(shrunk)
        self.shrunk[s] = shrunk
        self.volumes.extend(volumes)
        self.index.insert(lo, hi, np.arange(self.n, self.n + m))
        self.n += m

    def first_hit(self, volumes: Sequence[Volume], min_priority: int | None = None
                  ) -> tuple[str, int] | None:
        """``(flight_id, priority)`` of an indexed volume that one of ``volumes``
        intersects (only those of priority >= ``min_priority`` when given), or None."""
        import shapely

        if not volumes or self.n == 0:
            return None
        lo, hi = _boxes(volumes)
        ks: list[np.ndarray] = []
        js: list[np.ndarray] = []
        for k in range(len(volumes)):
            cand = self.index.query(lo[k], hi[k])
            if len(cand):
                ks.append(np.full(len(cand), k))
                js.append(cand)
        if not js:
            return None
        K, J = np.concatenate(ks), np.concatenate(js)
        e = self.eps
        keep = ((lo[K, 3] < self.hi[J, 3]) & (self.lo[J, 3] < hi[K, 3])
                & (lo[K, 2] < self.hi[J, 2] - e) & (self.lo[J, 2] < hi[K, 2] - e)
                & (lo[K, 0] < self.hi[J, 0] - e) & (self.lo[J, 0] < hi[K, 0] - e)
                & (lo[K, 1] < self.hi[J, 1] - e) & (self.lo[J, 1] < hi[K, 1] - e))
        if min_priority is not None:
            keep &= self.priority[J] >= min_priority
        K, J = K[keep], J[keep]
        if len(K) == 0:
            return None
        mine = shapely.buffer(np.array([volumes[k].shape() for k in np.unique(K)],
                                       dtype=object), -0.5 * e)
        which = np.searchsorted(np.unique(K), K)
        hit = np.flatnonzero(shapely.intersects(mine[which], self.shrunk[J]))
        if len(hit) == 0:
            return None
        j = int(J[hit[0]])
        return self.flights[int(self.owner[j])], int(self.priority[j])


def _boxes(volumes: Sequence[Volume]) -> tuple[np.ndarray, np.ndarray]:
    lo = np.empty((len(volumes), 4))
    hi = np.empty((len(volumes), 4))
    for i, v in enumerate(volumes):
        x0, y0, x1, y1 = v.bounds()
        lo[i] = (x0, y0, v.altitude_lower, v.time_start)
        hi[i] = (x1, y1, v.altitude_upper, v.time_end)
    return lo, hi


def _boxes_overlap(alo: np.ndarray, ahi: np.ndarray, blo: np.ndarray, bhi: np.ndarray,
                   eps: float) -> bool:
    """The bounding boxes overlap: in time by a positive duration, in x, y, z by eps."""
    return bool(alo[3] < bhi[3] and blo[3] < ahi[3]
                and alo[2] < bhi[2] - eps and blo[2] < ahi[2] - eps
                and alo[0] < bhi[0] - eps and blo[0] < ahi[0] - eps
                and alo[1] < bhi[1] - eps and blo[1] < ahi[1] - eps)


def intersecting_pairs(volumes: Sequence[Volume], priorities: dict[str, int] | None = None
                       ) -> dict[str, set[tuple[str, str]]]:
    """Flight pairs whose intents intersect (see the module docstring): ``{"equal": ...,
    "different": ...}`` by the pair's priorities (all ``equal`` without them)."""
    import shapely

    from .separation import SpaceTimeIndex

    out: dict[str, set[tuple[str, str]]] = {"equal": set(), "different": set()}
    n = len(volumes)
    if n < 2:
        return out
    eps = precision_m()
    lo, hi = _boxes(volumes)
    ext = float(np.median(hi[:, 0] - lo[:, 0]))
    idx = SpaceTimeIndex(max(2.0 * ext, 20.0), 20.0, 30.0, 20)
    idx.insert(lo, hi, np.arange(n))
    ia: list[int] = []
    ib: list[int] = []
    fid = [v.flight_id for v in volumes]
    for i in range(n):
        for j in idx.query(lo[i], hi[i]).tolist():
            if j <= i or fid[j] == fid[i]:
                continue
            if _boxes_overlap(lo[i], hi[i], lo[j], hi[j], eps):
                ia.append(i)
                ib.append(j)
    if not ia:
        return out
    need = sorted(set(ia) | set(ib))
    shapes = np.empty(n, dtype=object)
    shapes[need] = [volumes[i].shape().buffer(-0.5 * eps) for i in need]
    ga, gb = shapes[np.asarray(ia)], shapes[np.asarray(ib)]
    hit = shapely.intersects(ga, gb)
    prio = priorities or {}
    for i, j in zip(np.asarray(ia)[hit].tolist(), np.asarray(ib)[hit].tolist(), strict=True):
        a, b = sorted((fid[i], fid[j]))
        same = prio.get(a, 0) == prio.get(b, 0)
        out["equal" if same else "different"].add((a, b))
    return out


# ============================================================================ the set
@dataclass(frozen=True, eq=False)
class IntentSet:
    """Every accepted flight's volumes, with the buffers that made them.

    ``volumes`` by flight id (flight order); ``georef`` the world's georeference (None:
    no WGS84 file); ``epoch`` what the seconds count from.
    """

    flights: dict[str, tuple[Volume, ...]]
    buffer_h_m: float
    buffer_v_m: float
    tracking_allowance_m: tuple[float, float]
    separation_m: tuple[float, float]
    georef: Any = field(default=None, repr=False)
    priorities: dict[str, int] = field(default_factory=dict, repr=False)
    epoch: _dt.datetime = field(default_factory=lambda: parse_epoch(None))
    ground_m: float = 0.0

    @property
    def volumes(self) -> tuple[Volume, ...]:
        return tuple(v for vols in self.flights.values() for v in vols)

    def by_flight(self) -> dict[str, list[Volume]]:
        return {k: list(v) for k, v in self.flights.items()}

    def conflicts(self) -> dict[str, set[tuple[str, str]]]:
        """Flight pairs whose intents intersect, by equal / different priority."""
        return intersecting_pairs(self.volumes, self.priorities)

    def _header(self) -> dict[str, Any]:
        return {
            "format": "utm-intents/2",
            "epoch": rfc3339(self.epoch, 0.0),
            "separation_m": {"horizontal": self.separation_m[0],
                             "vertical": self.separation_m[1]},
            "buffers_m": {"horizontal": self.buffer_h_m, "vertical": self.buffer_v_m,
                          "tracking_allowance_horizontal": self.tracking_allowance_m[0],
                          "tracking_allowance_vertical": self.tracking_allowance_m[1]},
            "intersection_precision_m": precision_m(),
        }

    def _entries(self, volume: Any) -> list[dict[str, Any]]:
        return [{"flight_id": fid, "priority": self.priorities.get(fid, 0),
                 "state": "Accepted", "volumes": [volume(v) for v in vols]}
                for fid, vols in self.flights.items()]

    def to_local_json(self) -> dict[str, Any]:
        """``intents_local.json``: the world frame, heights above ground, seconds."""
        return {**self._header(), "frame": "world (x east, y north, m; z above ground; "
                "times in s from the epoch)", "intents": self._entries(Volume.to_local)}

    def to_json(self) -> dict[str, Any]:
        """``intents.json``: F3548 ``Volume4D`` in WGS84 for a georeferenced world, else the
        world-frame volumes."""
        if self.georef is None:
            return self.to_local_json()
        return {**self._header(), "frame": "WGS84 (F3548 Volume4D: lat/lng, W84 altitudes "
                f"= {self.ground_m:g} m ground ellipsoid height + height above ground, "
                "RFC3339 times)", "ground_ellipsoid_height_m": self.ground_m,
                "intents": self._entries(lambda v: v.to_f3548(self.georef, self.epoch,
                                                               self.ground_m))}

    def write(self, out_dir: str | Path) -> tuple[Path, Path]:
        """``intents.json`` and ``intents_local.json`` into ``out_dir`` (created)."""
        from ..io.outputs import check_output_dir

        d = check_output_dir(out_dir, "intents folder")
        a = d / "intents.json"
        b = d / "intents_local.json"
        atomic_write(a, json.dumps(self.to_json(), allow_nan=False), "intents JSON")
        atomic_write(b, json.dumps(self.to_local_json(), allow_nan=False),
                     "intents JSON (world frame)")
        return a, b


def buffers(result: Any) -> tuple[float, float]:
    """The intent buffers ``(H / 2 + e_h, V / 2 + e_v)`` (m) of a traffic result."""
    eh, ev = result.tracking_allowance_m
    return result.h_m / 2.0 + eh, result.v_m / 2.0 + ev


def build_intents(result: Any, epoch: Any = None, georef: Any = None,
                  volumes: Mapping[str, Sequence[Volume]] | None = None) -> IntentSet:
    """The intents of a :class:`~.core.TrafficResult`'s accepted flights (``volumes``: the
    ones its strategy already built, by flight id)."""
    bh, bv = buffers(result)
    flights: dict[str, tuple[Volume, ...]] = {}
    prio: dict[str, int] = {}
    have = volumes or {}
    for f in result.accepted:
        fid = f.request.flight_id
        vols = have.get(fid)
        if vols is None:
            vols = flight_volumes(fid, *intent_rows(f, result), bh, bv)
        flights[fid] = tuple(vols)
        prio[fid] = int(f.request.priority)
    eh, ev = result.tracking_allowance_m
    geo = georef if georef is not None else getattr(result.world, "georef", None)
    return IntentSet(flights, bh, bv, (float(eh), float(ev)), (result.h_m, result.v_m), geo,
                     prio, parse_epoch(epoch))


def intent_rows(outcome: Any, result: Any) -> tuple[np.ndarray, np.ndarray]:
    """The rows an accepted flight's intent covers: its trajectory, and after its landing
    the pad dwell (at rest on the pad) when the traffic reserves one."""
    dwell = float(getattr(result, "pad_dwell_s", 0.0) or 0.0)
    return with_dwell(outcome.t, outcome.xyz, dwell)


def with_dwell(t: np.ndarray, p: np.ndarray, dwell_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``t``, ``p`` extended by ``dwell_s`` seconds at rest at the last point."""
    if dwell_s <= 0 or len(t) == 0:
        return t, p
    return np.append(t, t[-1] + dwell_s), np.vstack([p, p[-1:]])


def count_pairs(pairs: dict[str, set[tuple[str, str]]]) -> dict[str, int]:
    return {k: len(v) for k, v in pairs.items()}


def iter_volumes(intents: Iterable[Sequence[Volume]]) -> Iterable[Volume]:
    for vols in intents:
        yield from vols
