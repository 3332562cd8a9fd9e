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
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..geometry.constraints.timeutil import DEFAULT_EPOCH  # noqa: F401 (the traffic's default)
from .pieces import AX, AY, BX, BY, GROW, QUAD_SEGS, T0, T1, Z0, Z1, IntentShape, row_pieces, still


def precision_m() -> float:
    """F3548's ``IntersectionMinimumPrecisionCm`` in metres (uas_standards)."""
    from uas_standards.astm.f3548.v21.constants import IntersectionMinimumPrecisionCm

    return float(IntersectionMinimumPrecisionCm) / 100.0


def parse_epoch(text: str | _dt.datetime | None) -> _dt.datetime:
    """An RFC3339 time with its zone (``2026-01-01T00:00:00Z``) as an aware UTC datetime:
    the constraints' :func:`~utm_toolkit.geometry.constraints.parse_epoch`, stricter on
    text (F3548 times are RFC3339 with seconds).

    Raises
    ------
    InputError
        For a text that is not an RFC3339 date-time with a time zone.
    """
    import re

    from ..geometry.constraints.timeutil import parse_epoch as parse_any_epoch
    from ..io.inputs import shown

    if isinstance(text, str) and not re.fullmatch(
            r"\d{4}-\d{2}-\d{2}[Tt]\d{2}:\d{2}:\d{2}(\.\d+)?([Zz]|[+-]\d{2}:\d{2})",
            text.strip()):
        raise InputError(f"epoch {shown(text)}: expected an RFC3339 date-time with a zone, "
                         "e.g. 2026-01-01T00:00:00Z")
    return parse_any_epoch(text, "epoch")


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


# ============================================================================ from pieces
def _stadiums(pieces: np.ndarray, R: float) -> np.ndarray:
    """Outline rings (m, 14, 2) of moving pieces: each track grown by ``R`` with half
    12-gon caps (the polygon ``shapely.buffer`` makes with :data:`QUAD_SEGS`), counter-
    clockwise, without the closing repeat."""
    a = pieces[:, [AX, AY]]
    b = pieces[:, [BX, BY]]
    d = b - a
    u = d / np.linalg.norm(d, axis=1)[:, None]
    n = np.column_stack([-u[:, 1], u[:, 0]])
    th = np.radians(90.0 / QUAD_SEGS * np.arange(2 * QUAD_SEGS + 1) - 90.0)
    # (pieces, vertices, 2): the cap's directions from its end, -90..90 deg off the track
    arc = R * (np.cos(th)[None, :, None] * u[:, None, :]
               + np.sin(th)[None, :, None] * n[:, None, :])
    return np.concatenate([b[:, None, :] + arc, a[:, None, :] - arc], axis=1)  # type: ignore[no-any-return]


def volumes_of(flight_id: str, pieces: np.ndarray, shape: IntentShape) -> list[Volume]:
    """The ``Volume4D`` of each piece (see :mod:`.pieces`)."""
    pieces = np.asarray(pieces, dtype=float).reshape(-1, 8)
    lower = shape.lower(pieces[:, Z0])
    upper = shape.upper(pieces[:, Z1])
    circle = still(pieces)
    rings = _stadiums(pieces[~circle], shape.reach) if (~circle).any() else np.zeros((0, 14, 2))
    out: list[Volume] = []
    k = 0
    for i, row in enumerate(pieces.tolist()):
        if circle[i]:
            out.append(Volume(flight_id, float(lower[i]), float(upper[i]), row[T0], row[T1],
                              center=(row[AX], row[AY]), radius=shape.buffer_h))
        else:
            out.append(Volume(flight_id, float(lower[i]), float(upper[i]), row[T0], row[T1],
                              rings[k]))
            k += 1
    return out


def flight_volumes(flight_id: str, t: np.ndarray, p: np.ndarray, buffer_h: float,
                   buffer_v: float) -> list[Volume]:
    """The volumes wholly containing one trajectory (rows ``t`` (n,) s, ``p`` (n, 3) m)
    with the buffers around it (:func:`.pieces.row_pieces`)."""
    shape = IntentShape(float(buffer_h), float(buffer_v))
    return volumes_of(flight_id, row_pieces(t, p, shape), shape)


def swept_measure(t: np.ndarray, p: np.ndarray, buffer_h: float, buffer_v: float) -> float:
    """4D measure (m^3 s) of the trajectory swept by the buffers: at each instant a disc of
    radius ``buffer_h`` times the height ``(z + b_v) - max(0, z - b_v)``."""
    t = np.asarray(t, float)
    z = np.asarray(p, float).reshape(-1, 3)[:, 2]
    if len(t) < 2:
        return 0.0
    za, zb, d = z[:-1], z[1:], np.diff(t)
    # the height is piecewise linear in z with a kink at z = b_v: split the rows there
    cross = (za - buffer_v) * (zb - buffer_v) < 0
    u = np.where(cross, (buffer_v - za) / np.where(zb != za, zb - za, 1.0), 1.0)

    def part(z0: np.ndarray, z1: np.ndarray, w: np.ndarray) -> np.ndarray:
        zm = 0.5 * (z0 + z1)
        return ((zm + buffer_v) - np.maximum(0.0, zm - buffer_v)) * w

    zc = za + u * (zb - za)
    total = part(za, zc, u * d) + np.where(cross, part(zc, zb, (1.0 - u) * d), 0.0)
    return float(math.pi * buffer_h ** 2 * np.sum(np.where(d > 0, total, 0.0)))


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
    """Every accepted flight's intent: its pieces (:mod:`.pieces`) and the buffers that
    make them volumes.

    ``ids`` the flights in order, flight ``k``'s pieces ``pieces[offsets[k]:offsets[k +
    1]]``; ``georef`` the world's georeference (None: no WGS84 file); ``epoch`` what the
    seconds count from. The ``Volume4D`` objects (:attr:`flights`) are made when asked for.
    """

    ids: tuple[str, ...]
    pieces: np.ndarray = field(repr=False)
    offsets: np.ndarray = field(repr=False)
    shape: IntentShape
    tracking_allowance_m: tuple[float, float]
    separation_m: tuple[float, float]
    georef: Any = field(default=None, repr=False)
    priorities: dict[str, int] = field(default_factory=dict, repr=False)
    epoch: _dt.datetime = field(default_factory=lambda: parse_epoch(None))
    ground_m: float = 0.0

    @property
    def buffer_h_m(self) -> float:
        """The volumes' horizontal buffer (m): half the horizontal separation plus the allowance."""
        return self.shape.buffer_h

    @property
    def buffer_v_m(self) -> float:
        """The volumes' vertical buffer (m): half the vertical separation plus the allowance."""
        return self.shape.buffer_v

    def __len__(self) -> int:
        """The number of volumes."""
        return len(self.pieces)

    def _row(self, flight_id: str) -> int:
        rows = self.__dict__.get("_rows")
        if rows is None:
            rows = self.__dict__["_rows"] = {f: k for k, f in enumerate(self.ids)}
        return rows[flight_id]  # type: ignore[no-any-return]

    def pieces_of(self, flight_id: str) -> np.ndarray:
        """One flight's pieces (m, 8) (empty for a flight without an intent)."""
        try:
            k = self._row(flight_id)
        except KeyError:
            return np.zeros((0, 8))
        return self.pieces[self.offsets[k]:self.offsets[k + 1]]

    def volumes_of(self, flight_id: str) -> tuple[Volume, ...]:
        """One flight's volumes."""
        got = self.__dict__.get("_flights")
        if got is not None:
            return got.get(flight_id, ())  # type: ignore[no-any-return]
        return tuple(volumes_of(flight_id, self.pieces_of(flight_id), self.shape))

    @property
    def flights(self) -> dict[str, tuple[Volume, ...]]:
        """The volumes by flight id (flight order; made once)."""
        got = self.__dict__.get("_flights")
        if got is None:
            got = self.__dict__["_flights"] = {
                fid: tuple(volumes_of(fid, self.pieces_of(fid), self.shape)) for fid in self.ids}
        return got  # type: ignore[no-any-return]

    @property
    def volumes(self) -> tuple[Volume, ...]:
        """Every volume, flight by flight in flight order."""
        return tuple(v for vols in self.flights.values() for v in vols)

    def by_flight(self) -> dict[str, list[Volume]]:
        """The volumes by flight id, as lists (flight order)."""
        return {k: list(v) for k, v in self.flights.items()}

    def owners(self) -> np.ndarray:
        """The flight index of every piece."""
        return np.repeat(np.arange(len(self.ids)), np.diff(self.offsets))

    def conflicts(self) -> dict[str, set[tuple[str, str]]]:
        """Flight pairs whose intents intersect (the module docstring's test), by equal /
        different priority: candidate piece pairs through a space-time index, decided by
        their tracks' distance where it settles the question and by the outlines (shrunk
        by half the precision) in the band between."""
        import shapely

        from ._intent_kernels import intersection_candidates, piece_boxes
        from .separation import SpaceTimeIndex

        out: dict[str, set[tuple[str, str]]] = {"equal": set(), "different": set()}
        n = len(self.pieces)
        if n < 2 or len(self.ids) < 2:
            return out
        S = np.ascontiguousarray(self.pieces, dtype=float)
        R, bh, bv = self.shape.reach, self.shape.buffer_h, self.shape.buffer_v
        eps = precision_m()
        idx = SpaceTimeIndex(max(2.0 * R + self.shape.chunk_h, 10.0), max(2.0 * bv, 5.0),
                             30.0, 22)
        lo, hi = piece_boxes(S, R, bv)
        idx.insert(lo, hi, np.arange(n))
        owner = self.owners()
        ia, ib, sure = intersection_candidates(S, owner, idx.head, idx.nxt, idx.ent, idx.cell,
                                               idx.zcell, idx.tcell, idx.mask, R, bh, bv, eps)
        pairs = {(int(owner[i]), int(owner[j])) for i, j in zip(ia[sure].tolist(),
                                                                ib[sure].tolist(), strict=True)}
        # the band: decide by the outlines, once per flight pair not known already
        ja, jb = ia[~sure], ib[~sure]
        pend = [(int(i), int(j)) for i, j in zip(ja.tolist(), jb.tolist(), strict=True)
                if (int(owner[i]), int(owner[j])) not in pairs]
        if pend:
            need = sorted({k for pr in pend for k in pr})
            shapes: dict[int, Any] = {}
            for k in need:
                f = self.ids[int(owner[k])]
                v = volumes_of(f, S[k:k + 1], self.shape)[0]
                shapes[k] = v.shape().buffer(-0.5 * eps)
            ga = np.array([shapes[i] for i, _ in pend], dtype=object)
            gb = np.array([shapes[j] for _, j in pend], dtype=object)
            for (i, j), hit in zip(pend, shapely.intersects(ga, gb).tolist(), strict=True):
                if hit:
                    pairs.add((int(owner[i]), int(owner[j])))
        prio = self.priorities
        for fa, fb in pairs:
            a, b = sorted((self.ids[fa], self.ids[fb]))
            same = prio.get(a, 0) == prio.get(b, 0)
            out["equal" if same else "different"].add((a, b))
        return out

    def contains(self, flight_id: str, t: np.ndarray, p: np.ndarray, tol_m: float = 1e-6
                 ) -> np.ndarray:
        """Whether each point ``p[k]`` (m) at ``t[k]`` (s) lies in one of the flight's
        volumes whose span holds ``t[k]`` (bool (n,)); ``tol_m`` forgives round-off. Exact:
        by the distance to the tracks where it decides, by the outline in the band."""

        from ._intent_kernels import containment

        t = np.ascontiguousarray(t, dtype=float).reshape(-1)
        p = np.ascontiguousarray(p, dtype=float).reshape(-1, 3)
        S = np.ascontiguousarray(self.pieces_of(flight_id), dtype=float)
        got = containment(t, p, S, self.shape.buffer_h, self.shape.reach,
                          self.shape.buffer_v, float(tol_m))
        amb = np.flatnonzero(got == 2)
        inside = got == 1
        if len(amb):
            vols = volumes_of(flight_id, S, self.shape)
            inside[amb] = contains(vols, t[amb], p[amb], tol_m)
        return inside  # type: ignore[no-any-return]

    def tightness(self, flight_id: str, t: np.ndarray, p: np.ndarray) -> float:
        """The 4D measure of the flight's volumes (summed: an upper bound of their union's)
        over that of its rows ``t``, ``p`` swept by the buffers (>= 1)."""
        swept = swept_measure(t, p, self.shape.buffer_h, self.shape.buffer_v)
        total = float(self.shape.measure(self.pieces_of(flight_id)).sum())
        return total / swept if swept > 0 else math.inf

    # ------------------------------------------------------------------ files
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

    def _local_header(self) -> dict[str, Any]:
        return {**self._header(), "frame": "world (x east, y north, m; z above ground; "
                "times in s from the epoch)"}

    def _f3548_header(self) -> dict[str, Any]:
        return {**self._header(), "frame": "WGS84 (F3548 Volume4D: lat/lng, W84 altitudes "
                f"= {self.ground_m:g} m ground ellipsoid height + height above ground, "
                "RFC3339 times)", "ground_ellipsoid_height_m": self.ground_m}

    def _entries(self, wgs84: bool) -> Iterable[dict[str, Any]]:
        for fid in self.ids:
            vols = volumes_of(fid, self.pieces_of(fid), self.shape)
            yield {"flight_id": fid, "priority": self.priorities.get(fid, 0),
                   "state": "Accepted", "volumes": _volume_dicts(
                       vols, self.georef if wgs84 else None, self.epoch, self.ground_m)}

    def to_local_json(self) -> dict[str, Any]:
        """``intents_local.json``: the world frame, heights above ground, seconds."""
        return {**self._local_header(), "intents": list(self._entries(False))}

    def to_json(self) -> dict[str, Any]:
        """``intents.json``: F3548 ``Volume4D`` in WGS84 for a georeferenced world, else the
        world-frame volumes."""
        if self.georef is None:
            return self.to_local_json()
        return {**self._f3548_header(), "intents": list(self._entries(True))}

    def write(self, out_dir: str | Path) -> tuple[Path, Path]:
        """``intents.json`` and ``intents_local.json`` into ``out_dir`` (created), written
        flight by flight."""
        from ..io.outputs import atomic_open, check_output_dir

        d = check_output_dir(out_dir, "intents folder")
        a = d / "intents.json"
        b = d / "intents_local.json"
        for path, wgs84, what in ((a, self.georef is not None, "intents JSON"),
                                  (b, False, "intents JSON (world frame)")):
            head = self._f3548_header() if wgs84 else self._local_header()
            with atomic_open(path, what) as fh:
                fh.write(json.dumps(head, allow_nan=False)[:-1] + ', "intents": [')
                for k, entry in enumerate(self._entries(wgs84)):
                    fh.write(("" if k == 0 else ", ") + json.dumps(entry, allow_nan=False))
                fh.write("]}")
        return a, b


def _volume_dicts(vols: Sequence[Volume], georef: Any, epoch: _dt.datetime,
                  ground_m: float) -> list[dict[str, Any]]:
    """The volumes as JSON objects: world-frame ``Volume4D`` shapes (``georef`` None) or
    F3548 ``Volume4D`` (WGS84, W84 altitudes, RFC3339; what :meth:`Volume.to_f3548` gives,
    made in bulk)."""
    if georef is None:
        return [v.to_local() for v in vols]
    pts = [np.asarray([v.center]) if v.center is not None else np.asarray(v.polygon)
           for v in vols]
    allp = np.concatenate(pts) if pts else np.zeros((0, 2))
    lon, lat = georef.to_wgs84(allp[:, 0], allp[:, 1])
    lon, lat = np.asarray(lon).tolist(), np.asarray(lat).tolist()
    out: list[dict[str, Any]] = []
    k = 0
    for v, pp in zip(vols, pts, strict=True):
        m = len(pp)
        if v.center is not None:
            v3: dict[str, Any] = {"outline_circle": {
                "center": {"lat": lat[k], "lng": lon[k]},
                "radius": {"value": float(v.radius), "units": "M"}}}
        else:
            v3 = {"outline_polygon": {"vertices": [{"lat": lat[k + i], "lng": lon[k + i]}
                                                   for i in range(m)]}}
        k += m
        v3["altitude_lower"] = {"value": float(ground_m + v.altitude_lower),
                                "reference": "W84", "units": "M"}
        v3["altitude_upper"] = {"value": float(ground_m + v.altitude_upper),
                                "reference": "W84", "units": "M"}
        out.append({"volume": v3,
                    "time_start": {"value": rfc3339(epoch, v.time_start), "format": "RFC3339"},
                    "time_end": {"value": rfc3339(epoch, v.time_end), "format": "RFC3339"}})
    return out


def buffers(result: Any) -> tuple[float, float]:
    """The intent buffers ``(H / 2 + e_h, V / 2 + e_v)`` (m) of a traffic result."""
    eh, ev = result.tracking_allowance_m
    return result.h_m / 2.0 + eh, result.v_m / 2.0 + ev


def build_intents(result: Any, epoch: Any = None, georef: Any = None) -> IntentSet:
    """The intents of a :class:`~.core.TrafficResult`'s accepted flights: the pieces each
    outcome carries, or those of its rows (and pad dwell) where it has none."""
    shape = IntentShape(*buffers(result))
    ids: list[str] = []
    parts: list[np.ndarray] = []
    prio: dict[str, int] = {}
    for f in result.accepted:
        fid = f.request.flight_id
        P = getattr(f, "pieces", None)
        if P is None:
            P = row_pieces(*intent_rows(f, result), shape)
        ids.append(fid)
        parts.append(np.asarray(P, dtype=float).reshape(-1, 8))
        prio[fid] = int(f.request.priority)
    offsets = np.concatenate([[0], np.cumsum([len(P) for P in parts])]).astype(np.int64)
    pieces = np.concatenate(parts) if parts else np.zeros((0, 8))
    eh, ev = result.tracking_allowance_m
    geo = georef if georef is not None else getattr(result.world, "georef", None)
    return IntentSet(tuple(ids), pieces, offsets, shape, (float(eh), float(ev)),
                     (result.h_m, result.v_m), geo, prio, parse_epoch(epoch))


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
