"""Route shortening for any planner: exact-certified shortcuts of the returned polyline.

What OMPL's ``PathSimplifier`` does for its own planners, done here against the problem's
:class:`~utm_toolkit.geometry.clearance.ClearanceModel` (the exact distances certification
uses), so it applies to grid routes too and can never break a margin. It is the string
pulling of the free space (:func:`utm_toolkit.geometry.freespace.traverse.shorten_on_lattice`,
the same window, rounds and steps) with exact, batched segment checks instead of the lattice
traversal:

1. the take-off and landing columns stay as they are; in ``levels`` airspace the cruise is
   cut into its runs on one level (level changes stay), in a band it is one piece;
2. **string pulling**: from each kept vertex, the farthest later vertex (within a window of
   64) that a straight segment reaches with the margin kept becomes the next one;
3. **corner relaxation**: each interior vertex moves towards the chord of its neighbours,
   as far as both of its segments keep the margin (tried at 1, 1/2, ..., 1/32 of the way;
   odd and even vertices alternately, so each batch of exact checks is independent), for a
   few rounds; then string pulling again.

Where the problem's free space has a lattice (a grid planner prepared it, or OMPL's lattice
validity), most of those checks are decided on it, compiled and vectorised over the
candidate shortcuts, and the exact check runs only on what it leaves open:

- a candidate at one level that is free on that level of the lattice keeps the margin by
  the lattice's guarantee (every point of a free cell's square keeps it);
- in a World made of a grid's columns without a margin (a raw grid), one that crosses no
  cell whose column reaches its altitude keeps the margin of 0 (those cells' squares are the
  obstacles there);
- one that the lattice refuses is refused for certain when a probe point of it (its first
  point deep inside the lattice's restricted cells) is closer to an obstacle than the margin
  (the segment's excess is at most its points');
- the rest get the exact segment check, as without a lattice.

Either way a candidate gets the answer the exact check would give, so the route is the
exact shortening's. The lattice-accepted segments that survive in the route are certified
exactly at the end (one batch); should one fail (a lattice that does not match the model),
the route is shortened again with exact checks only.

Every accepted segment keeps the margin by the model's exact segment excess (``>= 0``) or
the lattice's guarantee, certified exactly as above, so a shortened route keeps every
building's margin whenever the original did. Levels are never
left in ``levels`` airspace (pieces stay on their altitude) and, in a band, every vertex stays
inside it (segments between points of a band stay in it). The work stops at a deadline.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..geometry.clearance import TOL_M
from ..geometry.freespace.traverse import SHORTEN_ROUNDS, SHORTEN_STEPS, SHORTEN_WINDOW

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.clearance import ClearanceModel
    from ..geometry.freespace.lattice import Lattice
    from ..geometry.grid import OccupancyGrid
    from .base import Airspace

#: Later vertices string pulling tests from each vertex (one batch of exact checks).
WINDOW = SHORTEN_WINDOW
#: Relaxation rounds, at most.
ROUNDS = SHORTEN_ROUNDS
#: Fractions of the way to the chord tried per vertex and round.
STEPS = np.array(SHORTEN_STEPS)
#: How far inside the lattice's restricted cells (m) a probe point is taken.
PROBE_DEPTH_M = 2.0


def shorten(points: np.ndarray, model: ClearanceModel, airspace: Airspace,
            deadline: float, lattices: tuple[Lattice, ...] = (),
            columns: tuple[OccupancyGrid, tuple[np.ndarray, ...]] | None = None
            ) -> tuple[np.ndarray, dict[str, Any]]:
    """The shortened route (N, 3) and a summary (``raw_length_m``, ``length_m``, ``ms``,
    ``exact_segments`` checked exactly, ``lattice_segments`` accepted on a lattice,
    ``probed_segments`` refused by a probe point, ``complete``: False when the deadline cut
    it short). ``lattices``: certified lattices of the problem's free space to decide most
    checks on (none: every check exact). ``columns``: a grid and, per level, the cells whose
    obstacles are the World's at that altitude
    (:func:`~utm_toolkit.geometry.freespace.lattice.grid_obstacles`), for a margin of 0: a
    candidate crossing none of them is accepted too."""
    t0 = time.perf_counter()
    pts = _dedupe(np.asarray(points, dtype=float).reshape(-1, 3))
    stats = {"segments": 0, "lattice": 0, "probed": 0}
    raw = _length(pts)
    if len(pts) < 3:
        return pts, {"raw_length_m": raw, "length_m": raw, "ms": 0.0, "exact_segments": 0,
                     "lattice_segments": 0, "probed_segments": 0, "complete": True}
    a, b = _columns(pts)
    head, cruise, tail = pts[:a], pts[a:b + 1], pts[b + 1:]
    # in levels airspace each run on one level is shortened on its own (levels kept)
    pieces = _level_runs(cruise) if airspace.kind == "levels" else [cruise]
    complete = True
    out_pieces = []
    check = _Checker(model, lattices, stats, columns)
    for piece in pieces:
        if len(piece) >= 3:
            piece, done = _shorten_piece(piece, check, deadline)
            complete &= done
        out_pieces.append(piece)
    joined = [head, *out_pieces, tail]
    route = _dedupe(np.vstack([p for p in joined if len(p)]))
    if lattices and not check.survivors_keep(route):
        return shorten(points, model, airspace, deadline)
    route = _collinear(route)
    ms = (time.perf_counter() - t0) * 1e3
    return route, {"raw_length_m": raw, "length_m": _length(route), "ms": ms,
                   "exact_segments": stats["segments"],
                   "lattice_segments": stats["lattice"], "probed_segments": stats["probed"],
                   "complete": bool(complete)}


class _Checker:
    """Whether candidate segments keep the margin: the lattice where it decides, a probe
    point where it proves a refusal, the model's exact check for the rest (module
    docstring)."""

    def __init__(self, model: ClearanceModel, lattices: tuple[Lattice, ...],
                 stats: dict[str, int],
                 columns: tuple[OccupancyGrid, tuple[np.ndarray, ...]] | None = None) -> None:
        self.model = model
        self.lattices = lattices
        self.stats = stats
        self.levels: dict[float, tuple[Any, ...] | None] = {}
        self.columns: dict[float, tuple[Any, ...]] = {}
        if columns is not None:
            g, masks = columns
            ox, oy = float(g.origin[0]), float(g.origin[1])
            self.columns = {float(h): (m, ox, oy, float(g.resolution))
                            for h, m in zip(g.levels, masks, strict=True)}
        self.accepted: set[tuple[float, ...]] = set()
        # groups whose margin a point's distance can prove broken (see _sure_blocked): a
        # margin above the tolerance, or obstacles whose segment clearance is signed like
        # their points' distance (analytic boxes)
        self.probe_groups = [(w, m) for w, m, _ in model.groups
                             if m - TOL_M > 1e-6 or all(b.analytic_box for b in w.buildings)]

    def _level(self, z: float) -> tuple[Any, ...] | None:
        """(blocked, ox, oy, res) of the first lattice with a level at ``z``."""
        if z not in self.levels:
            from ..geometry.freespace.lattice import GROUND_TOL_M

            self.levels[z] = None
            for lat in self.lattices:
                for L, h in enumerate(lat.levels):
                    if abs(h - z) <= GROUND_TOL_M:
                        ox, oy = lat.origin
                        self.levels[z] = (lat.blocked[L], ox, oy, lat.resolution)
                        break
                if self.levels[z] is not None:
                    break
        return self.levels[z]

    @staticmethod
    def _at_levels(A: np.ndarray, B: np.ndarray, among: np.ndarray
                   ) -> list[tuple[float, np.ndarray]]:
        """The rows of ``among`` (a bool mask) whose segment is horizontal, by altitude."""
        z0 = A[0, 2] if len(A) else 0.0
        if (A[:, 2] == z0).all() and (B[:, 2] == z0).all():  # a batch at one level
            return [(float(z0), np.flatnonzero(among))]
        flat = among & (np.abs(A[:, 2] - B[:, 2]) <= 1e-9)
        return [(z, np.flatnonzero(flat & (A[:, 2] == z)))
                for z in np.unique(A[flat, 2]).tolist()]

    def free(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Which segments the lattice accepts (at one of its levels, free there): they keep
        the margin by its guarantee. All False without a lattice."""
        out = np.zeros(len(A), dtype=bool)
        if not self.lattices:
            return out
        from ..geometry.freespace.traverse import pairs_free

        for z, idx in self._at_levels(A, B, ~out):
            lv = self._level(z)
            if lv is None or not len(idx):
                continue
            blocked, ox, oy, res = lv
            a, b = np.ascontiguousarray(A[idx]), np.ascontiguousarray(B[idx])
            free = pairs_free(blocked, ox, oy, res, a, b)
            col = self.columns.get(z)
            if col is not None and not free.all():
                rest = np.flatnonzero(~free)
                mask, cx, cy, cres = col
                free[rest] = pairs_free(mask, cx, cy, cres, a[rest], b[rest])
            out[idx[free]] = True
            for p, q in zip(a[free].tolist(), b[free].tolist(), strict=True):
                self.accepted.add((*p, *q))
        self.stats["lattice"] += int(out.sum())
        return out

    def ok(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        """Which segments keep the margin: what the exact check says, decided on the
        lattice and by probe points where they can."""
        out = self.free(A, B)
        open_ = ~out
        if self.columns and open_.any():
            self._inside_columns(A, B, open_)
        if self.lattices and self.probe_groups and open_.any():
            for z, idx in self._at_levels(A, B, open_):
                lv = self._level(z)
                if lv is not None and len(idx):
                    self._probe(idx, A, B, open_, *lv)
        todo = np.flatnonzero(open_)
        if len(todo):
            self.stats["segments"] += len(todo)
            out[todo] = self.model.segments_keep(A[todo], B[todo], TOL_M)
        return out

    def _probe(self, ref: np.ndarray, A: np.ndarray, B: np.ndarray, open_: np.ndarray,
               blocked: np.ndarray, ox: float, oy: float, res: float) -> None:
        """Close the refused candidates ``ref`` that a point of theirs proves blocked: their
        first point deep inside the lattice's restricted cells (:data:`PROBE_DEPTH_M` from
        the region's edge), where an obstacle within the margin is likely."""
        from ..geometry.freespace.traverse import probe_points

        a, b = np.ascontiguousarray(A[ref]), np.ascontiguousarray(B[ref])
        depth = max(1, math.ceil(PROBE_DEPTH_M / res))
        t = probe_points(blocked, ox, oy, res, a, b, depth)
        (s,) = np.nonzero(t >= 0)
        if not len(s):
            return
        P = a[s] + t[s, None] * (b[s] - a[s])
        sure = s[self._sure_blocked(P)]
        open_[ref[sure]] = False
        self.stats["probed"] += len(sure)

    def _inside_columns(self, A: np.ndarray, B: np.ndarray, open_: np.ndarray) -> None:
        """Close the open candidates at a level of :attr:`columns` that a point of theirs
        inside a column's cell, off its border, proves to enter an obstacle (its clearance
        is then below 0 by that point's depth)."""
        from ..geometry.freespace.traverse import probe_points

        for z, ref in self._at_levels(A, B, open_):
            col = self.columns.get(z)
            if col is None or not len(ref):
                continue
            mask, ox, oy, res = col
            a, b = np.ascontiguousarray(A[ref]), np.ascontiguousarray(B[ref])
            t = probe_points(mask, ox, oy, res, a, b, 0)
            (s,) = np.nonzero(t >= 0)
            P = a[s, :2] + t[s, None] * (b[s, :2] - a[s, :2])
            u = (P - (ox, oy)) / res
            frac = u - np.floor(u)
            depth = np.minimum(frac, 1.0 - frac).min(axis=1) * res
            sure = s[depth > TOL_M + 1e-6]
            open_[ref[sure]] = False
            self.stats["probed"] += len(sure)

    def _sure_blocked(self, P: np.ndarray) -> np.ndarray:
        """Points whose exact distance to a group is below its margin (less the tolerance,
        with room for rounding): a segment through one does not keep the margin (its
        clearance is at most the point's signed distance, and at most 0 through any
        obstacle)."""
        sure = np.zeros(len(P), dtype=bool)
        for w, m in self.probe_groups:
            sure |= np.asarray(w.distance(P)) < m - TOL_M - 1e-6
        return sure

    def survivors_keep(self, route: np.ndarray) -> bool:
        """Whether the lattice-accepted segments left in ``route`` keep the margin exactly."""
        if not self.accepted:
            return True
        R = route.tolist()
        idx = [k for k in range(len(R) - 1) if (*R[k], *R[k + 1]) in self.accepted]
        if not idx:
            return True
        k = np.asarray(idx)
        return bool(self.model.segments_keep(route[k], route[k + 1], TOL_M).all())


def _shorten_piece(P: np.ndarray, check: _Checker, deadline: float
                   ) -> tuple[np.ndarray, bool]:
    P = _pull(P, check, deadline)
    for _ in range(ROUNDS):
        if time.perf_counter() > deadline:
            return P, False
        before = _length(P)
        P = _relax(P, check)
        P = _pull(P, check, deadline)
        if before - _length(P) < 1e-4 * max(before, 1.0):
            break
    return P, time.perf_counter() <= deadline


def _pull(P: np.ndarray, check: _Checker, deadline: float) -> np.ndarray:
    """Greedy string pulling: keep the farthest certified vertex from each kept one."""
    n = len(P)
    keep = [0]
    i = 0
    while i < n - 1:
        j_hi = min(n - 1, i + WINDOW)
        j = i + 1  # the original segment is certified already
        if j_hi >= i + 2 and time.perf_counter() <= deadline:
            cand = np.arange(i + 2, j_hi + 1)
            A = np.repeat(P[i:i + 1], len(cand), 0)
            free = check.free(A, P[cand])
            if free.any():  # only farther candidates can change the answer
                j = int(cand[np.flatnonzero(free)[-1]])
                cand = cand[cand > j]
            if len(cand):
                ok = check.ok(A[:len(cand)], P[cand])
                if ok.any():
                    j = int(cand[np.flatnonzero(ok)[-1]])
        keep.append(j)
        i = j
    return P[keep]


def _relax(P: np.ndarray, check: _Checker) -> np.ndarray:
    """Move interior vertices towards their neighbours' chord while both segments keep the
    margin; odd then even vertices, each set in one batch of exact checks."""
    P = P.copy()
    ns = len(STEPS)
    for parity in (1, 2):
        idx = np.arange(parity, len(P) - 1, 2)
        if len(idx) == 0:
            continue
        a, b, c = P[idx - 1], P[idx], P[idx + 1]
        ac = c - a
        denom = np.maximum((ac * ac).sum(axis=1), 1e-18)
        t = np.clip(((b - a) * ac).sum(axis=1) / denom, 0.0, 1.0)
        q = a + t[:, None] * ac  # the chord's point nearest the vertex
        cand = b[:, None, :] + STEPS[None, :, None] * (q - b)[:, None, :]  # (k, ns, 3)
        flat = cand.reshape(-1, 3)
        A = np.repeat(a, ns, 0)
        C = np.repeat(c, ns, 0)
        # a step the lattice accepts settles its vertex: only larger steps need checks
        ok = (check.free(A, flat) & check.free(flat, C)).reshape(-1, ns)
        first = np.where(ok.any(axis=1), ok.argmax(axis=1), ns)
        need = (np.arange(ns)[None, :] < first[:, None]).reshape(-1)
        if need.any():
            ok.reshape(-1)[need] = check.ok(A[need], flat[need]) & check.ok(flat[need], C[need])
        for k, v in enumerate(idx):
            hit = np.flatnonzero(ok[k])
            if len(hit):
                P[v] = cand[k, hit[0]]  # the largest step that keeps the margin
    return P


def _columns(P: np.ndarray) -> tuple[int, int]:
    """Indices of the first and last cruise vertex: the vertical take-off chain from P[0]
    and landing chain into P[-1] are left alone."""
    a = 0
    while a + 1 < len(P) and np.allclose(P[a + 1, :2], P[0, :2]) and P[a + 1, 2] > P[a, 2]:
        a += 1
    b = len(P) - 1
    while b - 1 > a and np.allclose(P[b - 1, :2], P[-1, :2]) and P[b - 1, 2] > P[b, 2]:
        b -= 1
    return a, b


def _level_runs(P: np.ndarray) -> list[np.ndarray]:
    """Maximal runs of consecutive vertices at one altitude; a run's last vertex and the
    next run's first are joined by the (kept) level-change segment."""
    runs = []
    start = 0
    for i in range(1, len(P) + 1):
        if i == len(P) or abs(P[i, 2] - P[start, 2]) > 1e-6:
            runs.append(P[start:i])
            start = i
    return runs


def _dedupe(P: np.ndarray) -> np.ndarray:
    if len(P) < 2:
        return P
    keep = np.r_[True, np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9]
    return P[keep]


def _collinear(P: np.ndarray) -> np.ndarray:
    """Drop interior vertices of straight runs (the length is unchanged)."""
    if len(P) < 3:
        return P
    keep = [0]
    Q = P.tolist()
    for i in range(1, len(P) - 1):
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = Q[keep[-1]], Q[i], Q[i + 1]
        u0, u1, u2 = b0 - a0, b1 - a1, b2 - a2
        v0, v1, v2 = c0 - b0, c1 - b1, c2 - b2
        cr = math.sqrt((u1 * v2 - u2 * v1) ** 2 + (u2 * v0 - u0 * v2) ** 2
                       + (u0 * v1 - u1 * v0) ** 2)
        scale = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2) * math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        if cr <= 1e-9 * max(1.0, scale) and u0 * v0 + u1 * v1 + u2 * v2 > 0:
            continue
        keep.append(i)
    keep.append(len(P) - 1)
    return P[keep]


def _length(P: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0
