"""The constraint model: time-bounded airspace restrictions (UAS zones, constraint references).

A :class:`Constraint` has an ``id``, a ``name``, a :class:`Restriction`, the time it is
published (``published_s``: when it becomes known), its :class:`ConstraintVolume` s and a
:class:`Schedule`. A volume is an outline (a polygon, holes allowed, or a circle) extruded
between a lower and an upper :class:`Limit` (metres in their reference: ``AGL``, ``AMSL`` or
``WGS84``), optionally bounded in time (``time_start``/``time_end``, s from the epoch). The
outline is kept as given (:attr:`ConstraintVolume.outline`: world ``x``/``y`` or WGS84
``lon``/``lat``); once the set is placed in a world (:meth:`ConstraintSet.place`) each volume
also has its world-frame outline (:attr:`ConstraintVolume.shape`) and its limits as heights
above the ground (``lower_m``, ``upper_m``), which is what every query uses.

A volume is *active* at ``t`` when the constraint's schedule is and ``t`` lies in the volume's
own time window; intervals are half-open ``[start, end)``. A point is *inside* a volume when it
lies in the closed prism or cylinder. The queries are exact: a segment's parameter spans inside
a volume come from its crossings with the outline's edges (or the circle's quadratic) and the
limits, not from samples (:mod:`.spacetime` times them).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from enum import StrEnum
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from ...errors import InputError
from .timeutil import DAY_S, Interval, clip, covers, holds, parse_epoch, union

if TYPE_CHECKING:  # pragma: no cover
    from shapely.geometry.base import BaseGeometry

    from ..georef import Georef
    from ..world import World

#: Vertical references of a limit: above the ground, above mean sea level, above the WGS84
#: ellipsoid.
REFERENCES = ("AGL", "AMSL", "WGS84")
#: Round-off (m) below which a point on a volume's boundary counts as on it.
TOL_M = 1e-9
#: Vertices per quarter circle of a grown polygon's rounded corners.
QUAD_SEGS = 8
#: The circumscribed polygon's growth over the exact offset distance.
GROW = 1.0 / math.cos(math.pi / (4 * QUAD_SEGS))


class Restriction(StrEnum):
    """What a constraint forbids: entry (``prohibited``), entry without an authorisation
    (``authorisation``), entry outside its conditions (``conditional``, advisory here), or
    nothing (``none``, information)."""

    PROHIBITED = "prohibited"
    AUTHORISATION = "authorisation"
    CONDITIONAL = "conditional"
    NONE = "none"


@dataclass(frozen=True)
class Ground:
    """The ground's elevation under the world (m): above mean sea level and above the WGS84
    ellipsoid; ``known`` False when the world does not say (then both are 0)."""

    amsl_m: float = 0.0
    ellipsoid_m: float = 0.0
    known: bool = False

    @staticmethod
    def of_world(world: World | None) -> Ground:
        """The world's ground elevation from its ``meta`` (``ground_amsl_m``,
        ``ground_ellipsoid_m``), else unknown (0 m)."""
        meta = getattr(world, "meta", None) or {}
        amsl, ell = meta.get("ground_amsl_m"), meta.get("ground_ellipsoid_m")
        if amsl is None and ell is None:
            return Ground()
        a = float(amsl) if amsl is not None else 0.0  # type: ignore[arg-type]
        e = float(ell) if ell is not None else a  # type: ignore[arg-type]
        if not (math.isfinite(a) and math.isfinite(e)):
            return Ground()
        return Ground(a, e, True)


@dataclass(frozen=True)
class Limit:
    """A vertical limit: ``value_m`` metres (feet already converted; ``inf`` for an upper
    limit without one) above its ``reference`` (``AGL``, ``AMSL`` or ``WGS84``)."""

    value_m: float
    reference: str = "AGL"

    def __post_init__(self) -> None:
        if self.reference not in REFERENCES:
            raise InputError(f"vertical reference {self.reference!r}: expected one of "
                             f"{', '.join(REFERENCES)}")

    def height_m(self, ground: Ground) -> float:
        """The limit as a height above the ground (m)."""
        if self.reference == "AMSL":
            return self.value_m - ground.amsl_m
        if self.reference == "WGS84":
            return self.value_m - ground.ellipsoid_m
        return self.value_m


Ring = tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class Outline:
    """A horizontal outline in ``frame`` (``world``: x, y in metres; ``wgs84``: lon, lat in
    degrees): a ``polygon`` (exterior ring without its closing repeat, ``holes`` likewise) or
    a circle (``center``, ``radius_m`` in metres)."""

    frame: str
    polygon: Ring = ()
    holes: tuple[Ring, ...] = ()
    center: tuple[float, float] | None = None
    radius_m: float = 0.0

    @property
    def is_circle(self) -> bool:
        """Whether the outline is a circle (else a polygon)."""
        return self.center is not None

    def to_json(self) -> dict[str, Any]:
        """``{"circle": {"lon", "lat", "radius_m"}}`` or ``{"polygon": [[lon, lat], ...]}``
        (``x``/``y`` in the world frame; ``holes`` when there are any)."""
        kx, ky = ("x", "y") if self.frame == "world" else ("lon", "lat")
        if self.center is not None:
            return {"circle": {kx: self.center[0], ky: self.center[1],
                               "radius_m": self.radius_m}}
        out: dict[str, Any] = {"polygon": [list(p) for p in self.polygon]}
        if self.holes:
            out["holes"] = [[list(p) for p in ring] for ring in self.holes]
        return out

    def projected(self, georef: Georef) -> Outline:
        """This WGS84 outline in the world frame of ``georef`` (a circle stays a circle: the
        local frame's scale is 1 to within 1e-6 over a city)."""
        if self.frame == "world":
            return self
        if self.center is not None:
            x, y = georef.to_local([self.center[0]], [self.center[1]])
            return Outline("world", center=(float(x[0]), float(y[0])), radius_m=self.radius_m)

        def ring(r: Ring) -> Ring:
            a = np.asarray(r, float)
            x, y = georef.to_local(a[:, 0], a[:, 1])
            return tuple((float(u), float(v)) for u, v in zip(x, y, strict=True))

        return Outline("world", ring(self.polygon), tuple(ring(h) for h in self.holes))


@dataclass(frozen=True, eq=False)
class ConstraintVolume:
    """One volume of a constraint (see the module docstring). ``shape``, ``lower_m`` and
    ``upper_m`` are set when its set is placed in a world."""

    outline: Outline
    lower: Limit
    upper: Limit
    time_start: float | None = None
    time_end: float | None = None
    shape: Outline | None = None
    lower_m: float = math.nan
    upper_m: float = math.nan

    # ------------------------------------------------------------------ placement
    @property
    def placed(self) -> bool:
        """Whether the volume has its world-frame shape."""
        return self.shape is not None

    def _need_shape(self) -> Outline:
        if self.shape is None:
            raise InputError("a constraint volume in WGS84 must be placed in a georeferenced "
                             "world before it can be queried")
        return self.shape

    def placed_in(self, georef: Georef | None, ground: Ground) -> ConstraintVolume:
        """This volume with its world-frame outline and heights above the ground."""
        if self.outline.frame == "world":
            shape = self.outline
        else:
            if georef is None:
                raise InputError("WGS84 outlines need a georeferenced world")
            shape = self.outline.projected(georef)
        return replace(self, shape=shape, lower_m=self.lower.height_m(ground),
                       upper_m=self.upper.height_m(ground))

    def window(self, t0: float, t1: float) -> tuple[float, float]:
        """``[t0, t1)`` clipped to the volume's own time window."""
        lo = t0 if self.time_start is None else max(t0, self.time_start)
        hi = t1 if self.time_end is None else min(t1, self.time_end)
        return lo, hi

    # ------------------------------------------------------------------ geometry
    @cached_property
    def geometry(self) -> BaseGeometry:
        """The world-frame footprint as a shapely geometry (a circle as a 64-gon inscribed in
        it: for drawing and indexing; the exact queries use the circle itself)."""
        from shapely.geometry import Point, Polygon

        s = self._need_shape()
        if s.center is not None:
            return Point(s.center).buffer(s.radius_m, quad_segs=16)
        return Polygon(s.polygon, list(s.holes))

    @cached_property
    def bounds_xy(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` (m) of the world-frame footprint, exact."""
        s = self._need_shape()
        if s.center is not None:
            cx, cy = s.center
            r = s.radius_m
            return (cx - r, cy - r, cx + r, cy + r)
        a = np.asarray(s.polygon, float)
        return (float(a[:, 0].min()), float(a[:, 1].min()), float(a[:, 0].max()),
                float(a[:, 1].max()))

    @cached_property
    def _edges(self) -> tuple[np.ndarray, np.ndarray]:
        """Every edge of the polygon's rings: start points (m, 2) and vectors (m, 2)."""
        s = self._need_shape()
        p, q = [], []
        for ring in (s.polygon, *s.holes):
            a = np.asarray(ring, float)
            p.append(a)
            q.append(np.roll(a, -1, axis=0))
        P = np.concatenate(p)
        return P, np.concatenate(q) - P

    def contains(self, points: np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
        """For each point (N, 3) m: inside the closed volume."""
        P = np.asarray(points, float).reshape(-1, 3)
        s = self._need_shape()
        inz = (P[:, 2] >= self.lower_m - TOL_M) & (P[:, 2] <= self.upper_m + TOL_M)
        if s.center is not None:
            d2 = (P[:, 0] - s.center[0]) ** 2 + (P[:, 1] - s.center[1]) ** 2
            return inz & (d2 <= (s.radius_m + TOL_M) ** 2)  # type: ignore[no-any-return]
        out = np.zeros(len(P), bool)
        if inz.any():
            out[inz] = self._covers_xy(P[inz, :2])
        return out

    def _covers_xy(self, xy: np.ndarray) -> np.ndarray:
        import shapely

        geom = self.geometry
        shapely.prepare(geom)
        return np.asarray(shapely.dwithin(geom, shapely.points(xy), TOL_M), bool)

    def spans(self, a: Sequence[float], b: Sequence[float]) -> list[Interval]:
        """The parameter spans ``[u0, u1]`` (closed, in ``[0, 1]``; ``u0 == u1`` for a
        touch) of the segment ``a + u (b - a)`` (m) that lie inside the volume, sorted."""
        A = np.asarray(a, float)
        B = np.asarray(b, float)
        u0, u1 = self._z_span(float(A[2]), float(B[2]))
        if u0 > u1:
            return []
        s = self._need_shape()
        a2, d = A[:2], B[:2] - A[:2]
        if float(d @ d) < 1e-18:  # vertical: the column's point decides
            return [(u0, u1)] if bool(self.contains([[A[0], A[1], self._mid_z(A, B, u0, u1)]])[0]) \
                else []
        if s.center is not None:
            h = _circle_span(a2, d, np.asarray(s.center), s.radius_m)
            spans = [h] if h is not None else []
        else:
            spans = self._polygon_spans(a2, d)
        out = []
        for h0, h1 in spans:
            lo, hi = max(h0, u0), min(h1, u1)
            if lo <= hi:
                out.append((lo, hi))
        return out

    def _mid_z(self, A: np.ndarray, B: np.ndarray, u0: float, u1: float) -> float:
        z = A[2] + 0.5 * (u0 + u1) * (B[2] - A[2])
        return float(min(max(z, self.lower_m), self.upper_m))

    def _z_span(self, za: float, zb: float) -> tuple[float, float]:
        lo, hi = self.lower_m - TOL_M, self.upper_m + TOL_M
        dz = zb - za
        if abs(dz) < 1e-15:
            return (0.0, 1.0) if lo <= za <= hi else (1.0, 0.0)
        ua, ub = (lo - za) / dz, (hi - za) / dz
        if ua > ub:
            ua, ub = ub, ua
        return max(ua, 0.0), min(ub, 1.0)

    def _polygon_spans(self, a2: np.ndarray, d: np.ndarray) -> list[Interval]:
        """Exact spans of the 2D segment ``a2 + u d`` inside the closed polygon: its crossings
        with every edge split it, and each piece's midpoint (and each crossing) is tested."""
        P, E = self._edges
        w = P - a2
        den = d[0] * E[:, 1] - d[1] * E[:, 0]
        cuts = [0.0, 1.0]
        ok = np.abs(den) > 1e-12 * max(1.0, float(np.abs(d).max())) * np.maximum(
            1.0, np.abs(E).max(axis=1))
        u = (w[ok, 0] * E[ok, 1] - w[ok, 1] * E[ok, 0]) / den[ok]
        v = (w[ok, 0] * d[1] - w[ok, 1] * d[0]) / den[ok]
        hit = (u >= -1e-12) & (u <= 1 + 1e-12) & (v >= -1e-12) & (v <= 1 + 1e-12)
        cuts += np.clip(u[hit], 0.0, 1.0).tolist()
        # parallel edges lying on the segment's line: their ends are cuts too
        par = ~ok
        if par.any():
            L2 = float(d @ d)
            for p, e in zip(P[par], E[par], strict=True):
                for q in (p, p + e):
                    t = float((q - a2) @ d) / L2
                    off = a2 + t * d - q
                    if -1e-12 <= t <= 1 + 1e-12 and float(off @ off) < 1e-18:
                        cuts.append(min(max(t, 0.0), 1.0))
        c = np.unique(np.asarray(cuts))
        mids = 0.5 * (c[:-1] + c[1:])
        pts = np.concatenate([a2 + c[:, None] * d, a2 + mids[:, None] * d])
        inside = self._covers_xy(pts)
        at, mid = inside[: len(c)], inside[len(c):]
        out: list[list[float]] = []
        for i, ci in enumerate(c):
            if i > 0 and mid[i - 1]:
                if out and out[-1][1] >= c[i - 1]:
                    out[-1][1] = float(ci)
                else:
                    out.append([float(c[i - 1]), float(ci)])
            elif at[i] and not (out and out[-1][1] >= ci):
                out.append([float(ci), float(ci)])
        return [(x, y) for x, y in out]

    def grown(self, d: float) -> ConstraintVolume:
        """The placed volume grown by ``d`` (m) in every direction (a superset of the points
        within ``d``: a circle's radius grows by ``d``, a polygon by its circumscribed
        rounded offset, the limits by ``d``)."""
        s = self._need_shape()
        if d <= 0:
            return self
        if s.center is not None:
            shape = Outline("world", center=s.center, radius_m=s.radius_m + d)
        else:
            g = self.geometry.buffer(d * GROW, quad_segs=QUAD_SEGS)
            polys = list(getattr(g, "geoms", [g]))
            big = max(polys, key=lambda p: p.area)
            shape = Outline("world", tuple(big.exterior.coords)[:-1],
                            tuple(tuple(h.coords)[:-1] for h in big.interiors))
        return replace(self, shape=shape, lower_m=self.lower_m - d, upper_m=self.upper_m + d)

    def to_json(self) -> dict[str, Any]:
        """The ``utm constraints info`` object of the volume."""
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        out: dict[str, Any] = {
            "lower_m": num(self.lower.value_m), "upper_m": num(self.upper.value_m),
            "lower_reference": self.lower.reference, "upper_reference": self.upper.reference,
            **self.outline.to_json()}
        if self.placed:
            out["lower_agl_m"] = num(self.lower_m)
            out["upper_agl_m"] = num(self.upper_m)
        out["time_start_s"] = self.time_start
        out["time_end_s"] = self.time_end
        return out


def _circle_span(a2: np.ndarray, d: np.ndarray, c: np.ndarray, r: float
                 ) -> Interval | None:
    """The parameter span of ``a2 + u d`` inside the closed disc (c, r), clipped to [0, 1]."""
    w = a2 - c
    A = float(d @ d)
    B = 2.0 * float(d @ w)
    C = float(w @ w) - (r + TOL_M) ** 2
    disc = B * B - 4 * A * C
    if disc < 0:
        return None
    sq = math.sqrt(disc)
    # the stable form of the two roots
    q = -0.5 * (B + math.copysign(sq, B))
    r1, r2 = (q / A, C / q) if q != 0 else (0.0, 0.0)
    lo, hi = min(r1, r2), max(r1, r2)
    lo, hi = max(lo, 0.0), min(hi, 1.0)
    return (lo, hi) if lo <= hi else None


# =============================================================================== schedules
@dataclass(frozen=True)
class WeeklyPeriod:
    """Active on ``days`` (0 Monday .. 6 Sunday) from ``start_s`` to ``end_s`` seconds after
    local midnight in ``zone`` (``Z``, an offset ``+HH:MM``, or an IANA zone name); an end
    at or before the start runs into the next day (equal: the whole day)."""

    days: frozenset[int]
    start_s: float
    end_s: float
    zone: str = "Z"
    epoch: _dt.datetime = field(default_factory=lambda: parse_epoch(None), compare=False)

    @property
    def duration_s(self) -> float:
        """Length of one occurrence (s); a period across midnight wraps."""
        d = self.end_s - self.start_s
        return d if d > 0 else d + DAY_S

    def tzinfo(self) -> _dt.tzinfo:
        """The period's time zone."""
        return zone_info(self.zone)

    def intervals(self, t0: float, t1: float) -> list[Interval]:
        """The period's active intervals meeting ``[t0, t1)`` (s from the epoch)."""
        if t1 <= t0 or not self.days:
            return []
        tz = self.tzinfo()
        first = (self.epoch + _dt.timedelta(seconds=t0 - 2 * DAY_S)).astimezone(tz).date()
        last = (self.epoch + _dt.timedelta(seconds=t1 + DAY_S)).astimezone(tz).date()
        out: list[Interval] = []
        day = first
        while day <= last:
            if day.weekday() in self.days:
                midnight = _dt.datetime.combine(day, _dt.time(0), tzinfo=tz)
                a = (midnight + _dt.timedelta(seconds=self.start_s) - self.epoch).total_seconds()
                out.append((a, a + self.duration_s))
            day += _dt.timedelta(days=1)
        return clip(union(out), t0, t1)

    def describe(self) -> str:
        """The period as ED-269 writes it: days and times of day."""
        names = ("MON", "TUE", "WED", "THU", "FRI", "SAT", "SUN")
        days = "ANY" if len(self.days) == 7 else ",".join(names[d] for d in sorted(self.days))

        def hm(s: float) -> str:
            s = s % DAY_S
            return f"{int(s // 3600):02d}:{int(s % 3600 // 60):02d}"

        return f"{days} {hm(self.start_s)}-{hm(self.end_s)} {self.zone}"


def zone_info(zone: str) -> _dt.tzinfo:
    """A time zone from ``Z``, ``+HH:MM`` / ``+HHMM``, or an IANA name.

    Raises
    ------
    InputError
        For anything else.
    """
    import re

    z = zone.strip()
    if z in ("Z", "z", "UTC"):
        return _dt.UTC
    m = re.fullmatch(r"([+-])(\d{2}):?(\d{2})", z)
    if m:
        sign = 1 if m.group(1) == "+" else -1
        off = _dt.timedelta(hours=int(m.group(2)), minutes=int(m.group(3)))
        if off > _dt.timedelta(hours=14):
            raise InputError(f"time zone {zone!r}: offset beyond +-14:00")
        return _dt.timezone(sign * off)
    try:
        from zoneinfo import ZoneInfo

        return ZoneInfo(z)
    except Exception:
        raise InputError(f"time zone {zone!r}: expected Z, an offset like +02:00 or an IANA "
                         "name like Europe/Helsinki") from None


@dataclass(frozen=True)
class Window:
    """One applicability period: from ``start_s`` to ``end_s`` (s from the epoch; None:
    unbounded), during its ``weekly`` periods (none: all the time in between)."""

    start_s: float | None = None
    end_s: float | None = None
    weekly: tuple[WeeklyPeriod, ...] = ()

    def intervals(self, t0: float, t1: float) -> list[Interval]:
        """The half-open intervals (s) of ``[t0, t1)`` in which the window holds, sorted and
        disjoint."""
        lo = t0 if self.start_s is None else max(t0, self.start_s)
        hi = t1 if self.end_s is None else min(t1, self.end_s)
        if hi <= lo:
            return []
        if not self.weekly:
            return [(lo, hi)]
        return clip(union(iv for p in self.weekly for iv in p.intervals(lo, hi)), lo, hi)

    def describe(self) -> str:
        """The window in words: its interval (s) and weekly periods, or ``always``."""
        parts = []
        if self.start_s is not None or self.end_s is not None:
            a = "..." if self.start_s is None else f"{self.start_s:g}"
            b = "..." if self.end_s is None else f"{self.end_s:g}"
            parts.append(f"[{a}, {b}) s")
        parts += [p.describe() for p in self.weekly]
        return " ".join(parts) or "always"


@dataclass(frozen=True)
class Schedule:
    """When a constraint applies: the union of its ``windows``; none: permanent."""

    windows: tuple[Window, ...] = ()

    @property
    def permanent(self) -> bool:
        """Whether the schedule has no windows (always active)."""
        return not self.windows

    def intervals(self, t0: float, t1: float) -> list[Interval]:
        """Sorted, disjoint active intervals within ``[t0, t1)`` (s from the epoch)."""
        if t1 <= t0:
            return []
        if self.permanent:
            return [(t0, t1)]
        return union(iv for w in self.windows for iv in w.intervals(t0, t1))

    def active(self, t: float) -> bool:
        """Whether the schedule holds at ``t`` (s from the epoch)."""
        return holds(self.intervals(t - 1.0, t + 1.0), t)

    def describe(self) -> str:
        """The schedule in words: ``permanent`` or its windows."""
        return "permanent" if self.permanent else "; ".join(w.describe() for w in self.windows)


# ============================================================================= constraints
@dataclass(frozen=True, eq=False)
class Constraint:
    """One constraint (see the module docstring); ``feature`` says where its file holds it."""

    id: str
    restriction: Restriction
    volumes: tuple[ConstraintVolume, ...]
    name: str = ""
    published_s: float = 0.0
    schedule: Schedule = field(default_factory=Schedule)
    feature: str = ""

    def volume_intervals(self, k: int, t0: float, t1: float) -> list[Interval]:
        """When volume ``k`` is active within ``[t0, t1)``: the schedule within the volume's
        own window."""
        lo, hi = self.volumes[k].window(t0, t1)
        return self.schedule.intervals(lo, hi) if hi > lo else []

    def active_intervals(self, t0: float, t1: float) -> list[Interval]:
        """When any of its volumes is active within ``[t0, t1)``."""
        return union(iv for k in range(len(self.volumes))
                     for iv in self.volume_intervals(k, t0, t1))

    def active(self, t: float) -> bool:
        """Whether a volume is active at ``t`` (s from the epoch)."""
        return holds(self.active_intervals(t - 1.0, t + 1.0), t)

    def restricts(self, authorised: Iterable[str] = ()) -> bool:
        """Whether a route must stay out of it: prohibited, or requiring an authorisation the
        operator does not hold."""
        if self.restriction is Restriction.PROHIBITED:
            return True
        return self.restriction is Restriction.AUTHORISATION and self.id not in set(authorised)

    @property
    def placed(self) -> bool:
        """Whether every volume has its world-frame shape (:meth:`ConstraintSet.place`)."""
        return all(v.placed for v in self.volumes)


VolumeRef = tuple[int, int]


@dataclass(frozen=True, eq=False)
class ConstraintSet:
    """The constraints of one file (or a selection of them), with its epoch.

    ``warnings`` are what :func:`~.readers.read_constraints` and :meth:`place` noticed (a
    constraint outside the world, AMSL limits over an unknown ground), ``skipped`` the bad
    features a lenient read left out, ``outside`` the ids of constraints that lie outside
    the world they were placed in.
    """

    constraints: tuple[Constraint, ...] = ()
    epoch: _dt.datetime = field(default_factory=lambda: parse_epoch(None))
    source: str = ""
    format: str = ""
    warnings: tuple[str, ...] = ()
    skipped: tuple[str, ...] = ()
    ground: Ground = field(default_factory=Ground)
    outside: frozenset[str] = frozenset()
    world: str | None = None

    def __len__(self) -> int:
        return len(self.constraints)

    def __iter__(self) -> Iterator[Constraint]:
        return iter(self.constraints)

    def __getitem__(self, cid: str) -> Constraint:
        for c in self.constraints:
            if c.id == cid:
                return c
        raise KeyError(cid)

    @property
    def ids(self) -> tuple[str, ...]:
        """The constraints' ids, in file order."""
        return tuple(c.id for c in self.constraints)

    @property
    def placed(self) -> bool:
        """Whether every constraint is placed in a world."""
        return all(c.placed for c in self.constraints)

    # ------------------------------------------------------------------ selections
    def where(self, keep: Callable[[Constraint], bool]) -> ConstraintSet:
        """The constraints for which ``keep`` is true (same epoch, source and notes)."""
        return replace(self, constraints=tuple(c for c in self.constraints if keep(c)))

    def at(self, t: float) -> ConstraintSet:
        """The constraints active at ``t`` (s from the epoch)."""
        return self.where(lambda c: c.active(t))

    def known_at(self, t: float) -> ConstraintSet:
        """The constraints published at or before ``t``: what a planner knows then."""
        return self.where(lambda c: c.published_s <= t)

    def restricting(self, authorised: Iterable[str] = ()) -> ConstraintSet:
        """The constraints a route must stay out of (:meth:`Constraint.restricts`)."""
        auth = frozenset(authorised)
        return self.where(lambda c: c.restricts(auth))

    def of_kind(self, *kinds: Restriction | str) -> ConstraintSet:
        """The constraints whose restriction is one of ``kinds``."""
        ks = {Restriction(k) for k in kinds}
        return self.where(lambda c: c.restriction in ks)

    def volume_refs(self) -> list[VolumeRef]:
        """``(constraint index, volume index)`` of every volume."""
        return [(i, k) for i, c in enumerate(self.constraints) for k in range(len(c.volumes))]

    def volume(self, ref: VolumeRef) -> ConstraintVolume:
        """The volume a ``(constraint index, volume index)`` reference names."""
        return self.constraints[ref[0]].volumes[ref[1]]

    def intervals(self, ref: VolumeRef, t0: float, t1: float) -> list[Interval]:
        """When the volume ``ref`` is active within ``[t0, t1)``."""
        return self.constraints[ref[0]].volume_intervals(ref[1], t0, t1)

    def active_during(self, t0: float, t1: float) -> list[VolumeRef]:
        """The volumes active at some time of ``[t0, t1)``."""
        return [r for r in self.volume_refs() if self.intervals(r, t0, t1)]

    def active_throughout(self, t0: float, t1: float) -> list[VolumeRef]:
        """The volumes active at every time of ``[t0, t1)``."""
        return [r for r in self.volume_refs() if covers(self.intervals(r, t0, t1), t0, t1)]

    # ------------------------------------------------------------------ placement
    def place(self, world: World | None) -> ConstraintSet:
        """The set placed in ``world``'s frame: world-frame outlines (WGS84 ones projected
        through its georeference), limits as heights above its ground (AMSL and WGS84 limits
        over the world's known ground elevation, else 0 m: a warning says so), and every
        constraint that lies outside the world reported (kept, not dropped).

        Raises
        ------
        InputError
            For WGS84 outlines and a world without a georeference.
        """
        ground = Ground.of_world(world)
        georef = getattr(world, "georef", None)
        if georef is None and any(v.outline.frame == "wgs84"
                                  for c in self.constraints for v in c.volumes):
            what = f"--world {world.source}" if world is not None and world.source else \
                "no world"
            raise InputError(f"{self.source or 'constraints'}: WGS84 outlines (lon, lat) need "
                             f"a georeferenced world (geodata, or an SDF world with spherical "
                             f"coordinates); {what} has no georeference")
        cons = tuple(replace(c, volumes=tuple(v.placed_in(georef, ground) for v in c.volumes))
                     for c in self.constraints)
        warnings = [w for w in self.warnings if not w.startswith("ground elevation")]
        refs = {v.lower.reference for c in cons for v in c.volumes} | \
            {v.upper.reference for c in cons for v in c.volumes}
        if not ground.known and refs & {"AMSL", "WGS84"}:
            warnings.append("ground elevation unknown: AMSL and WGS84 limits are taken as "
                            "heights above a ground at 0 m")
        outside: set[str] = set()
        name = None
        if world is not None:
            name = world.source or "the world"
            xmin, ymin, _, xmax, ymax, zmax = world.bounds
            for c in cons:
                if all(_outside(v, xmin, ymin, xmax, ymax, zmax) for v in c.volumes):
                    outside.add(c.id)
                    warnings.append(f"constraint {c.id!r} lies outside the world (x [{xmin:g}"
                                    f", {xmax:g}], y [{ymin:g}, {ymax:g}], z [0, {zmax:g}] m)")
        return replace(self, constraints=cons, warnings=tuple(warnings), ground=ground,
                       outside=frozenset(outside), world=name)

    def grown(self, d: float) -> ConstraintSet:
        """The placed set with every volume grown by ``d`` (m)."""
        return replace(self, constraints=tuple(
            replace(c, volumes=tuple(v.grown(d) for v in c.volumes)) for c in self.constraints))

    # ------------------------------------------------------------------ index
    @cached_property
    def _tree(self) -> tuple[Any, list[VolumeRef]]:
        import shapely
        from shapely import STRtree

        refs = self.volume_refs()
        boxes = [shapely.box(*self.volume(r).bounds_xy) for r in refs]
        return STRtree(boxes), refs

    def near(self, xmin: float, ymin: float, xmax: float, ymax: float) -> list[VolumeRef]:
        """The placed volumes whose footprint's bounding box meets the box (m)."""
        import shapely

        if not self.constraints:
            return []
        tree, refs = self._tree
        idx = tree.query(shapely.box(xmin, ymin, xmax, ymax))
        return [refs[int(i)] for i in sorted(idx.tolist())]

    def near_pieces(self, a: np.ndarray, b: np.ndarray) -> list[tuple[int, VolumeRef]]:
        """``(segment index, volume)`` for every segment ``a[i] -> b[i]`` ((n, 3) m) and
        placed volume whose bounding boxes meet, by segment then volume (one bulk query)."""
        import shapely

        if not self.constraints or not len(a):
            return []
        tree, refs = self._tree
        A, B = np.asarray(a, float), np.asarray(b, float)
        lo, hi = np.minimum(A[:, :2], B[:, :2]), np.maximum(A[:, :2], B[:, :2])
        boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
        seg, vol = tree.query(boxes)
        order = np.lexsort((vol, seg))
        return [(int(seg[k]), refs[int(vol[k])]) for k in order]

    def containing(self, point: Sequence[float]) -> list[VolumeRef]:
        """The placed volumes that contain ``point`` (m)."""
        x, y = float(point[0]), float(point[1])
        return [r for r in self.near(x, y, x, y)
                if bool(self.volume(r).contains([point])[0])]

    @cached_property
    def digest(self) -> str:
        """A hash of the placed volumes (outlines, heights, windows): what a world derived
        from them depends on."""
        h = hashlib.sha256()
        for c in self.constraints:
            h.update(c.id.encode())
            for v in c.volumes:
                h.update(repr((v.shape, v.lower_m, v.upper_m, v.time_start,
                               v.time_end)).encode())
        return h.hexdigest()[:16]

    # ------------------------------------------------------------------ reporting
    def info(self, at: float | None = None) -> dict[str, Any]:
        """The ``utm constraints info --json`` object (``active`` at ``at``, null without)."""
        from .timeutil import rfc3339

        out: dict[str, Any] = {"constraints": []}
        for c in self.constraints:
            entry: dict[str, Any] = {
                "id": c.id, "name": c.name, "restriction": c.restriction.value,
                "active": None if at is None else c.active(at),
                "published_s": c.published_s, "schedule": c.schedule.describe(),
                "volumes": [v.to_json() for v in c.volumes]}
            if self.world is not None:
                entry["outside_world"] = c.id in self.outside
            out["constraints"].append(entry)
        out.update({"file": self.source, "format": self.format,
                    "epoch": rfc3339(self.epoch, 0.0), "at_s": at, "world": self.world,
                    "ground": {"amsl_m": self.ground.amsl_m,
                               "ellipsoid_m": self.ground.ellipsoid_m,
                               "known": self.ground.known},
                    "warnings": list(self.warnings), "skipped": list(self.skipped)})
        return out


def _outside(v: ConstraintVolume, xmin: float, ymin: float, xmax: float, ymax: float,
             zmax: float) -> bool:
    x0, y0, x1, y1 = v.bounds_xy
    if x1 < xmin or x0 > xmax or y1 < ymin or y0 > ymax:
        return True
    if v.lower_m >= zmax or v.upper_m <= 0:
        return True
    import shapely

    return not bool(v.geometry.intersects(shapely.box(xmin, ymin, xmax, ymax)))
