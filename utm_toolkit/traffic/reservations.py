"""Reservations: the 4D pieces of accepted flights, indexed in space-time, and the exact
questions the space-time search asks them."""

from __future__ import annotations

import numpy as np

from ._sep_kernels import TOL_M
from .separation import SpaceTimeIndex, index_params, piece_boxes

#: The search treats drones closer than H + this (m) horizontally as in conflict: a hair of
#: conservatism so the exact check of the result never disagrees by round-off.
SEARCH_GROW_M = 1e-3
#: Departure times within this (s) of a conflicting one are avoided, for the same reason.
SEARCH_PAD_S = 1e-4


class Reservations:
    """Accepted flights' pieces (``P0 -> P1`` over ``[T0, T1]``) with a space-time index.

    Parameters
    ----------
    h_m, v_m
        The separation (m) the reservations protect.
    """

    def __init__(self, h_m: float, v_m: float) -> None:
        self.H = float(h_m)
        self.V = float(v_m)
        cell, zcell, tcell = index_params(self.H, self.V)
        self.index = SpaceTimeIndex(cell, zcell, tcell, 20)
        cap = 1 << 14
        self.P0 = np.empty((cap, 3))
        self.P1 = np.empty((cap, 3))
        self.T0 = np.empty(cap)
        self.T1 = np.empty(cap)
        self.owner = np.empty(cap, dtype=np.int64)
        self.n = 0
        #: search thresholds: H grown a hair, V shrunk by the check's tolerance (levels are
        #: exactly V apart and must stay compatible)
        self.h_search = self.H + SEARCH_GROW_M
        self.v_search = self.V - TOL_M

    def widened(self, h_m: float, v_m: float) -> Reservations:
        """The same reservations asked about a larger separation ``(h_m, v_m)`` (a view:
        use it before the next :meth:`add`)."""
        import copy

        out = copy.copy(self)
        out.H, out.V = float(h_m), float(v_m)
        out.h_search = out.H + SEARCH_GROW_M
        out.v_search = out.V - TOL_M
        return out

    def _grow(self, need: int) -> None:
        cap = len(self.T0)
        while cap < need:
            cap *= 2
        for name in ("P0", "P1", "T0", "T1", "owner"):
            old = getattr(self, name)
            new = np.empty((cap,) + old.shape[1:], dtype=old.dtype)
            new[: self.n] = old[: self.n]
            setattr(self, name, new)

    def add(self, t: np.ndarray, p: np.ndarray, owner: int) -> None:
        """Reserve the pieces of one flight's rows ``t`` (n,) s, ``p`` (n, 3) m."""
        m = len(t) - 1
        if m <= 0:
            return
        if self.n + m > len(self.T0):
            self._grow(self.n + m)
        s = slice(self.n, self.n + m)
        self.P0[s] = p[:-1]
        self.P1[s] = p[1:]
        self.T0[s] = t[:-1]
        self.T1[s] = t[1:]
        self.owner[s] = owner
        lo, hi = piece_boxes(p[:-1], p[1:], t[:-1], t[1:])
        self.index.insert(lo, hi, np.arange(self.n, self.n + m))
        self.n += m

    def near(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Reserved pieces whose boxes may come within (H, V) of the box ``lo``/``hi``
        (x, y, z, t)."""
        g = np.array([self.H, self.H, self.V, 0.0])
        return self.index.query(np.asarray(lo) - g, np.asarray(hi) + g)

    # ------------------------------------------------------------------ exact questions
    def conflicts(self, t: np.ndarray, p: np.ndarray) -> int:
        """Index of a reserved piece that a flight with rows ``t`` (n,) s, ``p`` (n, 3) m
        loses separation with (the exact check, H - TOL and V - TOL), or -1."""
        from ._sep_kernels import check_against

        if self.n == 0 or len(t) < 2:
            return -1
        P0 = np.ascontiguousarray(p[:-1], dtype=float)
        P1 = np.ascontiguousarray(p[1:], dtype=float)
        T0 = np.ascontiguousarray(t[:-1], dtype=float)
        T1 = np.ascontiguousarray(t[1:], dtype=float)
        lo, hi = piece_boxes(P0, P1, T0, T1, self.H, self.V)
        idx = self.index
        if len(idx.stamp) < self.n:
            idx.stamp = np.full(2 * self.n, -1, dtype=np.int64)
        _, j, idx.run = check_against(P0, P1, T0, T1, lo, hi, self.P0, self.P1, self.T0,
                                      self.T1, idx.head, idx.nxt, idx.ent, idx.cell,
                                      idx.zcell, idx.tcell, idx.mask, idx.stamp, idx.run + 1,
                                      self.H - TOL_M, self.V - TOL_M)
        return int(j)

    def unsafe_at(self, point: np.ndarray, t_lo: float, t_hi: float) -> np.ndarray:
        """Closed intervals (k, 2) of times in ``[t_lo, t_hi]`` when a drone at rest at
        ``point`` would conflict (search thresholds)."""
        from ._sipp_kernels import move_bad_intervals

        z = np.zeros((1, 3))
        P = np.asarray(point, dtype=float).reshape(1, 3)
        zero = np.zeros(1)
        if self.n == 0:
            return np.zeros((0, 2))
        lo = np.array([P[0, 0], P[0, 1], P[0, 2], t_lo])
        hi = np.array([P[0, 0], P[0, 1], P[0, 2], t_hi])
        cand = self.near(lo, hi)
        return move_bad_intervals(P, z, zero, zero, cand, self.P0, self.P1, self.T0, self.T1,
                                  self.h_search, self.v_search, t_lo, t_hi, SEARCH_PAD_S)

    def bad_departures(self, pieces: tuple, tau_lo: float, tau_hi: float) -> np.ndarray:
        """Closed intervals (k, 2) of departures in ``[tau_lo, tau_hi]`` at which a move
        (relative pieces ``(P0, U, s0, s1)``) would conflict (search thresholds)."""
        from ._sipp_kernels import move_bad_intervals

        if self.n == 0:
            return np.zeros((0, 2))
        P0, U, s0, s1 = pieces
        P1 = P0 + U * (s1 - s0)[:, None]
        lo = np.empty(4)
        hi = np.empty(4)
        lo[:3] = np.minimum(P0, P1).min(axis=0)
        hi[:3] = np.maximum(P0, P1).max(axis=0)
        lo[3] = tau_lo + s0[0]
        hi[3] = tau_hi + s1[-1]
        cand = self.near(lo, hi)
        if len(cand) == 0:
            return np.zeros((0, 2))
        return move_bad_intervals(P0, U, s0, s1, cand, self.P0, self.P1, self.T0, self.T1,
                                  self.h_search, self.v_search, tau_lo, tau_hi, SEARCH_PAD_S)
