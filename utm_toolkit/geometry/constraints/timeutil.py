"""Times of constraints: the epoch, instants, durations, and half-open interval arithmetic.

Every time of the constraint model is a number of seconds from an *epoch* (an aware UTC
datetime, by default :data:`DEFAULT_EPOCH`, the same default as the traffic's). Text given by
a user or a file is either a number of seconds or an ISO-8601 / RFC3339 date-time (a date-time
without a zone is UTC). Intervals are lists of ``(start, end)`` pairs, half-open
``[start, end)``, sorted and disjoint once :func:`union` has seen them.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
from collections.abc import Iterable, Sequence
from typing import Any

from ...errors import InputError
from ...io.inputs import shown

#: The default epoch (the start of the seconds), RFC3339; the traffic's default too.
DEFAULT_EPOCH = "2026-01-01T00:00:00Z"
#: One day (s): a constraint volume without an end lasts to the end of its day.
DAY_S = 86_400.0
#: Largest |seconds from the epoch| an instant may have (about 31 years).
MAX_INSTANT_S = 1e9

Interval = tuple[float, float]

_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?")
_DURATION = re.compile(r"P(?:(?P<d>\d+(?:\.\d+)?)D)?(?:T(?:(?P<h>\d+(?:\.\d+)?)H)?"
                       r"(?:(?P<m>\d+(?:\.\d+)?)M)?(?:(?P<s>\d+(?:\.\d+)?)S)?)?")


def parse_epoch(value: str | _dt.datetime | None, what: str = "--epoch") -> _dt.datetime:
    """An aware UTC datetime from an RFC3339 text with its zone (None: the default epoch).

    Raises
    ------
    InputError
        Naming ``what`` for a text that is not a date-time with a time zone.
    """
    if value is None:
        value = DEFAULT_EPOCH
    if isinstance(value, _dt.datetime):
        if value.tzinfo is None:
            raise InputError(f"{what} {value.isoformat()}: expected a time zone (RFC3339)")
        return value.astimezone(_dt.UTC)
    text = str(value).strip()
    t = _datetime(text)
    if t is None or t.tzinfo is None:
        raise InputError(f"{what} {shown(value)}: expected an RFC3339 date-time with a zone, "
                         f"e.g. {DEFAULT_EPOCH}")
    return t.astimezone(_dt.UTC)


def _datetime(text: str) -> _dt.datetime | None:
    """An ISO-8601 date-time (or date) as a datetime, None when it is not one."""
    if not re.fullmatch(r"\d{4}-\d{2}-\d{2}([Tt ][0-9:.,]+([Zz]|[+-]\d{2}(:?\d{2})?)?)?",
                        text):
        return None
    try:
        return _dt.datetime.fromisoformat(text.replace("z", "Z").replace("t", "T"))
    except ValueError:
        return None


def parse_instant(value: Any, epoch: _dt.datetime, what: str) -> float:
    """Seconds from ``epoch`` of a number of seconds, numeric text, or an ISO-8601/RFC3339
    date-time (UTC when it has no zone).

    Raises
    ------
    InputError
        ``"<what> <value>: expected seconds from the epoch or an RFC3339 date-time"``.
    """
    def bad() -> InputError:
        return InputError(f"{what} {shown(value)}: expected seconds from the epoch or an "
                          "ISO-8601/RFC3339 date-time, e.g. 2026-01-01T10:30:00Z")

    if isinstance(value, bool) or value is None:
        raise bad()
    if isinstance(value, int | float):
        s = float(value)
    elif isinstance(value, _dt.datetime):
        t = value if value.tzinfo is not None else value.replace(tzinfo=_dt.UTC)
        s = (t - epoch).total_seconds()
    elif isinstance(value, str):
        text = value.strip()
        if len(text) > 64:
            raise bad()
        if _NUMBER.fullmatch(text):
            s = float(text)
        else:
            parsed = _datetime(text)
            if parsed is None:
                raise bad()
            if parsed.tzinfo is None:
                parsed = parsed.replace(tzinfo=_dt.UTC)
            s = (parsed - epoch).total_seconds()
    else:
        raise bad()
    if not math.isfinite(s) or abs(s) > MAX_INSTANT_S:
        raise bad()
    return s


def parse_duration(value: Any, what: str) -> float:
    """Seconds of a number (s) or an ISO-8601 duration (``PT2H30M``, ``P1D``, ``PT45S``).

    Raises
    ------
    InputError
        For anything else, or a negative or infinite duration.

    Examples
    --------
    >>> parse_duration("PT1H30M", "duration"), parse_duration(90, "duration")
    (5400.0, 90.0)
    """
    def bad() -> InputError:
        return InputError(f"{what} {shown(value)}: expected a duration in seconds or "
                          "ISO-8601 (e.g. PT2H30M)")

    if isinstance(value, bool) or value is None:
        raise bad()
    if isinstance(value, int | float):
        s = float(value)
    elif isinstance(value, str):
        text = value.strip().upper()
        if len(text) > 64:
            raise bad()
        if _NUMBER.fullmatch(text):
            s = float(text)
        else:
            m = _DURATION.fullmatch(text)
            if m is None or text in ("P", "PT") or text.endswith("T"):
                raise bad()
            parts = {k: float(v) for k, v in m.groupdict().items() if v is not None}
            s = (parts.get("d", 0.0) * DAY_S + parts.get("h", 0.0) * 3600.0
                 + parts.get("m", 0.0) * 60.0 + parts.get("s", 0.0))
    else:
        raise bad()
    if not math.isfinite(s) or s < 0 or s > MAX_INSTANT_S:
        raise bad()
    return s


def rfc3339(epoch: _dt.datetime, seconds: float) -> str:
    """``epoch + seconds`` as RFC3339 text in UTC (``Z``)."""
    t = epoch + _dt.timedelta(seconds=float(seconds))
    return t.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def end_of_day(t: float) -> float:
    """The end (s from the epoch) of the epoch day holding ``t``: the next multiple of one
    day after ``t``."""
    return (math.floor(t / DAY_S) + 1.0) * DAY_S


# ----------------------------------------------------------------------------- intervals
def union(intervals: Iterable[Interval]) -> list[Interval]:
    """Sorted, disjoint ``[start, end)`` intervals covering the given ones (empty ones
    dropped; touching ones merged).

    Examples
    --------
    >>> union([(0, 10), (5, 20), (30, 40), (50, 50)])
    [(0.0, 20.0), (30.0, 40.0)]
    """
    iv = sorted((float(a), float(b)) for a, b in intervals if b > a)
    out: list[Interval] = []
    for a, b in iv:
        if out and a <= out[-1][1]:
            if b > out[-1][1]:
                out[-1] = (out[-1][0], b)
        else:
            out.append((a, b))
    return out


def intersect(a: Sequence[Interval], b: Sequence[Interval]) -> list[Interval]:
    """The intersection of two sorted, disjoint interval lists."""
    out: list[Interval] = []
    i = j = 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if lo < hi:
            out.append((lo, hi))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def clip(intervals: Sequence[Interval], t0: float, t1: float) -> list[Interval]:
    """The sorted, disjoint ``intervals`` within ``[t0, t1)``."""
    return intersect(intervals, [(t0, t1)]) if t1 > t0 else []


def complement(intervals: Sequence[Interval], t0: float, t1: float) -> list[Interval]:
    """``[t0, t1)`` minus the sorted, disjoint ``intervals``."""
    out: list[Interval] = []
    cur = t0
    for a, b in intervals:
        if b <= cur:
            continue
        if a >= t1:
            break
        if a > cur:
            out.append((cur, a))
        cur = max(cur, b)
    if cur < t1:
        out.append((cur, t1))
    return out


def covers(intervals: Sequence[Interval], t0: float, t1: float) -> bool:
    """Whether the sorted, disjoint ``intervals`` cover ``[t0, t1)`` entirely."""
    return not complement(intervals, t0, t1)


def holds(intervals: Sequence[Interval], t: float) -> bool:
    """Whether ``t`` lies in one of the ``intervals``."""
    return any(a <= t < b for a, b in intervals)
