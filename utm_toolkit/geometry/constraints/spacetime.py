"""Exact 4D queries: when a timed path is inside which constraint volume, and which of those
times the volume is active (an intrusion).

A timed path is a sequence of :class:`TimedPieces`: piece ``i`` moves along the straight
segment ``a[i] -> b[i]`` (m) from ``t0[i]`` to ``t1[i]`` (s from the epoch), its time a
non-decreasing function of the fraction ``u`` travelled: constant velocity (the 4D trajectory
contract, :meth:`TimedPieces.from_rows`) unless ``time_of`` gives it (a trapezoidal speed
profile, a hover: ``a == b`` over ``[t0, t1]``). The spans of each piece inside each volume
are exact (:meth:`~.model.ConstraintVolume.spans`), and so are their times, so nothing is
sampled: a path that is inside an active volume at any instant, even one, intrudes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .model import ConstraintSet, VolumeRef
from .timeutil import Interval

TimeOf = Callable[[int, np.ndarray], np.ndarray]


@dataclass(frozen=True, eq=False)
class TimedPieces:
    """A timed path (see the module docstring): ``a``, ``b`` (n, 3) m, ``t0``, ``t1`` (n,)
    s; ``time_of(i, u)`` the times (s) at fractions ``u`` of piece ``i`` (default linear)."""

    a: np.ndarray
    b: np.ndarray
    t0: np.ndarray
    t1: np.ndarray
    time_of: TimeOf | None = None

    def __len__(self) -> int:
        return len(self.t0)

    @staticmethod
    def from_rows(t: np.ndarray, xyz: np.ndarray) -> TimedPieces:
        """The pieces of 4D trajectory rows (``t`` (n,) s, ``xyz`` (n, 3) m): straight lines
        at constant velocity between consecutive rows (a repeated position is a hover)."""
        T = np.asarray(t, float).reshape(-1)
        P = np.asarray(xyz, float).reshape(-1, 3)
        return TimedPieces(P[:-1], P[1:], T[:-1], T[1:])

    def times(self, i: int, u: np.ndarray) -> np.ndarray:
        """Times (s) at fractions ``u`` of piece ``i``."""
        u = np.asarray(u, float)
        if self.time_of is not None:
            return self.time_of(i, u)
        return self.t0[i] + u * (self.t1[i] - self.t0[i])  # type: ignore[no-any-return]



@dataclass(frozen=True)
class Occupancy:
    """Piece ``piece`` of a path is inside volume ``ref`` from ``t_in`` to ``t_out`` (s)."""

    ref: VolumeRef
    piece: int
    t_in: float
    t_out: float


@dataclass(frozen=True)
class Intrusion:
    """A path inside an active volume: constraint ``constraint_id`` (its ``restriction``),
    volume ``volume``, from ``t_start`` to ``t_end`` (s from the epoch; equal for a touch)."""

    constraint_id: str
    volume: int
    restriction: str
    t_start: float
    t_end: float

    def to_json(self) -> dict[str, object]:
        """The intrusion as JSON (times in s from the epoch)."""
        return {"constraint_id": self.constraint_id, "volume": self.volume,
                "restriction": self.restriction, "t_start_s": self.t_start,
                "t_end_s": self.t_end}


def occupancy(constraints: ConstraintSet, path: TimedPieces) -> list[Occupancy]:
    """Every span of ``path`` inside a volume of the placed ``constraints``, active or not,
    ordered by piece then volume."""
    out: list[Occupancy] = []
    if not len(constraints) or not len(path):
        return out
    for i, ref in constraints.near_pieces(path.a, path.b):
        spans = constraints.volume(ref).spans(path.a[i], path.b[i])
        if not spans:
            continue
        u = np.asarray(spans, float).reshape(-1)
        t = path.times(i, u).reshape(-1, 2)
        for t_in, t_out in t.tolist():
            out.append(Occupancy(ref, i, float(t_in), float(t_out)))
    return out


def intrusions(constraints: ConstraintSet, path: TimedPieces, buffer_s: float = 0.0
               ) -> list[Intrusion]:
    """The times ``path`` is inside an active volume of the placed ``constraints`` (each
    volume's activity widened by ``buffer_s`` on both sides), merged per volume and sorted
    by time. A closed stay ``[t_in, t_out]`` meets an activity ``[s, e)`` when
    ``t_in < e`` and ``t_out >= s``."""
    per: dict[VolumeRef, list[Interval]] = {}
    for occ in occupancy(constraints, path):
        act = constraints.intervals(occ.ref, occ.t_in - buffer_s - 1.0,
                                    occ.t_out + buffer_s + 1.0)
        for s, e in act:
            s, e = s - buffer_s, e + buffer_s
            if occ.t_in < e and occ.t_out >= s:
                per.setdefault(occ.ref, []).append((max(occ.t_in, s), min(occ.t_out, e)))
    out = []
    for ref, spans in per.items():
        c = constraints.constraints[ref[0]]
        for lo, hi in _merge_closed(spans):
            out.append(Intrusion(c.id, ref[1], c.restriction.value, lo, hi))
    return sorted(out, key=lambda x: (x.t_start, x.constraint_id, x.volume))


def _merge_closed(spans: list[Interval]) -> list[Interval]:
    out: list[list[float]] = []
    for lo, hi in sorted(spans):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]
