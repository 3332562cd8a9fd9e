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

Every accepted segment is checked by the model's exact segment excess (``>= 0``), so a
shortened route keeps every building's margin whenever the original did. Levels are never
left in ``levels`` airspace (pieces stay on their altitude) and, in a band, every vertex stays
inside it (segments between points of a band stay in it). The work stops at a deadline.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from ..geometry.clearance import TOL_M
from ..geometry.freespace.traverse import SHORTEN_ROUNDS, SHORTEN_STEPS, SHORTEN_WINDOW

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.clearance import ClearanceModel
    from .base import Airspace

#: Later vertices string pulling tests from each vertex (one batch of exact checks).
WINDOW = SHORTEN_WINDOW
#: Relaxation rounds, at most.
ROUNDS = SHORTEN_ROUNDS
#: Fractions of the way to the chord tried per vertex and round.
STEPS = np.array(SHORTEN_STEPS)


def shorten(points: np.ndarray, model: ClearanceModel, airspace: Airspace,
            deadline: float) -> tuple[np.ndarray, dict[str, Any]]:
    """The shortened route (N, 3) and a summary (``raw_length_m``, ``length_m``, ``ms``,
    ``exact_segments`` checked, ``complete``: False when the deadline cut it short)."""
    t0 = time.perf_counter()
    pts = _dedupe(np.asarray(points, dtype=float).reshape(-1, 3))
    stats = {"segments": 0}
    raw = _length(pts)
    if len(pts) < 3:
        return pts, {"raw_length_m": raw, "length_m": raw, "ms": 0.0, "exact_segments": 0,
                     "complete": True}
    a, b = _columns(pts)
    head, cruise, tail = pts[:a], pts[a:b + 1], pts[b + 1:]
    # in levels airspace each run on one level is shortened on its own (levels kept)
    pieces = _level_runs(cruise) if airspace.kind == "levels" else [cruise]
    complete = True
    out_pieces = []
    for piece in pieces:
        if len(piece) >= 3:
            piece, done = _shorten_piece(piece, model, deadline, stats)
            complete &= done
        out_pieces.append(piece)
    joined = [head, *out_pieces, tail]
    route = _dedupe(np.vstack([p for p in joined if len(p)]))
    route = _collinear(route)
    ms = (time.perf_counter() - t0) * 1e3
    return route, {"raw_length_m": raw, "length_m": _length(route), "ms": ms,
                   "exact_segments": stats["segments"], "complete": bool(complete)}


def _shorten_piece(P: np.ndarray, model: ClearanceModel, deadline: float,
                   stats: dict[str, int]) -> tuple[np.ndarray, bool]:
    P = _pull(P, model, deadline, stats)
    for _ in range(ROUNDS):
        if time.perf_counter() > deadline:
            return P, False
        before = _length(P)
        P = _relax(P, model, stats)
        P = _pull(P, model, deadline, stats)
        if before - _length(P) < 1e-4 * max(before, 1.0):
            break
    return P, time.perf_counter() <= deadline


def _ok(model: ClearanceModel, A: np.ndarray, B: np.ndarray, stats: dict[str, int]) -> np.ndarray:
    stats["segments"] += len(A)
    return model.segments_keep(A, B, TOL_M)


def _pull(P: np.ndarray, model: ClearanceModel, deadline: float,
          stats: dict[str, int]) -> np.ndarray:
    """Greedy string pulling: keep the farthest certified vertex from each kept one."""
    n = len(P)
    keep = [0]
    i = 0
    while i < n - 1:
        j_hi = min(n - 1, i + WINDOW)
        j = i + 1  # the original segment is certified already
        if j_hi >= i + 2 and time.perf_counter() <= deadline:
            cand = np.arange(i + 2, j_hi + 1)
            ok = _ok(model, np.repeat(P[i:i + 1], len(cand), 0), P[cand], stats)
            if ok.any():
                j = int(cand[np.flatnonzero(ok)[-1]])
        keep.append(j)
        i = j
    return P[keep]


def _relax(P: np.ndarray, model: ClearanceModel, stats: dict[str, int]) -> np.ndarray:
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
        ok = (_ok(model, A, flat, stats) & _ok(model, flat, C, stats)).reshape(-1, ns)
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
    for i in range(1, len(P) - 1):
        u, v = P[i] - P[keep[-1]], P[i + 1] - P[i]
        cr = np.linalg.norm(np.cross(u, v))
        if cr <= 1e-9 * max(1.0, float(np.linalg.norm(u) * np.linalg.norm(v))) and \
                float(np.dot(u, v)) > 0:
            continue
        keep.append(i)
    keep.append(len(P) - 1)
    return P[keep]


def _length(P: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0
