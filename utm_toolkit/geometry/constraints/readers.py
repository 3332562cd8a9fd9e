"""Readers of constraint files: EUROCAE ED-269 UAS zones, ASTM F3548 constraint details,
GeoJSON with time properties, and the world-frame ``utm-constraints/1`` file.

Every file goes through the input layer (:mod:`utm_toolkit.io`): a regular file within the
``constraints file`` cap, UTF-8, bounded JSON; every number is checked before it is used. The
format is told by the document: ``"format": "utm-constraints/1"``; a GeoJSON
``FeatureCollection``; ED-269 (``features`` of UAS zones, checked against
``uas_standards.eurocae_ed269``'s types); F3548 (``volumes`` of ``Volume4D``, a ``Constraint``
with ``reference`` and ``details``, or a list of them, checked against
``uas_standards.astm.f3548.v21.api``).

A bad feature (an unknown unit, a schedule time that is not a time, a polygon with fewer than
3 or more than :data:`~utm_toolkit.io.limits.MAX_OUTLINE_VERTICES` vertices, an activation
longer than 24 h without a weekly schedule, ...) is one :class:`~utm_toolkit.errors.InputError`
line naming the file, the feature (index and id), the field and what was expected; every
feature is read, so the line also counts the other bad ones. With ``skip_bad`` the good
features are kept and each bad one is listed in :attr:`ConstraintSet.skipped` instead.

Conventions the formats leave open, stated once: ED-269 coordinates are GeoJSON's
``[lon, lat]`` (what published zone files use); ED-269's ``uomDimensions`` applies to a
circle's radius as well as to the limits; a missing lower limit is the ground, a missing
upper limit unlimited; ED-269 zones are known from the start (``published_s`` 0).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from ...errors import InputError, Terminated
from ...io.inputs import check_number, parse_json, read_text, shown
from ...io.limits import (
    MAX_ACTIVATION_S,
    MAX_CONSTRAINT_VOLUMES,
    MAX_CONSTRAINTS,
    MAX_COORD_M,
    MAX_OUTLINE_VERTICES,
    MAX_SIZE_M,
)
from .model import (
    Constraint,
    ConstraintSet,
    ConstraintVolume,
    Limit,
    Outline,
    Restriction,
    Ring,
    Schedule,
    WeeklyPeriod,
    Window,
)
from .timeutil import DAY_S, end_of_day, parse_duration, parse_epoch, parse_instant

#: The file formats, by the name ``utm constraints info`` reports.
FORMATS = ("utm-constraints/1", "ed269", "f3548", "geojson")
#: Feet in a metre's unit (ED-269 ``FT``).
FOOT_M = 0.3048
#: Largest |limit| (m, or ft) a vertical limit may have.
MAX_LIMIT = 1e5
#: ED-269 restriction codes -> the model's.
ED269_RESTRICTIONS = {"PROHIBITED": Restriction.PROHIBITED,
                      "REQ_AUTHORISATION": Restriction.AUTHORISATION,
                      "CONDITIONAL": Restriction.CONDITIONAL,
                      "NO_RESTRICTION": Restriction.NONE}
_DAYS = {"MON": 0, "TUE": 1, "WED": 2, "THU": 3, "FRI": 4, "SAT": 5, "SUN": 6}


class _Error(Exception):
    """One field of one feature is wrong (the message names the field)."""


def read_constraints(path: str | os.PathLike[str], *, world: Any = None,
                     epoch: str | _dt.datetime | None = None,
                     skip_bad: bool = False) -> ConstraintSet:
    """Read a constraints file (any of :data:`FORMATS`) and, with ``world``, place it there.

    Parameters
    ----------
    path
        The file.
    world
        A :class:`~utm_toolkit.geometry.world.World` to place the constraints in
        (:meth:`ConstraintSet.place`); None keeps WGS84 outlines as given (world-frame files
        are placed in their own frame).
    epoch
        What the seconds count from (RFC3339, default 2026-01-01T00:00:00Z).
    skip_bad
        Keep the good features and list the bad ones in ``skipped`` instead of refusing the
        file.

    Raises
    ------
    InputError
        One line naming the file, the (first) bad feature and field, and what was expected.
    """
    where = str(path)
    text = read_text(path, "constraints file")
    doc = parse_json(text, where)
    cs = parse_constraints(doc, where, epoch=epoch, skip_bad=skip_bad)
    if world is not None or cs.format == "utm-constraints/1":
        cs = cs.place(world)
    return cs


def parse_constraints(doc: Any, where: str, *, epoch: str | _dt.datetime | None = None,
                      skip_bad: bool = False) -> ConstraintSet:
    """The constraints of a parsed JSON document (not placed in any world); see
    :func:`read_constraints`."""
    ep = parse_epoch(epoch)
    fmt = detect_format(doc, where)
    reader = {"utm-constraints/1": _read_local, "ed269": _read_ed269, "f3548": _read_f3548,
              "geojson": _read_geojson}[fmt]
    col = _Collector(where, skip_bad)
    cons = reader(doc, ep, col)
    col.finish()
    seen: set[str] = set()
    for c in cons:
        if c.id in seen:
            raise InputError(f"{where}: {c.feature}: id {c.id!r} is used twice; expected "
                             "unique ids (--authorised names them)")
        seen.add(c.id)
    nvol = sum(len(c.volumes) for c in cons)
    if nvol > MAX_CONSTRAINT_VOLUMES:
        raise InputError(f"{where}: {nvol} volumes; at most {MAX_CONSTRAINT_VOLUMES} in one file")
    warnings = []
    if any(lim.reference != "AGL" for c in cons for v in c.volumes for lim in (v.lower,
                                                                                v.upper)):
        warnings.append("ground elevation unknown: AMSL and WGS84 limits are taken as "
                        "heights above a ground at 0 m")
    return ConstraintSet(tuple(cons), ep, where, fmt, tuple(warnings), tuple(col.skipped))


def detect_format(doc: Any, where: str) -> str:
    """The format of a parsed document, or an InputError saying what was expected."""
    if isinstance(doc, dict):
        fmt = doc.get("format")
        if fmt is not None:
            if fmt == "utm-constraints/1":
                return fmt
            raise InputError(f"{where}: format {shown(fmt)}: expected utm-constraints/1")
        if doc.get("type") == "FeatureCollection":
            return "geojson"
        if "features" in doc:
            return "ed269"
        if "volumes" in doc or "details" in doc or "constraints" in doc:
            return "f3548"
    elif isinstance(doc, list):
        return "f3548"
    raise InputError(f"{where}: not a constraints file; expected an ED-269 document "
                     "(features), F3548 constraint details (volumes), a GeoJSON "
                     "FeatureCollection or {\"format\": \"utm-constraints/1\", ...}")


class _Collector:
    """Reads features one by one, keeping the bad ones' messages."""

    def __init__(self, where: str, skip_bad: bool) -> None:
        self.where = where
        self.skip_bad = skip_bad
        self.bad: list[str] = []
        self.skipped: list[str] = []

    def read(self, label: str, fn: Callable[..., Constraint], *args: Any) -> Constraint | None:
        try:
            return fn(*args)
        except (KeyboardInterrupt, Terminated):
            raise
        except (_Error, InputError) as e:
            msg = f"{label}: {' '.join(str(e).split())}"
        except Exception as e:  # a library's parser on malformed input
            msg = f"{label}: {' '.join(str(e).split())[:300]}"
        if self.skip_bad:
            self.skipped.append(msg)
        self.bad.append(msg)
        return None

    def finish(self) -> None:
        if self.bad and not self.skip_bad:
            more = ""
            if len(self.bad) > 1:
                others = ", ".join(b.split(":")[0] for b in self.bad[1:6])
                more = (f" (and {len(self.bad) - 1} more bad: {others}"
                        + (", ..." if len(self.bad) > 6 else "") + ")")
            raise InputError(f"{self.where}: {self.bad[0]}{more}")


def _features(doc: Mapping[str, Any], key: str, where: str) -> list[Any]:
    items = doc.get(key)
    if not isinstance(items, list):
        raise InputError(f"{where}: {key}: expected a list")
    if len(items) > MAX_CONSTRAINTS:
        raise InputError(f"{where}: {len(items)} {key}; at most {MAX_CONSTRAINTS} in one file")
    return items


def _read_all(items: list[Any], kind: str, keys: tuple[str, ...], col: _Collector,
              fn: Callable[..., Constraint], *args: Any) -> list[Constraint]:
    """``fn(item, index, label, *args)`` of every item (labelled by the first of ``keys``
    it has), the bad ones collected."""
    out = []
    for i, item in enumerate(items):
        label = _label(kind, i, item, *keys)
        c = col.read(label, fn, item, i, label, *args)
        if c is not None:
            out.append(c)
    return out


def _label(kind: str, i: int, item: Any, *keys: str) -> str:
    if isinstance(item, dict) and isinstance(item.get("properties"), dict) \
            and "id" in item["properties"]:
        item = item["properties"]
    if isinstance(item, dict):
        for k in keys:
            v = item.get(k)
            if isinstance(v, dict):
                v = v.get("id")
            if isinstance(v, str | int) and not isinstance(v, bool):
                return f"{kind} {i} ({shown(str(v))})"
    return f"{kind} {i}"


# ------------------------------------------------------------------------ field helpers
def _obj(v: Any, what: str) -> dict[str, Any]:
    if not isinstance(v, dict):
        raise _Error(f"{what}: expected an object, got {shown(v)}")
    return v


def _list(v: Any, what: str, min_len: int = 0) -> list[Any]:
    if not isinstance(v, list) or len(v) < min_len:
        more = f" of at least {min_len} item(s)" if min_len else ""
        raise _Error(f"{what}: expected a list{more}, got {shown(v)}")
    return v


def _num(v: Any, what: str, lo: float, hi: float, unit: str = "", **kw: Any) -> float:
    return float(check_number(v, what, lo, hi, unit=unit, error=_Error, **kw))


def _text(v: Any, what: str) -> str:
    if not isinstance(v, str | int) or isinstance(v, bool) or not str(v).strip():
        raise _Error(f"{what}: expected a non-empty string, got {shown(v)}")
    s = str(v).strip()
    if len(s) > 200:
        raise _Error(f"{what}: {shown(s)} is longer than 200 characters")
    return s


def _restriction(v: Any, what: str) -> Restriction:
    if isinstance(v, str):
        key = v.strip()
        if key in ED269_RESTRICTIONS:
            return ED269_RESTRICTIONS[key]
        try:
            return Restriction(key.lower())
        except ValueError:
            pass
    raise _Error(f"{what} {shown(v)}: expected prohibited, authorisation, conditional or none "
               "(or ED-269's PROHIBITED, REQ_AUTHORISATION, CONDITIONAL, NO_RESTRICTION)")


def _instant(v: Any, what: str, epoch: _dt.datetime) -> float:
    try:
        return parse_instant(v, epoch, what)
    except InputError as e:
        raise _Error(str(e)) from None


def _window(start: float | None, end: float | None, what: str) -> tuple[float | None,
                                                                           float | None]:
    """A volume's window; an end before its start, or longer than a day, is refused."""
    if start is not None and end is not None:
        if end <= start:
            raise _Error(f"{what}: ends ({end:g} s) at or before it starts ({start:g} s)")
        if end - start > MAX_ACTIVATION_S:
            raise _Error(f"{what}: a duration of {(end - start) / 3600:g} h; expected at most "
                       f"{MAX_ACTIVATION_S / 3600:g} h (a longer restriction is permanent or "
                       "has a weekly schedule)")
    return start, end


def _ring(v: Any, what: str, pair: Callable[[Any, str], tuple[float, float]],
          budget: list[int]) -> Ring:
    """A polygon ring: >= 3 distinct vertices, within the outline's vertex budget."""
    pts = _list(v, what)
    if len(pts) > MAX_OUTLINE_VERTICES + 1:  # counted before any vertex is read
        raise _Error(f"{what}: {len(pts)} vertices; expected at most {MAX_OUTLINE_VERTICES}")
    ring = [pair(p, f"{what}[{k}]") for k, p in enumerate(pts)]
    if len(ring) > 1 and ring[0] == ring[-1]:
        ring.pop()
    distinct = list(dict.fromkeys(ring))
    if len(distinct) < 3:
        raise _Error(f"{what}: {len(distinct)} distinct vertices; a polygon needs at least 3")
    budget[0] -= len(ring)
    if budget[0] < 0:
        n = MAX_OUTLINE_VERTICES - budget[0]
        raise _Error(f"{what}: {n} vertices; expected at most {MAX_OUTLINE_VERTICES} (its "
                     "rings together)")
    return tuple(ring)


def _lonlat(p: Any, what: str) -> tuple[float, float]:
    if not isinstance(p, list | tuple) or len(p) not in (2, 3):
        raise _Error(f"{what}: expected [lon, lat] in degrees, got {shown(p)}")
    return (_num(p[0], f"{what} longitude", -180.0, 180.0, "degrees"),
            _num(p[1], f"{what} latitude", -90.0, 90.0, "degrees"))


def _xy(p: Any, what: str) -> tuple[float, float]:
    if not isinstance(p, list | tuple) or len(p) not in (2, 3):
        raise _Error(f"{what}: expected [x, y] in metres, got {shown(p)}")
    return (_num(p[0], f"{what} x", -MAX_COORD_M, MAX_COORD_M, "m"),
            _num(p[1], f"{what} y", -MAX_COORD_M, MAX_COORD_M, "m"))


def _polygon(rings: Sequence[Any], what: str, frame: str) -> Outline:
    pair = _xy if frame == "world" else _lonlat
    budget = [MAX_OUTLINE_VERTICES]
    if not rings:
        raise _Error(f"{what}: expected at least one ring of vertices")
    out = [_ring(r, f"{what}[{j}]" if len(rings) > 1 else what, pair, budget)
           for j, r in enumerate(rings)]
    from shapely.geometry import Polygon
    from shapely.validation import explain_validity

    poly = Polygon(out[0], out[1:])
    if not poly.is_valid or poly.area <= 0:
        raise _Error(f"{what}: not a simple polygon ({explain_validity(poly)})")
    return Outline(frame, out[0], tuple(out[1:]))


def _circle(center: tuple[float, float], radius_m: float, frame: str) -> Outline:
    return Outline(frame, center=center, radius_m=radius_m)


def _radius(v: Any, what: str, factor: float = 1.0) -> float:
    return _num(v, what, 0.0, MAX_SIZE_M / factor, "m" if factor == 1.0 else "ft",
                lo_open=True) * factor


def _limits(lower: Limit, upper: Limit, what: str) -> None:
    if lower.reference == upper.reference and not lower.value_m < upper.value_m:
        raise _Error(f"{what}: lower limit {lower.value_m:g} m is not below the upper limit "
                   f"{upper.value_m:g} m")


def _weekly(periods: Any, what: str, epoch: _dt.datetime) -> tuple[WeeklyPeriod, ...]:
    """ED-269 DailyPeriods (``day``, ``startTime``, ``endTime``) as weekly periods; times
    through uas_standards' ED269TimeType (``HH:mmZ`` or ``HH:mm:ss.SZ``)."""
    out = []
    for k, p in enumerate(_list(periods, what, 1)):
        w = f"{what}[{k}]"
        p = _obj(p, w)
        days: set[int] = set()
        for d in _list(p.get("day"), f"{w}.day", 1):
            if d == "ANY":
                days |= set(range(7))
            elif isinstance(d, str) and d in _DAYS:
                days.add(_DAYS[d])
            else:
                raise _Error(f"{w}.day {shown(d)}: expected MON, TUE, WED, THU, FRI, SAT, SUN "
                           "or ANY")
        start, zone = _time_of_day(p.get("startTime"), f"{w}.startTime")
        if "duration" in p and "endTime" not in p:
            dur = _duration(p["duration"], f"{w}.duration")
            end = (start + dur) % DAY_S
            if dur == DAY_S:
                end = start
        else:
            end_utc, _ = _time_of_day(p.get("endTime"), f"{w}.endTime", utc=True)
            end = (end_utc + _offset_s(zone)) % DAY_S
        out.append(WeeklyPeriod(frozenset(days), start, end, zone, epoch))
    return tuple(out)


def _duration(v: Any, what: str) -> float:
    try:
        d = parse_duration(v, what)
    except InputError as e:
        raise _Error(str(e)) from None
    if d <= 0 or d > MAX_ACTIVATION_S:
        raise _Error(f"{what} {shown(v)}: a duration of {d / 3600:g} h; expected more than 0 "
                   f"and at most {MAX_ACTIVATION_S / 3600:g} h")
    return d


def _time_of_day(v: Any, what: str, utc: bool = False) -> tuple[float, str]:
    """Seconds after midnight and the zone (``Z`` or ``+HH:MM``) of an ED-269 time; with
    ``utc``, seconds after midnight UTC."""
    from uas_standards.eurocae_ed269 import ED269TimeType

    if not isinstance(v, str) or len(v) > 40:
        raise _Error(f"{what} {shown(v)}: expected a time of day HH:mmZ or HH:mm:ss.SZ "
                   "(e.g. 08:00Z, 17:30:00.00+0200)")
    try:
        t = ED269TimeType(v).time
    except Exception:
        raise _Error(f"{what} {shown(v)}: not a time; expected HH:mmZ or HH:mm:ss.SZ (e.g. "
                   "08:00Z, 17:30:00.00+0200)") from None
    s = t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6
    off = t.utcoffset()
    off_s = off.total_seconds() if off is not None else 0.0
    if utc:
        return (s - off_s) % DAY_S, "Z"
    sign = "+" if off_s >= 0 else "-"
    a = abs(int(off_s))
    zone = "Z" if off_s == 0 else f"{sign}{a // 3600:02d}:{a % 3600 // 60:02d}"
    return s, zone


def _offset_s(zone: str) -> float:
    if zone == "Z":
        return 0.0
    sign = 1.0 if zone[0] == "+" else -1.0
    return sign * (int(zone[1:3]) * 3600.0 + int(zone[4:6]) * 60.0)


def _schema(doc: Any, cls: Any, standard: str) -> Any:
    """``doc`` parsed as a uas_standards type (its message names the field)."""
    from implicitdict import ImplicitDict

    try:
        return ImplicitDict.parse(doc, cls)
    except (KeyboardInterrupt, Terminated):
        raise
    except Exception as e:
        raise _Error(f"does not follow {standard}: {' '.join(str(e).split())[:240]}") from None


# ============================================================================ utm-constraints/1
def _read_local(doc: Mapping[str, Any], epoch: _dt.datetime, col: _Collector
                ) -> list[Constraint]:
    return _read_all(_features(doc, "constraints", col.where), "constraint", ("id",), col,
                     _local, epoch)


def _local(item: Any, i: int, label: str, epoch: _dt.datetime) -> Constraint:
    item = _obj(item, "constraint")
    cid = _text(item.get("id"), "id")
    vols = []
    for k, v in enumerate(_list(item.get("volumes"), "volumes", 1)):
        w = f"volumes[{k}]"
        v = _obj(v, w)
        if ("outline_polygon" in v) == ("outline_circle" in v):
            raise _Error(f"{w}: expected exactly one of outline_polygon and outline_circle")
        if "outline_polygon" in v:
            outline = _polygon([_list(v["outline_polygon"], f"{w}.outline_polygon")],
                               f"{w}.outline_polygon", "world")
        else:
            circ = _obj(v["outline_circle"], f"{w}.outline_circle")
            outline = _circle(_xy(circ.get("center"), f"{w}.outline_circle.center"),
                              _radius(circ.get("radius"), f"{w}.outline_circle.radius"),
                              "world")
        lo = _num(v.get("altitude_lower", 0.0), f"{w}.altitude_lower", -MAX_LIMIT, MAX_LIMIT,
                  "m")
        hi = math.inf if v.get("altitude_upper") is None else _num(
            v["altitude_upper"], f"{w}.altitude_upper", -MAX_LIMIT, MAX_LIMIT, "m")
        lower, upper = Limit(lo), Limit(hi)
        _limits(lower, upper, w)
        t0 = None if v.get("time_start") is None else _instant(v["time_start"],
                                                                f"{w}.time_start", epoch)
        t1 = _instant(v["time_end"], f"{w}.time_end", epoch) if v.get("time_end") \
            is not None else end_of_day(0.0 if t0 is None else t0)
        vols.append(ConstraintVolume(outline, lower, upper, *_window(t0, t1, w)))
    published = _num(item.get("published_s", 0.0), "published_s", -1e9, 1e9, "s")
    return Constraint(cid, _restriction(item.get("restriction"), "restriction"), tuple(vols),
                      name=_text(item["name"], "name") if item.get("name") else cid,
                      published_s=published, feature=label)


# ================================================================================== ED-269
def _read_ed269(doc: Mapping[str, Any], epoch: _dt.datetime, col: _Collector
                ) -> list[Constraint]:
    return _read_all(_features(doc, "features", col.where), "feature", ("identifier",),
                     col, _ed269_zone, epoch)


def _ed269_zone(f: Any, i: int, label: str, epoch: _dt.datetime) -> Constraint:
    from uas_standards.eurocae_ed269 import UASZoneVersion

    f = _obj(f, "zone")
    # the fields the model uses first, each named in its message; then the whole zone
    # against the standard's types (required fields, enumerations)
    vols = tuple(_ed269_volume(g, f"geometry[{k}]")
                 for k, g in enumerate(_list(f.get("geometry"), "geometry", 1)))
    schedule = _ed269_schedule(f.get("applicability"), epoch)
    restriction = _restriction(f.get("restriction"), "restriction")
    zone = _schema(f, UASZoneVersion, "ED-269 (uas_standards.eurocae_ed269.UASZoneVersion)")
    ident = _text(zone.identifier, "identifier")
    name = zone.name if isinstance(zone.get("name"), str) and zone.name.strip() else ident
    return Constraint(ident, restriction, vols, name=str(name).strip()[:200],
                      schedule=schedule, feature=label)


def _ed269_volume(g: Any, what: str) -> ConstraintVolume:
    g = _obj(g, what)
    uom = g.get("uomDimensions")
    if uom not in ("M", "FT"):
        raise _Error(f"{what}.uomDimensions {shown(uom)}: expected M or FT")
    factor = FOOT_M if uom == "FT" else 1.0
    unit = "ft" if uom == "FT" else "m"

    def limit(key: str, ref_key: str, default: float) -> Limit:
        ref = g.get(ref_key)
        if ref not in ("AGL", "AMSL"):
            raise _Error(f"{what}.{ref_key} {shown(ref)}: expected AGL or AMSL")
        raw = g.get(key)
        value = default if raw is None else _num(raw, f"{what}.{key}", -MAX_LIMIT, MAX_LIMIT,
                                                 unit) * factor
        return Limit(value, ref)

    lower = limit("lowerLimit", "lowerVerticalReference", 0.0)
    upper = limit("upperLimit", "upperVerticalReference", math.inf)
    _limits(lower, upper, what)
    hp = _obj(g.get("horizontalProjection"), f"{what}.horizontalProjection")
    kind = hp.get("type")
    if kind == "Circle":
        center = _lonlat(hp.get("center"), f"{what}.horizontalProjection.center")
        outline = _circle(center, _radius(hp.get("radius"), f"{what}.horizontalProjection"
                                          ".radius", factor), "wgs84")
    elif kind == "Polygon":
        rings = _list(hp.get("coordinates"), f"{what}.horizontalProjection.coordinates", 1)
        outline = _polygon(rings, f"{what}.horizontalProjection.coordinates", "wgs84")
    else:
        raise _Error(f"{what}.horizontalProjection.type {shown(kind)}: expected Circle or "
                   "Polygon")
    return ConstraintVolume(outline, lower, upper)


def _ed269_schedule(apps: Any, epoch: _dt.datetime) -> Schedule:
    from implicitdict import StringBasedDateTime

    windows = []
    for j, a in enumerate(_list(apps, "applicability", 1)):
        w = f"applicability[{j}]"
        a = _obj(a, w)
        perm = a.get("permanent")
        if perm not in ("YES", "NO"):
            raise _Error(f"{w}.permanent {shown(perm)}: expected YES or NO")
        if perm == "YES":
            return Schedule()

        def when(key: str, w: str = w, a: dict[str, Any] = a) -> float | None:
            v = a.get(key)
            if v is None:
                return None
            try:
                t = StringBasedDateTime(v).datetime
            except Exception:
                raise _Error(f"{w}.{key} {shown(v)}: not a date-time; expected RFC3339, e.g. "
                           "2026-01-01T08:00:00Z") from None
            if t.tzinfo is None:
                t = t.replace(tzinfo=_dt.UTC)
            return (t - epoch).total_seconds()

        start, end = when("startDateTime"), when("endDateTime")
        weekly = _weekly(a["schedule"], f"{w}.schedule", epoch) \
            if a.get("schedule") is not None else ()
        if not weekly and start is None and end is None:
            raise _Error(f"{w}: permanent NO needs startDateTime/endDateTime or a schedule")
        if weekly:
            if start is not None and end is not None and end <= start:
                raise _Error(f"{w}: endDateTime is not after startDateTime")
        else:
            _window(start, end, w)
        windows.append(Window(start, end, weekly))
    return Schedule(tuple(windows))


# =================================================================================== F3548
def _read_f3548(doc: Any, epoch: _dt.datetime, col: _Collector) -> list[Constraint]:
    if isinstance(doc, list):
        items = _features({"constraints": doc}, "constraints", col.where)
    elif "constraints" in doc and "volumes" not in doc and "details" not in doc:
        items = _features(doc, "constraints", col.where)
    else:
        items = [doc]
    return _read_all(items, "constraint", ("id", "reference"), col, _f3548, epoch)


def _f3548(item: Any, i: int, label: str, epoch: _dt.datetime) -> Constraint:
    from uas_standards.astm.f3548.v21.api import ConstraintDetails

    item = _obj(item, "constraint")
    details = _obj(item.get("details", item), "details")
    ref = item.get("reference")
    ref = _obj(ref, "reference") if ref is not None else {}
    vols = tuple(_f3548_volume(v, f"volumes[{k}]", epoch)
                 for k, v in enumerate(_list(details.get("volumes"), "volumes", 1)))
    parsed = _schema(details, ConstraintDetails,
                     "F3548 (uas_standards.astm.f3548.v21.api.ConstraintDetails)")
    geozone = details.get("geozone")
    cid = ref.get("id") or item.get("id")
    name = item.get("name")
    if isinstance(geozone, dict):
        restriction = _restriction(geozone.get("restriction"), "details.geozone.restriction")
        cid = cid or geozone.get("identifier")
        name = name or geozone.get("name")
    else:
        restriction = _restriction(item.get("restriction", "prohibited"), "restriction")
    cid = _text(cid, "id") if cid is not None else f"constraint-{i}"
    name = _text(name, "name") if name else (parsed.get("type") or cid)
    published = item.get("published_s", item.get("published"))
    pub = 0.0 if published is None else _instant(published, "published_s", epoch)
    return Constraint(cid, restriction, vols, name=str(name), published_s=pub, feature=label)


def _f3548_volume(v4: Any, what: str, epoch: _dt.datetime) -> ConstraintVolume:
    v4 = _obj(v4, what)
    v = _obj(v4.get("volume"), f"{what}.volume")
    w = f"{what}.volume"
    if (v.get("outline_polygon") is None) == (v.get("outline_circle") is None):
        raise _Error(f"{w}: expected exactly one of outline_polygon and outline_circle")

    def lnglat(p: Any, what: str) -> tuple[float, float]:
        p = _obj(p, what)
        return _lonlat([p.get("lng"), p.get("lat")], what)

    if v.get("outline_polygon") is not None:
        poly = _obj(v["outline_polygon"], f"{w}.outline_polygon")
        verts = _list(poly.get("vertices"), f"{w}.outline_polygon.vertices")
        if len(verts) > MAX_OUTLINE_VERTICES + 1:
            raise _Error(f"{w}.outline_polygon.vertices: {len(verts)} vertices; expected at most "
                       f"{MAX_OUTLINE_VERTICES}")
        ring = [[*lnglat(p, f"{w}.outline_polygon.vertices[{k}]")] for k, p in enumerate(verts)]
        outline = _polygon([ring], f"{w}.outline_polygon.vertices", "wgs84")
    else:
        circ = _obj(v["outline_circle"], f"{w}.outline_circle")
        rad = _obj(circ.get("radius"), f"{w}.outline_circle.radius")
        if rad.get("units", "M") != "M":
            raise _Error(f"{w}.outline_circle.radius.units {shown(rad.get('units'))}: expected M")
        outline = _circle(lnglat(circ.get("center"), f"{w}.outline_circle.center"),
                          _radius(rad.get("value"), f"{w}.outline_circle.radius.value"),
                          "wgs84")

    def altitude(key: str, default: float) -> Limit:
        a = v.get(key)
        if a is None:
            return Limit(default, "AGL")
        a = _obj(a, f"{w}.{key}")
        if a.get("units", "M") != "M":
            raise _Error(f"{w}.{key}.units {shown(a.get('units'))}: expected M")
        if a.get("reference", "W84") != "W84":
            raise _Error(f"{w}.{key}.reference {shown(a.get('reference'))}: expected W84")
        return Limit(_num(a.get("value"), f"{w}.{key}.value", -MAX_LIMIT, MAX_LIMIT, "m"),
                     "WGS84")

    lower, upper = altitude("altitude_lower", 0.0), altitude("altitude_upper", math.inf)
    _limits(lower, upper, w)

    def time(key: str) -> float | None:
        t = v4.get(key)
        if t is None:
            return None
        t = _obj(t, f"{what}.{key}")
        if t.get("format", "RFC3339") != "RFC3339":
            raise _Error(f"{what}.{key}.format {shown(t.get('format'))}: expected RFC3339")
        return _instant(t.get("value"), f"{what}.{key}.value", epoch)

    t0 = time("time_start")
    t_end = time("time_end")
    t1 = end_of_day(0.0 if t0 is None else t0) if t_end is None else t_end
    start, end = _window(t0, t1, what)
    return ConstraintVolume(outline, lower, upper, start, end)


# ================================================================================= GeoJSON
def _read_geojson(doc: Mapping[str, Any], epoch: _dt.datetime, col: _Collector
                  ) -> list[Constraint]:
    frame = "world" if doc.get("frame") == "world" else "wgs84"
    return _read_all(_features(doc, "features", col.where), "feature", ("id",), col,
                     _geojson, epoch, frame)


def _geojson(f: Any, i: int, label: str, epoch: _dt.datetime, frame: str) -> Constraint:
    f = _obj(f, "feature")
    props = _obj(f.get("properties") or {}, "properties")
    geom = _obj(f.get("geometry"), "geometry")
    kind = geom.get("type")
    coords = geom.get("coordinates")
    unit = props.get("uom", "M")
    if unit not in ("M", "FT"):
        raise _Error(f"properties.uom {shown(unit)}: expected M or FT")
    factor = FOOT_M if unit == "FT" else 1.0
    if kind == "Polygon":
        outlines = [_polygon(_list(coords, "geometry.coordinates", 1), "geometry.coordinates",
                             frame)]
    elif kind == "MultiPolygon":
        parts = _list(coords, "geometry.coordinates", 1)
        outlines = [_polygon(_list(p, f"geometry.coordinates[{k}]", 1),
                             f"geometry.coordinates[{k}]", frame) for k, p in enumerate(parts)]
    elif kind == "Point":
        pair = _xy if frame == "world" else _lonlat
        outlines = [_circle(pair(coords, "geometry.coordinates"),
                            _radius(props.get("radius_m"), "properties.radius_m"), frame)]
    else:
        raise _Error(f"geometry.type {shown(kind)}: expected Polygon, MultiPolygon or Point "
                   "(with properties.radius_m)")

    def limit(key: str, default: float) -> Limit:
        ref = props.get(f"{key}_reference", "AGL")
        if ref not in ("AGL", "AMSL", "WGS84"):
            raise _Error(f"properties.{key}_reference {shown(ref)}: expected AGL, AMSL or WGS84")
        raw = props.get(key, props.get(f"{key}_m"))
        if raw is None:
            return Limit(default, ref)
        scale = factor if key in props else 1.0
        return Limit(_num(raw, f"properties.{key}", -MAX_LIMIT, MAX_LIMIT,
                          "ft" if scale != 1.0 else "m") * scale, ref)

    lower, upper = limit("lower", 0.0), limit("upper", math.inf)
    _limits(lower, upper, "properties")
    t0 = None if props.get("time_start") is None else _instant(
        props["time_start"], "properties.time_start", epoch)
    t1 = None if props.get("time_end") is None else _instant(
        props["time_end"], "properties.time_end", epoch)
    if props.get("duration") is not None:
        if t1 is not None:
            raise _Error("properties: expected time_end or duration, not both")
        t1 = (0.0 if t0 is None else t0) + _duration(props["duration"], "properties.duration")
    weekly = _weekly(props["schedule"], "properties.schedule", epoch) \
        if props.get("schedule") is not None else ()
    schedule = Schedule()
    if weekly:
        if t0 is not None and t1 is not None and t1 <= t0:
            raise _Error("properties: time_end is not after time_start")
        schedule = Schedule((Window(t0, t1, weekly),))
        t0 = t1 = None
    elif t0 is not None:
        t1 = end_of_day(t0) if t1 is None else t1
        t0, t1 = _window(t0, t1, "properties")
    elif t1 is not None:
        raise _Error("properties: time_end or duration needs time_start")
    cid = props.get("id", f.get("id"))
    cid = _text(cid, "properties.id") if cid is not None else f"feature-{i}"
    published = props.get("published_s", props.get("published"))
    pub = 0.0 if published is None else _instant(published, "properties.published", epoch)
    vols = tuple(ConstraintVolume(o, lower, upper, t0, t1) for o in outlines)
    name = _text(props["name"], "properties.name") if props.get("name") else cid
    return Constraint(cid, _restriction(props.get("restriction", "prohibited"),
                                        "properties.restriction"),
                      vols, name=name, published_s=pub, schedule=schedule, feature=label)
