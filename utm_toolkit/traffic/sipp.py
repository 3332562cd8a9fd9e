"""Safe-interval path planning (SIPP) of one flight through its corridor, against the
intents of the flights accepted before it.

Graph: the ground at the start pad; one node per (route, leg end, level) where the drone is
at rest (the follower stops at every leg end anyway); the goal pad on the ground. Edges are
the follower's moves: take-off to a level, a horizontal leg at a level, a level change at a
leg end, landing. Waiting is allowed on the ground before take-off (ground delay, not
airborne, so always safe) and in the air at any node while it is safe (hover).

Each node's *safe intervals* are the complement of the times the intent of a drone at rest
there (a circle at the node's level) would meet a reserved intent; each move's *bad
departures* are the union, over its intent pieces (fixed in space, shifted in time by the
departure) and the reserved pieces near them in space, of the departures at which their
time spans overlap (:meth:`.reservations.Reservations.bad_departures`). A state is (node,
safe interval, how it was reached); the search is A* on the earliest arrival in each state
with the remaining no-wait flight time as the (admissible, consistent) heuristic, so the
first goal reached is the earliest arrival the corridor allows. A vertical move is never
followed by another vertical move, so no two consecutive legs are collinear and a plan
without waits is timed exactly like the follower would time its waypoints.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numpy as np

from ._sipp_kernels import earliest_free
from .corridor import Corridor
from .profile import Leg, TimedPlan
from .reservations import Reservations

GROUND = -1
GOAL = -2


@dataclass(frozen=True)
class Actions:
    """Which manoeuvres the search may use."""

    ground_delay: bool = True
    hover: bool = True
    level_choice: bool = True
    level_change: bool = True
    detour: bool = True


@dataclass
class SearchStats:
    """What one :func:`plan_sipp` search did: states expanded, moves checked against the
    reservations, and whether it stopped at ``max_expansions``."""

    expansions: int = 0
    moves_checked: int = 0
    limit_hit: bool = False


def plan_sipp(corr: Corridor, res: Reservations, request_s: float, latest_departure_s: float,
              latest_arrival_s: float, solo: tuple[int, int], actions: Actions = Actions(),
              max_expansions: int = 20000, airborne: int | None = None
              ) -> tuple[TimedPlan | None, SearchStats]:
    """The earliest-arriving conflict-free plan through ``corr`` (None if there is none
    before ``latest_arrival_s``). ``solo`` is the (route, level) flown without coordination;
    without ``level_choice``/``detour`` the search keeps to that level/route. With
    ``airborne`` (a level index) the drone is already at rest above the corridor's start at
    that level at ``request_s`` (a re-route in the air): no take-off, and the plan starts
    with its first horizontal leg."""
    nL = corr.lattice.n_levels
    stats = SearchStats()
    routes = range(len(corr.options)) if actions.detour else [solo[0]]
    base: dict[int, int] = {}
    nid = 0
    for r in routes:
        base[r] = nid
        nid += (corr.options[r].n_legs + 1) * nL

    def node(r: int, k: int, L: int) -> int:
        return base[r] + k * nL + L

    def unpack(n: int) -> tuple[int, int, int]:
        for r in routes:
            size = (corr.options[r].n_legs + 1) * nL
            if base[r] <= n < base[r] + size:
                off = n - base[r]
                return r, off // nL, off % nL
        raise AssertionError(n)

    intervals: dict[int, list[tuple[float, float]]] = {}

    def safe(n: int) -> list[tuple[float, float]]:
        iv = intervals.get(n)
        if iv is None:
            r, k, L = unpack(n)
            c = corr.options[r].corners[k]
            point = np.array([c[0], c[1], corr.lattice.levels[L]])
            bad = res.unsafe_at(point, request_s, latest_arrival_s)
            iv = _complement(bad, request_s, latest_arrival_s)
            intervals[n] = iv
        return iv

    def h(r: int, k: int, L: int) -> float:
        return corr.remaining(r, k) + corr.landing(L).duration

    # state: (node, interval index, arrived vertically); GROUND/GOAL use interval 0
    best: dict[tuple[int, int, bool], float] = {}
    parent: dict[tuple[int, int, bool], tuple[tuple[int, int, bool], Leg, float]] = {}
    heap: list[tuple[float, float, int, tuple[int, int, bool]]] = []
    counter = 0
    start = (GROUND, 0, True)
    if airborne is None:
        best[start] = request_s
        heapq.heappush(heap, (request_s, 0.0, counter, start))
    else:
        for r in routes:
            n0 = node(r, 0, airborne)
            for j, (a, b) in enumerate(safe(n0)):
                if a <= request_s + 1e-9 and request_s <= b:
                    st0 = (n0, j, False)
                    best[st0] = request_s
                    counter += 1
                    heapq.heappush(heap, (request_s + h(r, 0, airborne), -request_s,
                                          counter, st0))
    goal_state: tuple[int, int, bool] | None = None

    def relax(src: tuple[int, int, bool], g: float, wait_end: float, leg: Leg, target: int,
              vertical: bool, r: int, k: int, L: int) -> None:
        nonlocal counter
        D = leg.duration
        stats.moves_checked += 1
        if target == GOAL:
            hi = min(wait_end, latest_arrival_s - D)
            if hi < g:
                return
            tau = _LazyBad(res, corr.pieces(leg), g, hi).earliest(g, hi)
            if math.isfinite(tau):
                st = (GOAL, 0, False)
                if tau + D < best.get(st, math.inf):
                    best[st] = tau + D
                    parent[st] = (src, leg, tau)
                    counter += 1
                    heapq.heappush(heap, (tau + D, -(tau + D), counter, st))
            return
        hr = h(r, k, L)
        hi_all = min(wait_end, latest_arrival_s - D - hr)
        if hi_all < g:
            return
        ivs = safe(target)
        if not ivs:
            return
        bad = _LazyBad(res, corr.pieces(leg), g, hi_all)
        for j, (a, b) in enumerate(ivs):
            lo = max(g, a - D)
            hi = min(hi_all, b - D)
            if b - D < g:
                continue
            if a - D > hi_all:
                break
            if lo > hi:
                continue
            tau = bad.earliest(lo, hi)
            if not math.isfinite(tau):
                continue
            st = (target, j, vertical)
            arr = tau + D
            if arr < best.get(st, math.inf) - 1e-12:
                best[st] = arr
                parent[st] = (src, leg, tau)
                counter += 1
                heapq.heappush(heap, (arr + hr, -arr, counter, st))

    while heap:
        f, _, _, st = heapq.heappop(heap)
        g = best.get(st, math.inf)
        n, j, vert = st
        if n == GOAL:
            goal_state = st
            break
        stats.expansions += 1
        if stats.expansions > max_expansions:
            stats.limit_hit = True
            break
        if n == GROUND:
            if g > request_s + 1e-12:
                continue
            wait_end = latest_departure_s if actions.ground_delay else request_s
            levels = range(nL) if actions.level_choice else [solo[1]]
            for r in routes:
                opt = corr.options[r]
                for L in levels:
                    if not (corr.takeoff_ok[L] and opt.valid[0, L]):
                        continue
                    relax(st, g, wait_end, corr.takeoff(L), node(r, 0, L), True, r, 0, L)
            continue
        a, b = safe(n)[j]
        if g > b + 1e-9:
            continue
        # stale entry: a better arrival in this state was pushed later
        if f > g + h(*unpack(n)) + 1e-9:
            continue
        r, k, L = unpack(n)
        opt = corr.options[r]
        wait_end = b if actions.hover else g
        K = opt.n_legs
        if k == K:
            if corr.landing_ok[L]:
                relax(st, g, wait_end, corr.landing(L), GOAL, True, r, k, L)
            continue
        if opt.valid[k, L]:
            relax(st, g, wait_end, corr.horizontal(r, k, L), node(r, k + 1, L), False,
                  r, k + 1, L)
        if actions.level_change and not vert and 0 < k < K:
            for L2 in (L - 1, L + 1):
                if 0 <= L2 < nL and opt.change_ok[k, min(L, L2)] and opt.valid[k, L2]:
                    relax(st, g, wait_end, corr.change(r, k, L, L2), node(r, k, L2), True,
                          r, k, L2)
    if goal_state is None:
        return None, stats
    moves: list[tuple[Leg, float]] = []
    s = goal_state
    while s in parent:
        prev, leg, tau = parent[s]
        moves.append((leg, tau))
        s = prev
    moves.reverse()
    return TimedPlan(tuple(m[0] for m in moves), tuple(m[1] for m in moves)), stats


class _LazyBad:
    """A move's bad departures in ``[lo, hi]``, asked of the reservations a window at a
    time from ``lo`` on: most moves depart within seconds of the earliest time, and a
    query's cost grows with the time it spans.

    Within the covered window ``[lo, cover]`` the merged intervals are exact (every
    conflicting interval that meets the window is returned whole), so a free departure
    found there is free."""

    #: the first window (s); each next one is twice the last
    FIRST_S = 60.0

    __slots__ = ("res", "pieces", "hi", "cover", "step", "bad")

    def __init__(self, res: Reservations, pieces: np.ndarray, lo: float, hi: float) -> None:
        self.res = res
        self.pieces = pieces
        self.hi = hi
        self.step = self.FIRST_S
        self.bad = res.bad_departures(pieces, lo, min(hi, lo + self.step))
        self.cover = min(hi, lo + self.step)

    def earliest(self, a: float, b: float) -> float:
        """The earliest departure in ``[a, b]`` (within the move's ``[lo, hi]``) free of
        conflicts, or ``inf``."""
        b = min(b, self.hi)
        while True:
            top = min(b, self.cover)
            if top >= a:
                tau = earliest_free(self.bad, a, top)
                if math.isfinite(tau):
                    return tau
            if self.cover >= b:
                return math.inf
            # the next window, twice as long, from the end of the last (a pair that meets
            # both windows comes back twice, merged away)
            self.step *= 2.0
            new = min(self.hi, self.cover + self.step)
            more = self.res.bad_departures(self.pieces, self.cover, new)
            self.cover = new
            if len(more):
                self.bad = merge_intervals(np.concatenate([self.bad, more]))


def merge_intervals(iv: np.ndarray) -> np.ndarray:
    """Sorted, merged closed intervals (k, 2)."""
    if not len(iv):
        return iv
    iv = iv[np.argsort(iv[:, 0], kind="stable")]
    out = [list(iv[0])]
    for a, b in iv[1:].tolist():
        if a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return np.array(out, dtype=float)


def _complement(bad: np.ndarray, lo: float, hi: float) -> list[tuple[float, float]]:
    """Maximal closed sub-intervals of [lo, hi] outside the merged closed intervals ``bad``
    (their ends stepped just outside)."""
    out: list[tuple[float, float]] = []
    t = lo
    for a, b in bad:
        if b < t:
            continue
        if a > t:
            out.append((t, a - 1e-9))
        t = max(t, b + 1e-9)
        if t > hi:
            break
    if t <= hi:
        out.append((t, hi))
    return out
