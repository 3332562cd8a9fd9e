"""Reservations: the intent pieces of accepted flights, indexed in space-time, and the
questions strategic deconfliction asks them (F3548's way: a new intent must not intersect
the accepted ones).

The test is the planning conflict of :mod:`._intent_kernels` (time overlap, altitude overlap,
tracks within twice the outline's reach): conservative against F3548's intersection, so an
intent free of conflicts is disjoint from every accepted one at any precision, and the
drones of disjoint intents keep ``2 b_h`` horizontally or ``2 b_v`` vertically (at least the
separation plus both tracking allowances).
"""

from __future__ import annotations

import numpy as np

from .pieces import IntentShape
from .separation import SpaceTimeIndex

#: The search avoids departures within this (s) of a conflicting one, so the exact check of
#: its result never disagrees by round-off.
SEARCH_PAD_S = 1e-4

#: log2 of the bucket table: at first, and at most. The table doubles when its entries
#: outnumber its buckets by :data:`LOAD`, so a day of traffic's chains stay short.
TABLE_BITS = (20, 25)
LOAD = 2


class Reservations:
    """Accepted flights' intent pieces (``(m, 8)`` arrays of :mod:`.pieces`) with a
    space-time index.

    Parameters
    ----------
    shape
        The buffers and piece sizes every intent is made with.
    """

    def __init__(self, shape: IntentShape) -> None:
        self.shape = shape
        self.R = float(shape.reach)
        self.bv = float(shape.buffer_v)
        # buckets about one piece's volume: its reach around a chunk, its height, a time chunk
        self._cells = (max(2.0 * self.R + shape.chunk_h, 10.0), max(2.0 * self.bv, 5.0), 30.0)
        self.index = SpaceTimeIndex(*self._cells, TABLE_BITS[0])
        self.S = np.empty((1 << 14, 8))
        self.owner = np.empty(1 << 14, dtype=np.int64)
        self.n = 0

    def __len__(self) -> int:
        return self.n

    def _grow(self, need: int) -> None:
        cap = len(self.owner)
        while cap < need:
            cap *= 2
        S = np.empty((cap, 8))
        S[: self.n] = self.S[: self.n]
        owner = np.empty(cap, dtype=np.int64)
        owner[: self.n] = self.owner[: self.n]
        self.S, self.owner = S, owner

    def _stamp(self) -> np.ndarray:
        idx = self.index
        if len(idx.stamp) < self.n:
            idx.stamp = np.full(2 * self.n, -1, dtype=np.int64)
        return idx.stamp

    def add(self, pieces: np.ndarray, owner: int) -> None:
        """Reserve one accepted flight's pieces (absolute times)."""
        from ._intent_kernels import piece_boxes

        m = len(pieces)
        if m == 0:
            return
        if self.n + m > len(self.owner):
            self._grow(self.n + m)
        self.S[self.n:self.n + m] = pieces
        self.owner[self.n:self.n + m] = owner
        lo, hi = piece_boxes(np.ascontiguousarray(pieces, dtype=float), self.R, self.bv)
        self.index.insert(lo, hi, np.arange(self.n, self.n + m))
        self.n += m
        bits = self.index.mask.bit_length()
        if self.index.n_ent > LOAD * (self.index.mask + 1) and bits < TABLE_BITS[1]:
            self._rehash(bits + 1)

    def _rehash(self, bits: int) -> None:
        """The index rebuilt with a table of ``2**bits`` buckets (the same entries)."""
        from ._intent_kernels import piece_boxes

        old = self.index
        new = SpaceTimeIndex(*self._cells, bits)
        new.stamp = old.stamp
        new.run = old.run
        new.nxt = np.empty(max(old.n_ent, 1 << 16), dtype=np.int64)
        new.ent = np.empty_like(new.nxt)
        self.index = None  # type: ignore[assignment]
        del old
        lo, hi = piece_boxes(self.S[: self.n], self.R, self.bv)
        new.insert(lo, hi, np.arange(self.n))
        self.index = new

    def conflicts(self, pieces: np.ndarray, pad_s: float = 0.0) -> int:
        """Owner of a reserved piece that one of ``pieces`` (absolute times) conflicts with
        (time spans overlapping by more than ``-pad_s``), or -1."""
        from ._intent_kernels import first_conflict

        if self.n == 0 or len(pieces) == 0:
            return -1
        idx = self.index
        stamp = self._stamp()
        _, j, idx.run = first_conflict(np.ascontiguousarray(pieces, dtype=float), self.S,
                                       idx.head, idx.nxt, idx.ent, idx.cell, idx.zcell,
                                       idx.tcell, idx.mask, stamp, idx.run + 1, self.R,
                                       self.bv, float(pad_s))
        return -1 if j < 0 else int(self.owner[j])

    def bad_departures(self, pieces: np.ndarray, tau_lo: float, tau_hi: float) -> np.ndarray:
        """Closed intervals (k, 2) of departures in ``[tau_lo, tau_hi]`` at which a move
        (its pieces relative to the departure) would conflict, padded by
        :data:`SEARCH_PAD_S`."""
        from ._intent_kernels import bad_departures

        if self.n == 0 or len(pieces) == 0:
            return np.zeros((0, 2))
        idx = self.index
        stamp = self._stamp()
        out, idx.run = bad_departures(np.ascontiguousarray(pieces, dtype=float),
                                      float(tau_lo), float(tau_hi), self.S, idx.head, idx.nxt,
                                      idx.ent, idx.cell, idx.zcell, idx.tcell, idx.mask,
                                      stamp, idx.run + 1, self.R, self.bv, SEARCH_PAD_S)
        return out  # type: ignore[no-any-return]

    def unsafe_at(self, point: np.ndarray, t_lo: float, t_hi: float) -> np.ndarray:
        """Closed intervals (k, 2) of times in ``[t_lo, t_hi]`` when a drone at rest at
        ``point`` (m) would conflict (its rest piece's volume meets a reserved one)."""
        x, y, z = (float(v) for v in np.asarray(point, dtype=float).reshape(3))
        rest = np.array([[x, y, x, y, z, z, 0.0, 0.0]])
        return self.bad_departures(rest, t_lo, t_hi)
