"""Exact loss-of-separation detection on piecewise-linear 4D trajectories.

The "Separation" contract: two airborne drones lose separation when, at the same instant,
their horizontal distance is < H and their vertical distance is < V. A flight is airborne
over the closed interval from its first row to its last. For every pair of pieces
(consecutive rows of one flight) whose times overlap, the offset between the drones is
linear in time, so the set of instants with ``|dh| < H`` is an open interval given by a
quadratic's roots and the set with ``|dz| < V`` an open interval given by a linear function;
the pieces are in loss of separation exactly where both meet the closed common time
(:func:`._sep_kernels.los_interval`).

A space-time hash index (:class:`SpaceTimeIndex`) keeps this from costing all ``N^2`` piece
pairs: a piece is only tested against the pieces registered in the (x, y, z, t) buckets its
box, grown by (H, H, V), touches.

Counting (``metrics.json``): ``conflict_pairs`` is the number of flight pairs that lose
separation at least once; ``los_events`` the number of maximal time intervals of loss of
separation summed over those pairs (intervals of consecutive pieces that touch are one
event; a single shared instant, like a landing and a take-off on one pad at the same time,
is an event too). Distances within :data:`TOL_M` of H or V count as separated."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ._sep_kernels import TOL_M

__all__ = ["TOL_M", "ConflictReport", "SpaceTimeIndex", "Trajectories", "check_separation",
           "detect_conflicts"]


def check_separation(h_m: float, v_m: float) -> tuple[float, float]:
    """Validated ``(H, V)`` (m).

    Raises
    ------
    InputError
        When either is not a finite number > 0.
    """
    out = []
    for name, v in (("horizontal separation H", h_m), ("vertical separation V", v_m)):
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise InputError(f"{name} {v!r} is not a number of metres") from None
        if not math.isfinite(f) or f <= 0:
            raise InputError(f"{name} {v!r} must be a finite number of metres > 0")
        out.append(f)
    return out[0], out[1]


@dataclass(frozen=True, eq=False)
class Trajectories:
    """4D trajectories of many flights (rows ``flight_id, t, x, y, z``).

    ``t`` (n,) s and ``xyz`` (n, 3) m, grouped by flight: flight ``k`` owns rows
    ``offsets[k]:offsets[k + 1]``, times non-decreasing within it.
    """

    flight_ids: tuple[str, ...]
    offsets: np.ndarray
    t: np.ndarray
    xyz: np.ndarray

    @staticmethod
    def from_rows(rows: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> Trajectories:
        """From ``{flight_id: (t (n,), xyz (n, 3))}``, in the mapping's order.

        Raises
        ------
        InputError
            A flight with fewer than two rows, decreasing times or non-finite values.
        """
        ids = tuple(str(k) for k in rows)
        ts, ps, offs = [], [], [0]
        for fid, (t, p) in rows.items():
            t = np.asarray(t, dtype=float).reshape(-1)
            p = np.asarray(p, dtype=float).reshape(-1, 3)
            if len(t) != len(p) or len(t) < 2:
                raise InputError(f"trajectory of flight {fid!r}: needs at least two rows "
                                 f"with one position each, got {len(t)} times, {len(p)} rows")
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
                raise InputError(f"trajectory of flight {fid!r} has a NaN or infinite value")
            if np.any(np.diff(t) < 0):
                k = int(np.argmax(np.diff(t) < 0)) + 1
                raise InputError(f"trajectory of flight {fid!r}: row {k} goes back in time "
                                 f"({t[k]:g} s after {t[k - 1]:g} s)")
            ts.append(t)
            ps.append(p)
            offs.append(offs[-1] + len(t))
        t_all = np.concatenate(ts) if ts else np.zeros(0)
        p_all = np.concatenate(ps) if ps else np.zeros((0, 3))
        return Trajectories(ids, np.asarray(offs, dtype=np.int64), t_all, p_all)

    def __len__(self) -> int:
        return len(self.flight_ids)

    def rows_of(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Flight ``k``'s rows: times (n,) s and positions (n, 3) m (views, not copies)."""
        a, b = int(self.offsets[k]), int(self.offsets[k + 1])
        return self.t[a:b], self.xyz[a:b]

    def pieces(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(P0, P1, T0, T1, flight)``: every piece (consecutive rows of one flight)."""
        n = len(self.t)
        first = np.zeros(n, dtype=bool)
        first[self.offsets[:-1]] = True
        nxt = np.flatnonzero(~first)  # rows that end a piece
        prv = nxt - 1
        flight = np.repeat(np.arange(len(self.flight_ids)), np.diff(self.offsets))
        return (self.xyz[prv], self.xyz[nxt], self.t[prv], self.t[nxt], flight[nxt])


class SpaceTimeIndex:
    """A hash index of 4D boxes (x, y, z, t): insert pieces, query candidates near a box.

    Parameters
    ----------
    cell_m, zcell_m, tcell_s
        Bucket sizes (m, m, s). Boxes grown by the separation touch few buckets when these
        are about 2 H, V and a few tens of seconds.
    table_bits
        log2 of the bucket table size.
    """

    def __init__(self, cell_m: float, zcell_m: float, tcell_s: float,
                 table_bits: int = 20) -> None:
        self.cell = float(cell_m)
        self.zcell = float(zcell_m)
        self.tcell = float(tcell_s)
        self.mask = (1 << table_bits) - 1
        self.head = np.full(1 << table_bits, -1, dtype=np.int64)
        self.nxt = np.empty(1 << 16, dtype=np.int64)
        self.ent = np.empty(1 << 16, dtype=np.int64)
        self.n_ent = 0
        self.stamp = np.full(1 << 12, -1, dtype=np.int64)
        self.run = 0
        self._out = np.empty(4096, dtype=np.int64)

    def insert(self, lo: np.ndarray, hi: np.ndarray, ids: np.ndarray) -> None:
        """Register boxes ``lo``/``hi`` (n, 4) under ``ids`` (n,) (non-negative ints)."""
        from ._sep_kernels import index_insert

        lo = np.ascontiguousarray(lo, dtype=np.float64).reshape(-1, 4)
        hi = np.ascontiguousarray(hi, dtype=np.float64).reshape(-1, 4)
        ids = np.ascontiguousarray(ids, dtype=np.int64).reshape(-1)
        if len(ids) and int(ids.max()) >= len(self.stamp):
            grow = np.full(max(2 * len(self.stamp), int(ids.max()) + 1), -1, dtype=np.int64)
            grow[: len(self.stamp)] = self.stamp
            self.stamp = grow
        done = 0
        while True:
            self.n_ent, k = index_insert(self.head, self.nxt, self.ent, self.n_ent,
                                         lo[done:], hi[done:], self.cell, self.zcell,
                                         self.tcell, ids[done:], self.mask)
            done += k
            if done >= len(ids):
                return
            cap = 2 * len(self.nxt)
            for name in ("nxt", "ent"):
                arr = np.empty(cap, dtype=np.int64)
                arr[: self.n_ent] = getattr(self, name)[: self.n_ent]
                setattr(self, name, arr)

    def query(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Ids registered in a bucket the box ``lo``/``hi`` (4,) touches, each once."""
        from ._sep_kernels import index_query

        lo = np.asarray(lo, dtype=np.float64)
        hi = np.asarray(hi, dtype=np.float64)
        while True:
            self.run += 1
            n = index_query(self.head, self.nxt, self.ent, lo, hi, self.cell, self.zcell,
                            self.tcell, self.mask, self.stamp, self.run, self._out)
            if n >= 0:
                return self._out[:n].copy()
            self._out = np.empty(2 * (-n), dtype=np.int64)


def piece_boxes(P0: np.ndarray, P1: np.ndarray, T0: np.ndarray, T1: np.ndarray,
                grow_h: float = 0.0, grow_v: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Space-time boxes ``(lo, hi)`` (n, 4) of pieces, grown by ``grow_h``/``grow_v`` m."""
    g = np.array([grow_h, grow_h, grow_v, 0.0])
    lo = np.column_stack([np.minimum(P0, P1), T0]) - g
    hi = np.column_stack([np.maximum(P0, P1), T1]) + g
    return lo, hi


def index_params(h_m: float, v_m: float) -> tuple[float, float, float]:
    """Bucket sizes (m, m, s) used for separation H, V."""
    return max(2.0 * h_m, 20.0), max(v_m, 5.0), 20.0


@dataclass(frozen=True)
class ConflictReport:
    """Losses of separation among a set of trajectories.

    ``pairs`` maps ``(flight_a, flight_b)`` to its events ``((t_start, t_end), ...)`` (s).
    ``min_separation_m`` is the smallest horizontal distance (m) seen between two drones at
    an instant when they were vertically within V (None when no two drones came within the
    index's reach, about 2 H).
    """

    h_m: float
    v_m: float
    pairs: Mapping[tuple[str, str], tuple[tuple[float, float], ...]] = field(
        default_factory=dict)
    min_separation_m: float | None = None
    piece_pairs_tested: int = 0

    @property
    def conflict_pairs(self) -> int:
        """The number of flight pairs that lost separation."""
        return len(self.pairs)

    @property
    def los_events(self) -> int:
        """The number of loss-of-separation events, over every pair."""
        return sum(len(v) for v in self.pairs.values())

    def flights_in_conflict(self) -> set[str]:
        """Ids of the flights in at least one conflicting pair."""
        return {f for pair in self.pairs for f in pair}

    def to_json(self) -> dict[str, Any]:
        """The report as a JSON object: separation (m), counts, minimum separation (m) and each
        pair's events (s), pairs sorted."""
        return {
            "separation_h_m": self.h_m, "separation_v_m": self.v_m,
            "conflict_pairs": self.conflict_pairs, "los_events": self.los_events,
            "min_separation_m": self.min_separation_m,
            "pairs": [{"flights": list(k), "events": [list(e) for e in v]}
                      for k, v in sorted(self.pairs.items())],
        }


def merge_events(intervals: Sequence[tuple[float, float]], gap_s: float = 1e-9
                 ) -> tuple[tuple[float, float], ...]:
    """Maximal intervals of a union of closed intervals (touching ones merge)."""
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1] + gap_s:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return tuple((a, b) for a, b in out)


def _split(P0: np.ndarray, P1: np.ndarray, T0: np.ndarray, T1: np.ndarray, fl: np.ndarray,
           max_m: float, max_s: float) -> tuple[np.ndarray, ...]:
    """The pieces cut into equal parts of at most ``max_m`` of travel and ``max_s``."""
    d = np.linalg.norm(P1 - P0, axis=1)
    k = np.maximum(1, np.ceil(np.maximum(d / max_m, (T1 - T0) / max_s))).astype(np.int64)
    if np.all(k == 1):
        return P0, P1, T0, T1, fl
    i = np.repeat(np.arange(len(k)), k)
    start = np.concatenate([[0], np.cumsum(k)[:-1]])
    j = np.arange(len(i)) - start[i]
    f0 = (j / k[i])[:, None]
    f1 = ((j + 1) / k[i])[:, None]
    dP = P1[i] - P0[i]
    dT = (T1 - T0)[i]
    q0 = P0[i] + f0 * dP
    q1 = np.where(j[:, None] == k[i, None] - 1, P1[i], P0[i] + f1 * dP)
    s0 = T0[i] + f0[:, 0] * dT
    s1 = np.where(j == k[i] - 1, T1[i], T0[i] + f1[:, 0] * dT)
    return q0, q1, s0, s1, fl[i]


def detect_conflicts(traj: Trajectories, h_m: float, v_m: float) -> ConflictReport:
    """Every loss of separation between flights of ``traj``, exact (see the module doc).

    Raises
    ------
    InputError
        When H or V is not a number > 0.
    """
    from ._sep_kernels import detect_pairs

    H, V = check_separation(h_m, v_m)
    P0, P1, T0, T1, fl = traj.pieces()
    if len(P0) == 0:
        return ConflictReport(H, V)
    cell, zcell, tcell = index_params(H, V)
    # long pieces (a cruise row spans hundreds of metres) split into parts of at most one
    # bucket in time and space: the same trajectory, far fewer candidates per query
    P0, P1, T0, T1, fl = _split(P0, P1, T0, T1, fl, cell / 2.0, tcell / 2.0)
    n_buckets_bits = int(min(24, max(16, math.ceil(math.log2(max(len(P0), 1) * 4)))))
    idx = SpaceTimeIndex(cell, zcell, tcell, n_buckets_bits)
    lo, hi = piece_boxes(P0, P1, T0, T1)
    idx.insert(lo, hi, np.arange(len(P0)))
    qlo, qhi = piece_boxes(P0, P1, T0, T1, H, V)
    P0c, P1c = np.ascontiguousarray(P0), np.ascontiguousarray(P1)
    a, b, tl, th, best = detect_pairs(
        P0c, P1c, np.ascontiguousarray(T0), np.ascontiguousarray(T1),
        np.ascontiguousarray(fl, dtype=np.int64), np.ascontiguousarray(qlo),
        np.ascontiguousarray(qhi), idx.head, idx.nxt, idx.ent, cell, zcell, tcell, idx.mask,
        H - TOL_M, V - TOL_M, V - TOL_M)
    events: dict[tuple[str, str], list[tuple[float, float]]] = {}
    for i, j, lo_t, hi_t in zip(a.tolist(), b.tolist(), tl.tolist(), th.tolist(),
                                strict=True):
        key = (traj.flight_ids[int(fl[i])], traj.flight_ids[int(fl[j])])
        events.setdefault(key, []).append((lo_t, hi_t))
    pairs = {k: merge_events(v) for k, v in events.items()}
    return ConflictReport(H, V, pairs, None if math.isinf(best) else float(best))
