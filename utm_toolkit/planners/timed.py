"""Time-aware single routes: a timed route that never enters an active restricting volume.

:func:`plan_timed` plans a route of the problem, times it with the vehicle's speed profile (a
``timing`` function: route polyline -> the follower's rest-to-rest legs, such as
:func:`utm_toolkit.traffic.profile.legs_of` with a vehicle's speeds) from a departure time,
and keeps it out of every *restricting* constraint (prohibited, or requiring an authorisation
the operator does not hold) while that constraint is active. It compares the ways around:

- **wait / hover**: the route around the volumes active during the whole waiting horizon
  (``max_wait_s``; they are static obstacles), with the departure and the hovers at its rest
  points (corners, the top of the climb, and stops added just before each entry into a
  volume) chosen by a safe-interval search along the route: the earliest arrival, with
  waiting on the ground preferred when it arrives as early;
- **detour**: the route around every volume active at some time of the flight (its window
  grows with the route's own arrival until it holds);
- **level**: the same at one flight level outside the vertical range of those volumes (flying
  over or under them).

The earliest arrival wins (then the shorter route). Static volumes are obstacles of a World
derived from the problem's (:func:`~utm_toolkit.geometry.constraints.constraint_world`), so
the planners, their shortening and certification avoid them exactly, keeping the problem's
margin plus ``buffer_m``; time-varying volumes are checked by the exact 4D query
(:mod:`utm_toolkit.geometry.constraints.spacetime`) on the flown timing, grown by the same
distance and their activity widened by ``buffer_s``. Every returned route is certified against
the problem's buildings (:func:`.certify.certify`) and proved, by the exact 4D check on the
volumes themselves, to be inside none of them while active (``info['constraints']``).

The result is a :class:`~.base.PlanResult` with ``times_s`` (s from the epoch) beside its
waypoints: the first time is the take-off (after any wait on the ground); a waypoint given
twice is a stop (a hover for the time between its two times), which the flight follows
(``utm_toolkit.sim.fly`` reads them).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from ..errors import InputError, PlanningError
from ..geometry.constraints import (
    ConstraintSet,
    Restriction,
    TimedPieces,
    VolumeRef,
    constraint_world,
    intrusions,
    occupancy,
)
from ..geometry.constraints.timeutil import MAX_INSTANT_S, Interval, complement, union
from ..io.limits import MAX_DURATION_S
from .base import NO_PATH, Planner, PlanResult, Problem, route_length

#: Default spatial buffer (m) kept from constraint volumes on top of the problem's margin.
BUFFER_M = 1.0
#: Default temporal buffer (s) on both sides of a volume's activity.
BUFFER_S = 3.0
#: Default longest wait (s, on the ground and hovering together).
MAX_WAIT_S = 3600.0
#: A stop added before a volume's entry lies this far (m) before it along the route.
STOP_BACK_M = 1.0
#: Rounds of the detour's growing window.
DETOUR_ROUNDS = 4
#: Flight levels tried by the level candidates, at most.
LEVEL_CANDIDATES = 2
_EPS = 1e-9


class LegLike(Protocol):
    """A rest-to-rest leg of the route follower: ``points`` (k, 3) m, ``cum`` (k,) arc
    length (m), ``duration`` (s) and ``time_of_arc(s)`` (s after the leg starts)."""

    points: np.ndarray
    cum: np.ndarray
    duration: float

    def time_of_arc(self, s: float) -> float:
        """Time (s after the leg starts) at which arc length ``s`` (m) is reached."""


#: A route polyline (n, 3) m -> the follower's legs, rest to rest, in order.
RouteTiming = Callable[[np.ndarray], Sequence[LegLike]]


@dataclass(frozen=True, eq=False)
class TimedRoute:
    """A route and its timing: ``points`` (n, 3) m without repeats, ``stops`` (indices of
    points where the follower stops besides its corners), the ``legs`` and each leg's start
    (s from the epoch), and the requested ``depart_s``."""

    points: np.ndarray
    stops: tuple[int, ...]
    legs: tuple[LegLike, ...]
    starts: tuple[float, ...]
    depart_s: float

    @property
    def takeoff_s(self) -> float:
        """Take-off time (s from the epoch): the first leg's start."""
        return float(self.starts[0])

    @property
    def arrival_s(self) -> float:
        """Arrival time (s from the epoch): the end of the last leg."""
        return float(self.starts[-1] + self.legs[-1].duration)

    @property
    def ground_wait_s(self) -> float:
        """Wait on the ground (s) between the requested departure and the take-off."""
        return self.takeoff_s - self.depart_s

    @property
    def hover_s(self) -> float:
        """Time spent waiting in the air between legs (s)."""
        return float(sum(_gap(self.starts[j] - self.starts[j - 1] - self.legs[j - 1].duration)
                         for j in range(1, len(self.legs))))

    @property
    def length_m(self) -> float:
        """Length of the route polyline (m)."""
        return route_length(self.points)

    def waypoints(self) -> tuple[np.ndarray, np.ndarray]:
        """The route as waypoints (m, 3) and their times (m,) s: every point at the time it
        is passed; a stop, or a point where the drone rests for a while, twice (arrival and
        departure)."""
        pts: list[np.ndarray] = []
        ts: list[float] = []
        stops = set(self.stops)
        idx = 0
        for j, (leg, s0) in enumerate(zip(self.legs, self.starts, strict=True)):
            if j > 0:
                arr = self.starts[j - 1] + self.legs[j - 1].duration
                if s0 - arr > _EPS or idx in stops:
                    pts.append(self.points[idx])
                    ts.append(s0)
                    # the arrival was appended by the previous leg; this is the departure
            k0 = 0 if j == 0 else 1
            for k in range(k0, len(leg.cum)):
                pts.append(self.points[idx + k])
                ts.append(s0 + leg.time_of_arc(float(leg.cum[k])))
            idx += len(leg.cum) - 1
        return np.asarray(pts, float), np.asarray(ts, float)

    def pieces(self) -> TimedPieces:
        """The route as timed pieces (exact times on the speed profile; hovers as resting
        pieces; nothing before take-off or after landing)."""
        return _pieces(self.legs, self.starts)


def _gap(dt: float) -> float:
    """A wait (s); round-off of back-to-back legs is none."""
    return dt if dt > 1e-6 else 0.0


def _pieces(legs: Sequence[LegLike], starts: Sequence[float]) -> TimedPieces:
    a, b, t0, t1 = [], [], [], []
    segs: list[tuple[LegLike, float, float, float] | None] = []
    for j, (leg, s0) in enumerate(zip(legs, starts, strict=True)):
        if j > 0:
            arr = starts[j - 1] + legs[j - 1].duration
            if s0 - arr > _EPS:
                a.append(leg.points[0])
                b.append(leg.points[0])
                t0.append(arr)
                t1.append(s0)
                segs.append(None)
        for k in range(len(leg.cum) - 1):
            c0, c1 = float(leg.cum[k]), float(leg.cum[k + 1])
            a.append(leg.points[k])
            b.append(leg.points[k + 1])
            t0.append(s0 + leg.time_of_arc(c0))
            t1.append(s0 + leg.time_of_arc(c1))
            segs.append((leg, s0, c0, c1))

    def time_of(i: int, u: np.ndarray) -> np.ndarray:
        seg = segs[i]
        if seg is None:
            return t0[i] + u * (t1[i] - t0[i])  # type: ignore[no-any-return]
        leg, s0, c0, c1 = seg
        return np.asarray([s0 + leg.time_of_arc(c0 + float(x) * (c1 - c0))
                           for x in np.atleast_1d(u)], float).reshape(np.shape(u))

    if not a:
        z = np.zeros((0, 3))
        return TimedPieces(z, z, np.zeros(0), np.zeros(0))
    return TimedPieces(np.asarray(a, float), np.asarray(b, float), np.asarray(t0, float),
                       np.asarray(t1, float), time_of)


def time_legs(points: np.ndarray, stops: Iterable[int], timing: RouteTiming
              ) -> list[LegLike]:
    """The follower's legs of ``points`` with extra stops at ``stops`` (each run between
    stops timed on its own: the follower is at rest at a stop)."""
    cuts = sorted({int(i) for i in stops if 0 < int(i) < len(points) - 1})
    legs: list[LegLike] = []
    for a, b in zip([0, *cuts], [*cuts, len(points) - 1], strict=True):
        run = legs_checked(timing(points[a:b + 1]), points[a:b + 1])
        legs.extend(run)
    return legs


def legs_checked(legs: Sequence[LegLike], points: np.ndarray) -> list[LegLike]:
    """``legs`` must cover ``points`` consecutively (the timing keeps every point)."""
    n = sum(len(leg.cum) - 1 for leg in legs)
    if n != len(points) - 1:
        raise PlanningError(f"the route timing returned legs over {n} segments for a route "
                            f"of {len(points) - 1}")
    return list(legs)


def _dedup(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, float).reshape(-1, 3)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > _EPS])
    return p[keep]


# ============================================================================ scheduling
@dataclass(frozen=True)
class TimingContext:
    """What :func:`schedule` keeps a route out of: the restricting constraints already
    grown by the distance to keep (m), the requested departure (s), the longest wait (s),
    the time buffer on both sides of each activity (s), and the route timing."""

    grown: ConstraintSet
    depart_s: float
    max_wait_s: float
    buffer_s: float
    timing: RouteTiming


def schedule(points: np.ndarray, stops: Sequence[int], ctx: TimingContext) -> TimedRoute | None:
    """The earliest-arriving timing of a fixed route: the take-off time and the hovers at
    its rest points (leg ends) that keep it out of the grown, active volumes of ``ctx``
    (activity widened by its buffer), waiting at most ``max_wait_s`` in all; waiting on the
    ground when that arrives as early. None when no timing fits."""
    legs = time_legs(points, stops, ctx.timing)
    D = [float(leg.duration) for leg in legs]
    total = sum(D)
    t_dep, wmax, bs = ctx.depart_s, ctx.max_wait_s, ctx.buffer_s
    h0, h1 = t_dep - bs - 1.0, t_dep + wmax + total + bs + 1.0
    forb = []  # per leg: start times (s) that would meet an active volume
    for leg in legs:
        rel = _pieces([leg], [0.0])
        spans = []
        for occ in occupancy(ctx.grown, rel):
            for s, e in ctx.grown.intervals(occ.ref, h0, h1):
                spans.append((s - bs - occ.t_out, e + bs - occ.t_in))
        forb.append(union(spans))
    hover = [[(t_dep, t_dep + wmax + _EPS)]]  # the ground: no constraint, the wait limit
    latest = t_dep + total + wmax
    for leg in legs[1:]:
        busy = union((s - bs, e + bs) for ref in ctx.grown.containing(leg.points[0])
                     for s, e in ctx.grown.intervals(ref, h0, h1))
        hover.append(complement(busy, t_dep, latest + _EPS))
    offs = np.concatenate([[0.0], np.cumsum(D)[:-1]])
    ground = complement(union((a - o, b - o) for f, o in zip(forb, offs, strict=True)
                              for a, b in f), t_dep, t_dep + wmax + _EPS)
    deps = _sipp(D, forb, hover, latest)
    if ground and (deps is None or ground[0][0] + total <= deps[-1] + D[-1] + 1e-6):
        t = ground[0][0]
        deps = [float(t + o) for o in offs]
    if deps is None:
        return None
    return TimedRoute(points, tuple(stops), tuple(legs), tuple(deps), t_dep)


def _sipp(D: Sequence[float], forb: Sequence[list[Interval]], safe: Sequence[list[Interval]],
          latest: float) -> list[float] | None:
    """Safe-interval search along a chain of legs: leg ``j`` lasts ``D[j]`` and may not
    start in ``forb[j]``; before it the drone rests at its first point, only within one of
    that point's ``safe[j]`` intervals (``safe[0]``: the ground). Returns the departure of
    each leg for the earliest arrival (at most ``latest``), or None."""
    n = len(D)
    # per rest point: safe-interval index -> (earliest arrival, (previous index, departure))
    layers: list[dict[int, tuple[float, tuple[int, float] | None]]] = [
        {0: (safe[0][0][0], None)}] if safe[0] else [{}]
    final: tuple[float, int, float] | None = None
    for j in range(n):
        nxt: dict[int, tuple[float, tuple[int, float] | None]] = {}
        for k, (t, _) in layers[j].items():
            a, b = safe[j][k]
            lo = max(t, a)
            if lo >= b:
                continue
            for d0, d1 in complement(forb[j], lo, b):
                arr0, arr1 = d0 + D[j], d1 + D[j]
                if arr0 > latest + 1e-6:
                    break
                if j == n - 1:
                    if final is None or arr0 < final[0]:
                        final = (arr0, k, d0)
                    break  # the earliest departure of this interval arrives first
                for k2, (a2, b2) in enumerate(safe[j + 1]):
                    t2 = max(arr0, a2)
                    if t2 < min(arr1, b2) and (k2 not in nxt or t2 < nxt[k2][0]):
                        nxt[k2] = (t2, (k, t2 - D[j]))
        layers.append(nxt)
    if final is None:
        return None
    deps = [0.0] * n
    deps[-1] = final[2]
    k = final[1]
    for j in range(n - 1, 0, -1):
        back = layers[j][k][1]
        assert back is not None
        k, deps[j - 1] = back
    return deps


def _entry_stops(points: np.ndarray, ctx: TimingContext) -> tuple[np.ndarray, list[int]]:
    """``points`` with a stop :data:`STOP_BACK_M` before each entry into a grown volume that
    is not active all the time (where a hover can wait for it), and their indices."""
    legs = time_legs(points, (), ctx.timing)
    path = _pieces(legs, np.concatenate([[0.0], np.cumsum([g.duration for g in legs])[:-1]])
                   .tolist())
    seg_of = []  # piece -> index of its first point in `points`
    idx = 0
    for leg in legs:
        seg_of += [idx + k for k in range(len(leg.cum) - 1)]
        idx += len(leg.cum) - 1
    total = float(sum(g.duration for g in legs))
    h0, h1 = ctx.depart_s, ctx.depart_s + ctx.max_wait_s + total
    inserts: dict[int, list[float]] = {}
    always = set(ctx.grown.active_throughout(h0, h1))
    for occ in occupancy(ctx.grown, path):
        if occ.ref in always or not ctx.grown.intervals(occ.ref, h0, h1):
            continue
        i = occ.piece
        a, b = path.a[i], path.b[i]
        L = float(np.linalg.norm(b - a))
        spans = ctx.grown.volume(occ.ref).spans(a, b)
        if not spans or L < _EPS:
            continue
        u = spans[0][0] - STOP_BACK_M / L
        if u > 0.0:
            inserts.setdefault(seg_of[i], []).append(u)
    if not inserts:
        return points, []
    out: list[np.ndarray] = []
    stops: list[int] = []
    for k in range(len(points)):
        out.append(points[k])
        for u in sorted(set(inserts.get(k, []))):
            out.append(points[k] + u * (points[k + 1] - points[k]))
            stops.append(len(out) - 1)
    return np.asarray(out, float), stops


def _best_timing(points: np.ndarray, ctx: TimingContext) -> TimedRoute | None:
    """The earliest timing of a route: at its own rest points, or with stops before the
    entries into time-varying volumes (those where no hover happens dropped again)."""
    pts = _dedup(points)
    best = schedule(pts, (), ctx)
    more, stops = _entry_stops(pts, ctx)
    if stops:
        r = schedule(more, stops, ctx)
        if r is not None:
            used = [i for i in stops if _hover_at(r, i) > _EPS]
            if len(used) < len(stops):
                keep = [i for i in range(len(more)) if i not in set(stops) - set(used)]
                slim = more[keep]
                remap = {old: new for new, old in enumerate(keep)}
                r2 = schedule(slim, [remap[i] for i in used], ctx)
                if r2 is not None and r2.arrival_s <= r.arrival_s + 1e-6:
                    r = r2
        if r is not None and (best is None or r.arrival_s < best.arrival_s - 1e-6):
            best = r
    return best


def _hover_at(r: TimedRoute, point: int) -> float:
    idx = 0
    for j, leg in enumerate(r.legs):
        if idx == point and j > 0:
            return float(r.starts[j] - r.starts[j - 1] - r.legs[j - 1].duration)
        idx += len(leg.cum) - 1
    return 0.0


# ============================================================================= planning
@dataclass(frozen=True)
class _Candidate:
    mode: str
    route: TimedRoute
    result: PlanResult
    problem: Problem
    avoided: tuple[str, ...]


def plan_timed(problem: Problem, constraints: ConstraintSet | None, depart_s: float,
               timing: RouteTiming, planner: str | Planner = "astar3d", *,
               smooth: bool = True, authorised: Iterable[str] = (),
               max_wait_s: float = MAX_WAIT_S, buffer_m: float = BUFFER_M,
               buffer_s: float = BUFFER_S, known_at: float | None = None,
               **options: Any) -> PlanResult:
    """A timed route of ``problem`` departing at ``depart_s`` (s from the constraints'
    epoch), never inside an active restricting volume of ``constraints`` (see the module
    docstring).

    Parameters
    ----------
    problem
        The planning problem (it needs a World when there are constraints).
    constraints
        The constraints (placed in the problem's world, or placed here); None: only timed.
    depart_s
        The requested departure (s from the epoch): the earliest take-off.
    timing
        Route polyline (n, 3) m -> the follower's legs (:class:`LegLike`), e.g.
        ``functools.partial(traffic.profile.legs_of, speeds=Speeds.of_vehicle("ardrone2"))``.
    planner, options, smooth
        As :func:`.run.plan`, for every candidate route.
    authorised
        Ids of the authorisation-requiring constraints the operator holds.
    max_wait_s
        The longest wait (s), on the ground and hovering together.
    buffer_m, buffer_s
        Kept from every volume on top of the problem's margin (m), and on both sides of its
        activity (s).
    known_at
        Only the constraints published at or before this time (s) count (None: all).

    Returns
    -------
    PlanResult
        Solved with ``times_s`` and ``info['constraints']`` (the mode, the candidates, the
        exact 4D check), or ``no_path`` with the reason of each candidate.
    """
    from .run import plan

    t_start = time.perf_counter()
    depart = _checked(depart_s, "departure time", -MAX_INSTANT_S, MAX_INSTANT_S, "s")
    wmax = _checked(max_wait_s, "max wait", 0.0, MAX_DURATION_S, "s")
    bm = _checked(buffer_m, "constraint buffer", 0.0, 1e4, "m")
    bs = _checked(buffer_s, "constraint time buffer", 0.0, 3600.0, "s")
    world = problem.world
    cs = constraints if constraints is not None else ConstraintSet()
    if len(cs) and world is None:
        raise InputError("planning with constraints needs a world (buildings), not only an "
                         "occupancy grid")
    if len(cs) and not cs.placed:
        cs = cs.place(world)
    if known_at is not None:
        cs = cs.known_at(float(known_at))
    relevant = cs.restricting(authorised)
    grow = problem.max_margin_m + bm
    ctx = TimingContext(relevant.grown(grow), depart, wmax, bs, timing)
    notes: list[str] = []
    candidates: list[_Candidate] = []
    summary: list[dict[str, Any]] = []

    def attempt(mode: str, refs: Sequence[VolumeRef], levels: Sequence[float] | None = None
                ) -> _Candidate | None:
        sub = problem if world is None else dataclasses.replace(
            problem, world=constraint_world(world, relevant, refs, bm, levels),
            grid=None if (refs or levels is not None) else problem.grid)
        res = plan(sub, planner, smooth=smooth, **options)
        entry: dict[str, Any] = {"mode": mode, "avoided": _ids(relevant, refs),
                                 "status": res.status.value}
        if levels is not None:
            entry["level_m"] = float(levels[0])
        summary.append(entry)
        if not res.solved:
            entry["message"] = res.message
            return None
        from .certify import route_points

        route = _best_timing(route_points(res, sub), ctx)
        if route is None:
            entry["status"] = "no_timing"
            entry["message"] = (f"no departure within {wmax:g} s of waiting keeps this route "
                                "out of the active constraints")
            return None
        entry.update(arrival_s=route.arrival_s, length_m=route.length_m,
                     ground_wait_s=route.ground_wait_s, hover_s=route.hover_s)
        c = _Candidate(mode, route, res, sub, tuple(_ids(relevant, refs)))
        candidates.append(c)
        return c

    if not len(relevant):
        attempt("direct", ())
    else:
        static = relevant.active_throughout(depart, depart + max(wmax, 1e-6))
        base = attempt("wait", static)
        end = base.route.arrival_s if base is not None else depart + wmax
        seen: set[tuple[VolumeRef, ...]] = {tuple(sorted(static))}
        touching: list[VolumeRef] = []
        for _ in range(DETOUR_ROUNDS):
            touching = sorted(set(static) | set(relevant.active_during(depart - bs, end + bs)))
            if tuple(touching) in seen:
                break
            seen.add(tuple(touching))
            det = attempt("detour", touching)
            if det is None:
                break
            end = max(end, det.route.arrival_s)
        if problem.space.kind == "levels" and world is not None and len(world.levels) > 1:
            moving = [r for r in touching if r not in set(static)]
            for level in _free_levels(relevant, moving, world.levels, grow):
                attempt("level", touching, (level,))
    ms = (time.perf_counter() - t_start) * 1e3
    cons_info: dict[str, Any] = {
        "file": cs.source, "considered": list(relevant.ids), "authorised": sorted(
            set(authorised)), "buffer_m": bm, "buffer_s": bs, "max_wait_s": wmax,
        "depart_s": depart, "candidates": summary}
    return _choose(problem, candidates, relevant, cs, cons_info, ms, notes)


def _choose(problem: Problem, candidates: list[_Candidate], relevant: ConstraintSet,
            cs: ConstraintSet, cons_info: dict[str, Any], ms: float, notes: list[str]
            ) -> PlanResult:
    from .certify import certify

    for c in sorted(candidates, key=lambda c: (round(c.route.arrival_s, 6), c.route.length_m)):
        wps, ts = c.route.waypoints()
        res = dataclasses.replace(c.result, waypoints=tuple(map(tuple, wps)),
                                  length_m=route_length(wps), times_s=tuple(ts.tolist()),
                                  time_ms=ms)
        res = certify(res, problem)
        if not res.solved:
            notes.append(f"{c.mode}: {res.message}")
            continue
        found = intrusions(relevant, c.route.pieces())
        if found:  # the grown, buffered search should make this impossible
            notes.append(f"{c.mode}: the exact 4D check found {len(found)} intrusion(s)")
            continue
        advisory = intrusions(cs.of_kind(Restriction.CONDITIONAL, Restriction.AUTHORISATION,
                                         Restriction.NONE).where(
            lambda x: x.id not in set(relevant.ids)), c.route.pieces())
        mode = c.mode
        if mode == "wait":
            mode = "hover" if c.route.hover_s > _EPS else (
                "wait" if c.route.ground_wait_s > _EPS else "direct")
        info = dict(res.info)
        info["timing"] = {"depart_s": c.route.depart_s, "takeoff_s": c.route.takeoff_s,
                          "arrival_s": c.route.arrival_s,
                          "ground_wait_s": c.route.ground_wait_s,
                          "hover_s": c.route.hover_s,
                          "flight_s": c.route.arrival_s - c.route.takeoff_s}
        info["constraints"] = {**cons_info, "mode": mode, "avoided": list(c.avoided),
                               "intrusions": 0, "checked_volumes": len(relevant.volume_refs()),
                               "entered_advisory": sorted({x.constraint_id for x in advisory}),
                               **({"notes": notes} if notes else {})}
        return dataclasses.replace(res, info=info)
    reasons = "; ".join(f"{e['mode']}: {e.get('message', e['status'])}"
                        for e in cons_info["candidates"]) or "no candidate"
    info = {"constraints": {**cons_info, "notes": notes}}
    name = candidates[0].result.planner if candidates else "timed"
    return PlanResult(planner=name, status=NO_PATH, time_ms=ms, margin_m=problem.max_margin_m,
                      message=f"no timed route keeps out of the active constraints ({reasons})",
                      info=info)


def _free_levels(cs: ConstraintSet, refs: Sequence[VolumeRef], levels: Sequence[float],
                 grow: float) -> list[float]:
    """Up to :data:`LEVEL_CANDIDATES` flight levels outside the vertical range of every
    volume of ``refs`` (grown): just above the highest, just below the lowest."""
    if not refs:
        return []
    vols = [cs.volume(r) for r in refs]
    lo = min(v.lower_m for v in vols) - grow
    hi = max(v.upper_m for v in vols) + grow
    above = sorted(h for h in levels if h > hi)
    below = sorted((h for h in levels if h < lo), reverse=True)
    return (above[:1] + below[:1])[:LEVEL_CANDIDATES]


def _ids(cs: ConstraintSet, refs: Sequence[VolumeRef]) -> list[str]:
    return sorted({cs.constraints[i].id for i, _ in refs})


def _checked(v: Any, what: str, lo: float, hi: float, unit: str) -> float:
    from ..io.inputs import check_number

    return float(check_number(v, what, lo, hi, unit=unit))


__all__ = ["BUFFER_M", "BUFFER_S", "MAX_WAIT_S", "LegLike", "RouteTiming", "TimedRoute",
           "TimingContext", "plan_timed", "schedule", "time_legs"]
