"""Traffic during a changing day: constraints published while drones fly, and every
affected flight handled when it learns of them.

The day is planned at time 0 (flights file their intents ahead of the day, as F3548's
strategic deconfliction has them do): the strategy plans every flight, then the constraints
known at 0 (``published_s <= 0``) are handled as a publication at 0, before any take-off.
Each later constraint is learnt at its *notification* ``published_s + latency``; at each
notification time, the flights whose operational intent (its pieces, :mod:`.pieces`: each
track grown by the horizontal buffer, between its buffered altitudes, over its time span)
intersects a newly restricting volume while it is active after the notification, exactly
(outline distance, altitude and time overlap), are *affected* and handled, airborne ones
first, then by priority:

- a flight not yet departed is **replanned** by the safe-interval search of ``deconflict``
  (:func:`.sipp.plan_sipp`: ground delay, level, detour, hover) through its corridor plus
  routes around the known volumes, against every other reservation, or **rejected**;
- an airborne flight comes to rest (at the end of its current leg, or braking along it when
  that leg would enter the volume) and is **rerouted** from there (a detour at its level
  around the known volumes, or first straight out of one about to be active), **held**
  (hovering until the volume is inactive), **diverted** to the nearest vertiport when
  nothing else fits within the maximum delay, or **landed** where it is (a certified
  column); one landing already goes on (**kept**) when its landing stays clear, else brakes
  and climbs back to its level first. What fits none of these is **unresolved** (its plan
  kept, and counted).

Constraint volumes enter the search as reservations (:class:`DayReservations`): pieces
whose tracks cover the volume's outline (its edges and scan lines ``R`` apart) between its
limits (the vertical buffer taken off, so the planning test's buffers give the limits back)
over its active intervals, padded by :data:`TIME_PAD_S`; a piece conflicts with them when it
comes within twice the reach ``R`` of the outline while the volume is active, so a plan free
of them never enters an active volume. The affected flight's own reservation is removed and
its new one added after its replan, so replanned flights keep the separation from every
other reservation. The detour routes come from the lattice with the known volumes' cells
(grown by ``2 R`` and a cell) restricted on the levels they reach.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from .pieces import AX, AY, BX, BY, T0, T1, Z0, Z1, IntentShape
from .reservations import Reservations

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.constraints import ConstraintSet, VolumeRef
    from ..geometry.freespace import Lattice
    from .core import FlightOutcome, TrafficContext
    from .corridor import Corridor
    from .demand import Demand, FlightRequest
    from .profile import Leg, TimedPlan

#: Default notification latency (s): F3548's time for a USS to notify its operators.
NOTIFY_LATENCY_S = 5.0
#: Constraint pieces are active this long (s) before and after each activity.
TIME_PAD_S = 1.0
#: When braking at once does not fit, braking this much later (s) is tried.
BRAKE_LATER_S = (10.0, 30.0, 60.0, 120.0)
#: Vertiports tried for a diversion, nearest first.
DIVERT_CANDIDATES = 4
#: The time span (s) a removed reservation's pieces are given: before any question.
FORGOTTEN_S = -1e12
#: Owners of constraint pieces in :meth:`DayReservations.conflicts` start here.
ZONE_OWNER = 1 << 40
#: Actions recorded in ``events.jsonl``.
ACTIONS = ("planned", "replanned", "rerouted", "held", "diverted", "landed", "kept",
           "rejected", "unresolved")


@dataclass(frozen=True)
class Event:
    """One action: at ``t`` (s), on flight ``flight_id``, because of ``constraint_id``
    (None for the day's first plan)."""

    t: float
    flight_id: str
    constraint_id: str | None
    action: str
    detail: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """The event as one line of ``events.jsonl``."""
        return {"t": self.t, "flight_id": self.flight_id, "constraint_id": self.constraint_id,
                "action": self.action, **self.detail}


# ============================================================================ reservations
class _ZoneReservations(Reservations):
    """Constraint pieces: few, long and wide, so a coarse index."""

    def __init__(self, shape: IntentShape) -> None:
        from .separation import SpaceTimeIndex

        super().__init__(shape)
        self._cells = (200.0, 50.0, 600.0)  # should the index be rebuilt, the same buckets
        self.index = SpaceTimeIndex(*self._cells, 16)


class DayReservations(Reservations):
    """The accepted flights' pieces (removable by owner) and the known constraints' pieces
    (:attr:`zones`); every question asks both."""

    def __init__(self, shape: IntentShape) -> None:
        super().__init__(shape)
        self.zones = _ZoneReservations(shape)
        #: space-time boxes (k, 6) of the zones' pieces, their reach included: x0, y0, x1,
        #: y1, t0, t1 (most moves are far from every zone, and the test of that is cheap)
        self.zone_boxes = np.zeros((0, 6))
        self._last: tuple[Any, np.ndarray, float, float] = (None, np.zeros(0, int), 0.0, 0.0)

    def add_zone(self, pieces: np.ndarray, owner: int) -> None:
        """Reserve a constraint volume's pieces (:func:`zone_pieces`)."""
        if not len(pieces):
            return
        self.zones.add(pieces, owner)
        R = 2.0 * self.R
        box = [min(pieces[:, AX].min(), pieces[:, BX].min()) - R,
               min(pieces[:, AY].min(), pieces[:, BY].min()) - R,
               max(pieces[:, AX].max(), pieces[:, BX].max()) + R,
               max(pieces[:, AY].max(), pieces[:, BY].max()) + R,
               pieces[:, T0].min(), pieces[:, T1].max()]
        self.zone_boxes = np.vstack([self.zone_boxes, box])
        self._last = (None, np.zeros(0, int), 0.0, 0.0)

    def _near_zone(self, pieces: np.ndarray, t_lo: float, t_hi: float) -> bool:
        """Whether ``pieces`` shifted by ``[t_lo, t_hi]`` s may come near a zone's box."""
        zb = self.zone_boxes
        if not len(zb) or not len(pieces):
            return False
        if pieces is not self._last[0]:  # the search asks about one move window by window
            near = (zb[:, 0] <= max(pieces[:, AX].max(), pieces[:, BX].max())) \
                & (zb[:, 2] >= min(pieces[:, AX].min(), pieces[:, BX].min())) \
                & (zb[:, 1] <= max(pieces[:, AY].max(), pieces[:, BY].max())) \
                & (zb[:, 3] >= min(pieces[:, AY].min(), pieces[:, BY].min()))
            self._last = (pieces, np.flatnonzero(near), float(pieces[:, T0].min()),
                          float(pieces[:, T1].max()))
        _, near_k, p0, p1 = self._last
        if not len(near_k):
            return False
        z = zb[near_k]
        return bool(np.any((z[:, 4] <= t_hi + p1 + 1.0) & (z[:, 5] >= t_lo + p0 - 1.0)))

    def remove(self, owner: int) -> None:
        """Forget the pieces of ``owner`` (their spans emptied, so no test meets them)."""
        idx = np.flatnonzero(self.owner[: self.n] == owner)
        # a span long past (finite: the index may be rebuilt from these rows)
        self.S[idx, T0] = FORGOTTEN_S
        self.S[idx, T1] = FORGOTTEN_S

    def conflicts(self, pieces: np.ndarray, pad_s: float = 0.0) -> int:
        j = super().conflicts(pieces, pad_s)
        if j >= 0 or not self._near_zone(pieces, -pad_s, pad_s):
            return j
        z = self.zones.conflicts(pieces, pad_s)
        return ZONE_OWNER + z if z >= 0 else -1

    def flight_conflicts(self, pieces: np.ndarray) -> int:
        """Owner of a flight piece that one of ``pieces`` conflicts with, or -1."""
        return super().conflicts(pieces)

    def bad_departures(self, pieces: np.ndarray, tau_lo: float, tau_hi: float) -> np.ndarray:
        a = super().bad_departures(pieces, tau_lo, tau_hi)
        if not self._near_zone(pieces, tau_lo, tau_hi):
            return a
        b = self.zones.bad_departures(pieces, tau_lo, tau_hi)
        if not len(b):
            return a
        if not len(a):
            return b
        from .sipp import merge_intervals

        return merge_intervals(np.vstack([a, b]))


def zone_pieces(cs: ConstraintSet, ref: VolumeRef, t_lo: float, t_hi: float,
                shape: IntentShape, ceiling_m: float) -> np.ndarray:
    """Pieces (m, 8) standing for volume ``ref`` of the placed ``cs`` while it is active in
    ``[t_lo, t_hi)`` (s): tracks covering its outline (every point of it within ``R`` of
    one), between its limits less the vertical buffer, each activity padded by
    :data:`TIME_PAD_S`."""
    import shapely

    v = cs.volume(ref)
    spans = cs.intervals(ref, t_lo, t_hi)
    if not spans:
        return np.zeros((0, 8))
    geom = v.geometry
    segs: list[tuple[float, float, float, float]] = []
    for poly in getattr(geom, "geoms", [geom]):
        for ring in [poly.exterior, *poly.interiors]:
            c = np.asarray(ring.coords, float)
            segs += [(c[i, 0], c[i, 1], c[i + 1, 0], c[i + 1, 1]) for i in range(len(c) - 1)]
    x0, y0, x1, y1 = geom.bounds
    step = shape.reach  # scan lines R apart: every inner point within R / 2 of one or an edge
    for y in np.arange(y0 + 0.5 * step, y1, step):
        cut = geom.intersection(shapely.LineString([(x0 - 1.0, y), (x1 + 1.0, y)]))
        for line in getattr(cut, "geoms", [cut]):
            if isinstance(line, shapely.LineString) and not line.is_empty:
                c = np.asarray(line.coords, float)
                segs.append((c[0, 0], c[0, 1], c[-1, 0], c[-1, 1]))
    bv = shape.buffer_v
    lo = max(0.0, v.lower_m) + bv
    hi = min(v.upper_m, ceiling_m + 2.0 * bv) - bv
    rows = []
    for s, e in spans:
        for sx, sy, ex, ey in segs:
            rows.append((sx, sy, ex, ey, lo, hi, s - TIME_PAD_S, e + TIME_PAD_S))
    out = np.asarray(rows, float)
    # the planning test reads a piece's altitudes as [max(0, Z0 - b_v), Z1 + b_v]
    out[:, Z0] = np.minimum(out[:, Z0], out[:, Z1] + 2.0 * bv)
    return out


def intent_meets(cs: ConstraintSet, refs: Sequence[VolumeRef], pieces: np.ndarray,
                 t_from: float, shape: IntentShape, t_hi: float) -> str | None:
    """The id of the first constraint of ``refs`` whose volume an intent's ``pieces`` (their
    tracks grown by the horizontal buffer, between their buffered altitudes, over their
    spans) intersects while it is active after ``t_from`` (s); None. Exact: outline distance,
    altitude and time overlaps."""
    import shapely

    if not len(pieces):
        return None
    P = pieces[pieces[:, T1] > t_from]
    if not len(P):
        return None
    zlo = shape.lower(P[:, Z0])
    zhi = shape.upper(P[:, Z1])
    tracks = None
    for ref in refs:
        v = cs.volume(ref)
        act = cs.intervals(ref, t_from, t_hi)
        if not act:
            continue
        tmask = np.zeros(len(P), bool)
        for s, e in act:
            tmask |= (P[:, T0] < e) & (P[:, T1] > max(s, t_from))
        m = tmask & (zlo < v.upper_m) & (zhi > v.lower_m)
        if not m.any():
            continue
        if tracks is None:
            tracks = shapely.linestrings(np.stack([P[:, [AX, AY]], P[:, [BX, BY]]], axis=1))
        out = v.shape
        if out is not None and out.center is not None:  # the circle itself, not a polygon
            d = shapely.distance(tracks[m], shapely.Point(out.center)) - out.radius_m
        else:
            d = shapely.distance(tracks[m], v.geometry)
        if bool(np.any(d < shape.buffer_h)):
            return cs.constraints[ref[0]].id
    return None


# ============================================================================ free space
def masked_lattice(lat: Lattice, cs: ConstraintSet, refs: Sequence[VolumeRef], grow_m: float,
                   buffer_v: float) -> Lattice:
    """``lat`` with the cells within ``grow_m`` (m) of each volume's outline restricted on
    the levels within ``buffer_v`` (m) of its limits (and the level changes beside them)."""
    import shapely

    blocked = lat.blocked.copy()
    between = lat.between.copy() if lat.between.size else lat.between
    r = lat.resolution
    ox, oy = lat.origin
    _, ny, nx = lat.shape
    levels = np.asarray(lat.levels, float)
    for ref in refs:
        v = cs.volume(ref)
        on = np.flatnonzero((levels > v.lower_m - buffer_v) & (levels < v.upper_m + buffer_v))
        if not len(on):
            continue
        g = v.geometry.buffer(grow_m)
        x0, y0, x1, y1 = g.bounds
        ix0, ix1 = max(0, int((x0 - ox) / r)), min(nx, int(math.ceil((x1 - ox) / r)) + 1)
        iy0, iy1 = max(0, int((y0 - oy) / r)), min(ny, int(math.ceil((y1 - oy) / r)) + 1)
        if ix1 <= ix0 or iy1 <= iy0:
            continue
        xs = ox + (np.arange(ix0, ix1) + 0.5) * r
        ys = oy + (np.arange(iy0, iy1) + 0.5) * r
        X, Y = np.meshgrid(xs, ys)
        inside = shapely.contains_xy(g, X, Y)
        for lv in on.tolist():
            blocked[lv, iy0:iy1, ix0:ix1] |= inside.astype(blocked.dtype)
        if between.size:
            for lv in range(lat.n_levels - 1):
                if lv in on or lv + 1 in on:
                    between[lv, iy0:iy1, ix0:ix1] |= inside.astype(between.dtype)
    return dataclasses.replace(lat, blocked=blocked, between=between)


def air_route(finder: Any, xy: Sequence[float], goal: Sequence[float], L: int) -> Any:
    """A :class:`~.routes.LevelRoute` at level ``L`` from the point ``xy`` in the air (its
    own cell must be unrestricted) to the ground pad ``goal``; None when there is none."""
    from ..geometry.freespace.traverse import shorten_on_lattice
    from ..planners._astar_core import HEURISTICS
    from ..planners._jps_core import search
    from .routes import LevelRoute, _dedupe

    lat = finder.lat
    iy, ix = lat.cell_of(float(xy[0]), float(xy[1]))
    if not lat.in_grid(iy, ix) or lat.blocked[L, iy, ix]:
        return None
    tg = finder.pad(float(goal[0]), float(goal[1]))[0][L]
    if tg is None:
        return None
    cost, exp, path, *_ = search(finder._bits(), float(lat.resolution),
                                 np.asarray(lat.levels, np.float64), [((L, iy, ix), 0.0)],
                                 [(tg.node, 0.0)], HEURISTICS["octile"], False,
                                 weight=finder.weight, bound=math.inf)
    if not math.isfinite(cost):
        return None
    cx, cy = lat.cell_center(path[:, 1], path[:, 2])
    centres = np.column_stack([np.atleast_1d(cx), np.atleast_1d(cy)])
    start = (float(xy[0]), float(xy[1]))
    g2 = (float(goal[0]), float(goal[1]))
    pts = _dedupe(np.vstack([np.asarray([start], float), centres,
                             np.asarray([tg.attach[:2], g2], float)]))
    if len(pts) > 2:
        ox, oy = lat.origin
        pts = shorten_on_lattice(np.ascontiguousarray(pts), lat.blocked[L], float(ox),
                                 float(oy), float(lat.resolution))
    pts[0], pts[-1] = start, g2
    pts = _dedupe(pts)
    if len(pts) < 2:
        return None
    h = lat.levels[L]
    p3 = np.vstack([np.column_stack([pts, np.full(len(pts), h)]), [[g2[0], g2[1], 0.0]]])
    length = float(np.linalg.norm(np.diff(p3, axis=0), axis=1).sum())
    return LevelRoute(L, p3, length, int(exp))


def air_corridor(ctx: TrafficContext, finders: Sequence[Any], xy: Sequence[float],
                 goal: Sequence[float], L: int, via: Sequence[float] | None = None
                 ) -> Corridor | None:
    """A corridor from the point ``xy`` at level ``L`` (in the air, at rest) to the pad
    ``goal``: one route per finder (duplicates dropped), each leg's validity on every
    level of its finder's lattice; None without a route. With ``via``, every route first
    flies straight to that point (its validity then on the traffic's own lattice, the
    first segment exactly where the lattice refuses it)."""
    from .corridor import Corridor, RouteOption, _changes, _legs_valid
    from .profile import legs_of

    options: list[RouteOption] = []
    seen: list[np.ndarray] = []
    landing_ok = np.zeros(ctx.lattice.n_levels, dtype=bool)
    for finder in finders:
        route = air_route(finder, xy if via is None else via, goal, L)
        if route is None:
            continue
        landing_ok[finder.pad_levels(float(goal[0]), float(goal[1]))] = True
        points = route.points
        if via is not None:
            points = np.vstack([[float(xy[0]), float(xy[1]), route.points[0, 2]], points])
        xy2 = points[:-1, :2]
        if any(len(s) == len(xy2) and np.allclose(s, xy2, atol=1e-9) for s in seen):
            continue
        seen.append(xy2)
        legs = legs_of(points, ctx.speeds)[:-1]
        legs2d = [(leg.points[:, :2].copy(), leg.cum.copy(), leg.v, leg.a, leg.duration)
                  for leg in legs]
        valid = _legs_valid(finder if via is None else ctx.finder, legs2d)
        if via is None:
            valid[:, L] = True
        elif not valid[:, L].all():
            continue
        corners = np.vstack([legs2d[0][0][0]] + [leg[0][-1] for leg in legs2d])
        options.append(RouteOption(L, legs2d, valid, corners, _changes(finder.lat, corners)))
    if not options:
        return None
    return Corridor(ctx.lattice, ctx.speeds, (float(xy[0]), float(xy[1])),
                    (float(goal[0]), float(goal[1])), options,
                    np.zeros(ctx.lattice.n_levels, dtype=bool), landing_ok,
                    ctx.linearisation_m, ctx.pad_dwell_s, ctx.shape)


def braked(leg: Leg, tau: float) -> Leg | None:
    """The leg cut short so that a drone flying it, ``tau`` s after its start, brakes at
    once and comes to rest: the same motion up to ``tau``, then the deceleration. None when
    it is already decelerating (its end is the nearest rest)."""
    from .profile import Leg as _Leg

    a, v, D = leg.a, leg.v, leg.duration
    t_acc = min(v / a, D / 2)
    if tau <= 0 or tau >= D - t_acc:
        return None
    if tau < t_acc:  # accelerating: a triangle peaking now
        v_now = a * tau
        L = a * tau * tau
        dur = 2.0 * tau
    else:  # cruising: decelerate from here
        v_now = v
        L = float(leg.arc(np.array([tau]))[0]) + v * v / (2.0 * a)
        dur = L / v + v / a
    if not 1e-6 < L < leg.length - 1e-6:
        return None
    cum = leg.cum
    k = int(np.searchsorted(cum, L, side="left"))
    f = (L - cum[k - 1]) / max(cum[k] - cum[k - 1], 1e-300)
    p = leg.points[k - 1] + f * (leg.points[k] - leg.points[k - 1])
    pts = np.vstack([leg.points[:k], p])
    cums = np.concatenate([cum[:k], [L]])
    return _Leg(pts, cums, float(v_now), a, float(dur))


# ============================================================================ the day
@dataclass
class DayReport:
    """What :func:`run_day` did: the final outcomes (demand order), the events, the
    metrics it adds and the constraints (placed) it planned against."""

    outcomes: list[FlightOutcome]
    events: list[Event]
    metrics: dict[str, Any]
    constraints: ConstraintSet


class _Day:
    def __init__(self, ctx: TrafficContext, outcomes: list[FlightOutcome], strat: Any,
                 cs: ConstraintSet, latency_s: float, demand: Demand) -> None:
        from .sipp import Actions

        self.ctx = ctx
        self.out = list(outcomes)
        self.index = {o.request.flight_id: k for k, o in enumerate(self.out)}
        self.cs = cs
        self.latency = latency_s
        self.separates = bool(getattr(strat, "separates", False))
        cfg = dict(getattr(strat, "config", {}))
        self.actions = Actions(*(bool(cfg.get(k, True)) for k in (
            "ground_delay", "hover", "level_choice", "level_change", "detour")))
        self.max_exp = int(cfg.get("max_expansions", 20000))
        self.res = DayReservations(ctx.shape)
        if self.separates:
            for k, o in enumerate(self.out):
                if o.accepted and o.pieces is not None:
                    self.res.add(o.pieces, k)
        self.events: list[Event] = []
        self.known: list[VolumeRef] = []
        self.ceiling = float(ctx.world.bounds[5])
        ends = [o.request.requested_departure_s for o in self.out]
        self.horizon = (max(ends, default=0.0) + 4.0 * ctx.max_delay_s
                        + 4 * 3600.0)
        self.ports = _ports(demand)
        self.finders: list[Any] = [ctx.finder]
        self.detours: dict[tuple, Corridor] = {}
        self.pubs: list[dict[str, Any]] = []

    # ------------------------------------------------------------------ publications
    def run(self) -> None:
        from ..geometry.constraints.timeutil import MAX_INSTANT_S

        restricting = self.cs.restricting()
        by_time: dict[float, list[int]] = {}
        for i, c in enumerate(restricting.constraints):
            t = 0.0 if c.published_s <= 0 else min(c.published_s + self.latency, MAX_INSTANT_S)
            by_time.setdefault(t, []).append(i)
        self.rcs = restricting
        for o in self.out:
            self.events.append(Event(0.0, o.request.flight_id, None,
                                     "planned" if o.accepted else "rejected",
                                     {} if o.accepted else {"reason": o.reason}))
        for t in sorted(by_time):
            self.publish(t, by_time[t])

    def publish(self, t_n: float, cidx: list[int]) -> None:
        t0 = time.perf_counter()
        c0 = time.process_time()
        ctx = self.ctx
        refs = [(i, k) for i in cidx for k in range(len(self.rcs.constraints[i].volumes))]
        for ref in refs:
            self.res.add_zone(zone_pieces(self.rcs, ref, t_n, self.horizon, ctx.shape,
                                          self.ceiling), ref[0])
        self.known += refs
        affected: list[tuple[int, str]] = []
        for k, o in enumerate(self.out):
            if not o.accepted or o.pieces is None:
                continue
            if o.arrival_s + ctx.pad_dwell_s <= t_n:
                continue
            cid = intent_meets(self.rcs, refs, o.pieces, t_n, ctx.shape, self.horizon)
            if cid is not None:
                affected.append((k, cid))
        grow = 2.0 * ctx.shape.reach + ctx.lattice.resolution
        self.finders = [ctx.finder]
        self.detours = {}
        if affected:
            from .routes import RouteFinder

            lat = masked_lattice(ctx.lattice, self.rcs, self.known, grow, ctx.shape.buffer_v)
            self.finders.append(RouteFinder(lat, ctx.model))
        for k, _ in affected:
            self.res.remove(k)
            o = self.out[k]
            if self.separates and o.departure_s < t_n and o.pieces is not None:
                # what an airborne flight is committed to stays reserved while others replan
                self.res.add(self.committed(k, t_n), k)

        def order(item: tuple[int, str]) -> tuple[bool, int, float, str]:
            o = self.out[item[0]]
            r = o.request
            return (o.departure_s >= t_n, -r.priority, r.requested_departure_s, r.flight_id)

        counts = dict.fromkeys(ACTIONS, 0)
        added_delay = added_m = 0.0
        for k, cid in sorted(affected, key=order):
            old = self.out[k]
            if old.departure_s >= t_n:
                new, action, detail = self.replan(k, t_n)
            else:
                new, action, detail = self.reroute(k, t_n)
            counts[action] += 1
            self.out[k] = new
            if new.accepted and old.plan is not None:
                added_delay += new.arrival_s - old.arrival_s
                added_m += new.length_m - old.length_m
            if new.accepted and new.pieces is not None and self.separates:
                self.res.remove(k)
                self.res.add(new.pieces, k)
            self.events.append(Event(t_n, old.request.flight_id, cid, action, detail))
        self.pubs.append({
            "t_s": t_n, "constraints": [self.rcs.constraints[i].id for i in cidx],
            "flights_affected": len(affected),
            **{a: n for a, n in counts.items() if a != "planned"},
            "added_delay_s": added_delay, "added_distance_m": added_m,
            "replanning_s": time.perf_counter() - t0,
            "replanning_cpu_s": time.process_time() - c0})

    # ------------------------------------------------------------------ on the ground
    def replan(self, k: int, t_n: float) -> tuple[FlightOutcome, str, dict[str, Any]]:
        from .corridor import Corridor, build_corridor
        from .sipp import plan_sipp

        ctx = self.ctx
        t0 = time.perf_counter()
        old = self.out[k]
        req = old.request
        corr0, solo = ctx.solo(req)
        assert solo is not None
        key = (req.start, req.goal)
        corr = self.detours.get(key)
        if corr is None:
            options = list(corr0.options)
            for finder in self.finders[1:]:
                extra = build_corridor(finder, ctx.speeds, req.start, req.goal,
                                       ctx.route_levels, ctx.linearisation_m, ctx.pad_dwell_s,
                                       ctx.shape)
                options += [o for o in extra.options if not any(
                    len(o.corners) == len(p.corners) and np.allclose(o.corners, p.corners)
                    for p in options)]
            # the corridor's own moves (and their intent pieces) are reused: its routes
            # come first, with their indices
            corr = self.detours[key] = Corridor(
                corr0.lattice, corr0.speeds, corr0.start, corr0.goal, options,
                corr0.takeoff_ok, corr0.landing_ok, corr0.linearisation_m, corr0.dwell_s,
                corr0.shape, dict(corr0._legs))
        dur, r, L = solo
        req_t = req.requested_departure_s
        lo = max(req_t, t_n)
        latest = req_t + ctx.max_delay_s
        plan = None
        if lo <= latest and not self._pads_shut(req, lo, latest, lo + dur,
                                                req_t + dur + ctx.max_delay_s):
            # deconflict's order: the solo trajectory at the first allowed departure, else
            # the search
            plan = corr0.direct_plan(r, L, lo)
            if self.conflict(ctx.pieces(plan)):
                plan, _ = plan_sipp(corr, self.res, lo, latest,
                                    req_t + dur + ctx.max_delay_s, (r, L), self.actions,
                                    self.max_exp)
        if plan is not None:
            pieces = ctx.pieces(plan)
            if self.conflict(pieces):
                plan = None
        if plan is None:
            why = (f"a constraint published during the day leaves no conflict-free "
                   f"trajectory within the maximum delay of {ctx.max_delay_s:g} s")
            out = ctx.reject(req, why, solo, t0)
            return dataclasses.replace(out, how="constraint"), "rejected", {"reason": why}
        new = ctx.accept(req, corr0, plan, solo, t0, how="replanned", pieces=pieces)
        if not new.accepted:
            return dataclasses.replace(new, how="constraint"), "rejected", {
                "reason": new.reason}
        return new, "replanned", {"departure_s": new.departure_s, "arrival_s": new.arrival_s}

    def _pads_shut(self, req: FlightRequest, dep_lo: float, dep_hi: float, arr_lo: float,
                   arr_hi: float) -> bool:
        """Whether a known volume holds the start pad through every departure of
        ``[dep_lo, dep_hi]`` or the goal pad through every arrival of ``[arr_lo, arr_hi]``
        (s): no plan can exist, and the search need not prove it."""
        z = self.res.zones
        for (x, y), lo, hi in ((req.start, dep_lo, dep_hi), (req.goal, arr_lo, arr_hi)):
            bad = z.unsafe_at(np.array([x, y, 0.0]), lo, hi)
            if len(bad) and bad[0, 0] <= lo and bad[-1, 1] >= hi and (
                    len(bad) == 1 or np.all(bad[1:, 0] <= bad[:-1, 1])):
                return True
        return False

    def conflict(self, pieces: np.ndarray) -> bool:
        if self.separates:
            return self.res.conflicts(pieces) >= 0
        return self.res.zones.conflicts(pieces) >= 0

    # ------------------------------------------------------------------ in the air
    def prefixes(self, k: int, t_n: float) -> list[tuple[list[Leg], list[float]]]:
        """The ways an airborne flight can come to rest after ``t_n``: its current leg to
        its end, and braking along it at once (when it is not already stopping); the one
        ending away from the known volumes first. Empty while it is landing."""
        from .profile import TimedPlan

        plan = self.out[k].plan
        assert plan is not None
        legs, starts = list(plan.legs), list(plan.starts)
        i = max(j for j in range(len(legs)) if starts[j] <= t_n)
        moving = starts[i] + legs[i].duration > t_n
        if i == len(legs) - 1 and moving:  # landing: abort it, back up its column
            cut = braked(legs[i], t_n - starts[i]) if legs[i].vertical else None
            if cut is None:
                return []
            from .profile import single_leg

            up = single_leg(np.array([cut.points[-1], legs[i].points[0]]), self.ctx.speeds)
            return [(legs[:i] + [cut, up], starts[:i] + [starts[i], starts[i] + cut.duration])]
        out = [(legs[: i + 1], starts[: i + 1])]
        if moving and not legs[i].vertical:
            cut = braked(legs[i], t_n - starts[i])
            if cut is not None:
                full = TimedPlan(tuple(out[0][0]), tuple(out[0][1]))
                end = full.arrival_s
                if self._intrudes(full, t_n) or len(self.res.zones.unsafe_at(
                        legs[i].points[-1], end, end + self.ctx.max_delay_s)):
                    # braking now first, then later along the leg (where a drone behind
                    # may not be), its whole length last
                    late = [braked(legs[i], t_n - starts[i] + dt) for dt in BRAKE_LATER_S]
                    out = [(legs[:i] + [c], starts[: i + 1]) for c in [cut, *late]
                           if c is not None] + out
                else:
                    out.append((legs[:i] + [cut], starts[: i + 1]))
        return out

    def _landing_clear(self, k: int, t_n: float) -> bool:
        """Whether flight ``k`` is landing at ``t_n`` and its landing (the rest of its plan)
        keeps clear of the known volumes: it goes on."""
        o = self.out[k]
        assert o.plan is not None and o.pieces is not None
        p = o.plan
        if not p.starts[-1] <= t_n < p.arrival_s:
            return False
        return self.res.zones.conflicts(o.pieces[o.pieces[:, T1] > t_n]) < 0

    def committed(self, k: int, t_n: float) -> np.ndarray:
        """The pieces an airborne flight may still fly before it can rest (every prefix's,
        after ``t_n``, each rest held to the latest prefix's end)."""
        from .profile import TimedPlan

        parts = []
        pre = [] if self._landing_clear(k, t_n) else self.prefixes(k, t_n)
        plan0 = self.out[k].plan
        assert plan0 is not None
        if len(pre) >= 2 and pre[0][0][-1] is not plan0.legs[len(pre[0][0]) - 1]:
            # its leg would meet a volume: it brakes, and only that is held (the drones
            # behind it on the same leg brake as well, keeping their distance)
            pre = pre[:1]
        if not pre:  # landing: the rest of its plan
            o = self.out[k]
            assert o.pieces is not None
            return o.pieces[o.pieces[:, T1] > t_n]
        end = max(s[-1] + g[-1].duration for g, s in pre)
        for legs, starts in pre:
            plan = TimedPlan(tuple(legs), tuple(starts))
            P = self.ctx.pieces(plan)
            parts.append(P[P[:, T1] > t_n])
            if plan.arrival_s < end:
                from .pieces import rest_pieces

                parts.append(rest_pieces(legs[-1].points[-1], plan.arrival_s, end,
                                         self.ctx.shape))
        return np.concatenate(parts)

    def reroute(self, k: int, t_n: float) -> tuple[FlightOutcome, str, dict[str, Any]]:
        from .sipp import plan_sipp

        ctx = self.ctx
        t0 = time.perf_counter()
        old = self.out[k]
        req = old.request
        plan = old.plan
        assert plan is not None
        self.res.remove(k)  # what it was committed to (reserved while others replanned)
        if self._landing_clear(k, t_n):
            self._readd(k, old)
            return old, "kept", {"reason": "landing clear of the volume when notified"}
        pre = self.prefixes(k, t_n)
        if not pre:
            self._readd(k, old)
            return old, "unresolved", {"reason": "landing when notified"}
        remaining = plan.arrival_s - t_n
        lv = np.asarray(ctx.lattice.levels, float)
        for prefix_legs, prefix_starts in pre:
            t_c = max(t_n, prefix_starts[-1] + prefix_legs[-1].duration)
            rest = prefix_legs[-1].points[-1]
            L = int(np.argmin(np.abs(lv - rest[2])))
            if abs(lv[L] - rest[2]) > 1e-6:
                continue
            plain: list[tuple[str, Sequence[float], float]] = [
                ("rerouted", req.goal, old.arrival_s + ctx.max_delay_s)]
            plain += [("diverted", p, t_c + 4.0 * remaining + ctx.max_delay_s)
                      for p in self._near_ports(rest, req.goal)]
            plain.append(("held", req.goal, self.horizon))
            tries: list[tuple[str, Sequence[float], float, tuple[float, float] | None]] = [
                (a, d, t, None) for a, d, t in plain]
            tries += [(a, d, t, e) for e in self._exits(rest) for a, d, t in plain[:-1]]
            for action, dest, latest, via in tries:
                corr = air_corridor(ctx, self.finders, rest[:2], dest, L, via)
                if corr is None:
                    continue
                tail, _ = plan_sipp(corr, self.res, t_c, t_c, latest, (0, L), self.actions,
                                    self.max_exp, airborne=L)
                if tail is None:
                    continue
                found = self._finish(k, prefix_legs, prefix_starts, tail, t_n, action, t0)
                if found is None:
                    continue
                new, action = found
                detail: dict[str, Any] = {"at": [float(v) for v in rest], "arrival_s":
                                          new.arrival_s}
                if via is not None:
                    detail["exit"] = [float(v) for v in via]
                if action == "diverted":
                    detail["vertiport"] = [float(dest[0]), float(dest[1])]
                    new = dataclasses.replace(new, reason=f"diverted to ({dest[0]:.1f}, "
                                              f"{dest[1]:.1f})")
                return new, action, detail
            tail = self._land_here(rest, t_c)
            if tail is not None:
                found = self._finish(k, prefix_legs, prefix_starts, tail, t_n, "landed", t0)
                if found is not None:
                    new = dataclasses.replace(found[0], reason=f"landed at ({rest[0]:.1f}, "
                                              f"{rest[1]:.1f})")
                    return new, "landed", {"at": [float(v) for v in rest],
                                           "arrival_s": new.arrival_s}
        self._readd(k, old)
        return old, "unresolved", {"reason": "no re-route, hold, diversion or landing fits"}

    def _finish(self, k: int, prefix_legs: list[Leg], prefix_starts: list[float],
                tail: TimedPlan, t_n: float, action: str, t0: float
                ) -> tuple[FlightOutcome, str] | None:
        """The flight's prefix then ``tail``, accepted (certified, its intent free after
        ``t_n``), and the action it amounts to; None when it fails."""
        from .profile import TimedPlan

        ctx = self.ctx
        old = self.out[k]
        corr0, solo = ctx.solo(old.request)
        assert solo is not None
        full = TimedPlan(tuple(prefix_legs) + tail.legs, tuple(prefix_starts) + tail.starts)
        pieces = ctx.pieces(full)
        if self.conflict(pieces[pieces[:, T1] > t_n]):
            return None
        new = ctx.accept(old.request, corr0, full, solo, t0, how=action, pieces=pieces)
        if not new.accepted:
            return None
        if action == "rerouted" and tail.hover_s > 1e-6:
            action = "held"
        return new, action

    def _land_here(self, at: np.ndarray, t_c: float) -> TimedPlan | None:
        """Landing straight down from ``at`` (its column certified: the point's own cell is
        its terminal), at the earliest time after ``t_c`` its intent and the hover before it
        are free, within the maximum delay; None."""
        from ._sipp_kernels import earliest_free
        from .pieces import leg_pieces, rest_pieces
        from .profile import TimedPlan, single_leg

        ctx = self.ctx
        per, _ = ctx.finder.pad(float(at[0]), float(at[1]))
        L = int(np.argmin(np.abs(np.asarray(ctx.lattice.levels) - at[2])))
        term = per[L]
        if term is None or math.hypot(term.attach[0] - at[0], term.attach[1] - at[1]) > 1e-6:
            return None
        leg = single_leg(np.array([at, [at[0], at[1], 0.0]]), ctx.speeds)
        P = leg_pieces(leg, ctx.linearisation_m, ctx.shape)
        if ctx.pad_dwell_s > 0:
            P = np.concatenate([P, rest_pieces(leg.points[-1], leg.duration,
                                               leg.duration + ctx.pad_dwell_s, ctx.shape)])
        hi = t_c + ctx.max_delay_s
        res = self.res if self.separates else self.res.zones
        tau = earliest_free(res.bad_departures(P, t_c, hi), t_c, hi)
        if not math.isfinite(tau):
            return None
        if tau > t_c + 1e-9 and len(res.unsafe_at(at, t_c, tau)):
            return None
        return TimedPlan((leg,), (float(tau),))

    def _exits(self, at: np.ndarray) -> list[tuple[float, float]]:
        """Points just outside the masked ring of the known volumes near ``at`` (m), straight
        out along eight headings, inside the world, nearest first: the ways out of a volume
        that will be active soon."""
        import shapely

        ctx = self.ctx
        grow = 2.0 * ctx.shape.reach + 2.0 * ctx.lattice.resolution
        p = shapely.Point(float(at[0]), float(at[1]))
        near = [self.rcs.volume(r).geometry.buffer(grow) for r in self.known
                if at[2] < self.rcs.volume(r).upper_m + ctx.shape.buffer_v]
        near = [g for g in near if g.contains(p)]
        if not near:
            return []
        ring = shapely.union_all(near)
        xmin, ymin, _, xmax, ymax, _ = ctx.world.bounds
        out = []
        for a in np.arange(8) * (math.pi / 4):
            d = np.array([math.cos(a), math.sin(a)])
            far = np.asarray(at[:2], float) + d * 1e4
            cut = shapely.LineString([at[:2], far]).intersection(ring.boundary)
            pts = [np.asarray(q.coords[0]) for q in getattr(cut, "geoms", [cut])
                   if not q.is_empty and q.geom_type == "Point"]
            if not pts:
                continue
            e = min(pts, key=lambda q: float(np.hypot(*(q - at[:2])))) + d * ctx.lattice.resolution
            if xmin < e[0] < xmax and ymin < e[1] < ymax:
                out.append((float(np.hypot(*(e - at[:2]))), (float(e[0]), float(e[1]))))
        return [e for _, e in sorted(out)]

    def _readd(self, k: int, o: FlightOutcome) -> None:
        if self.separates and o.pieces is not None:
            self.res.remove(k)
            self.res.add(o.pieces, k)

    def _intrudes(self, plan: TimedPlan, t_n: float) -> bool:
        pieces = self.ctx.pieces(plan)
        return self.res.zones.conflicts(pieces[pieces[:, T1] > t_n]) >= 0

    def _near_ports(self, at: np.ndarray, goal: Sequence[float]) -> list[tuple[float, float]]:
        d = [(math.hypot(x - at[0], y - at[1]), (x, y)) for x, y in self.ports
             if math.hypot(x - goal[0], y - goal[1]) > 1e-6]
        return [p for _, p in sorted(d)[:DIVERT_CANDIDATES]]


def _ports(demand: Demand) -> list[tuple[float, float]]:
    if demand.vertiports:
        return [(v.x, v.y) for v in demand.vertiports]
    pts = {(f.start[0], f.start[1]) for f in demand.flights}
    pts |= {(f.goal[0], f.goal[1]) for f in demand.flights}
    return sorted(pts)


def run_day(ctx: TrafficContext, outcomes: Sequence[FlightOutcome], strat: Any,
            constraints: ConstraintSet, latency_s: float, demand: Demand) -> DayReport:
    """Handle every publication of ``constraints`` (placed in ``ctx.world``) over the day's
    ``outcomes`` (their pieces made; see the module docstring)."""
    day = _Day(ctx, list(outcomes), strat, constraints, latency_s, demand)
    day.run()
    counts = {a: sum(1 for e in day.events if e.action == a and e.constraint_id is not None)
              for a in ACTIONS}
    affected = {e.flight_id for e in day.events if e.constraint_id is not None}
    pubs = day.pubs
    rep = [p["replanning_s"] for p in pubs]
    cpu = [p["replanning_cpu_s"] for p in pubs]
    metrics: dict[str, Any] = {
        "constraints_file": constraints.source,
        "constraints": len(constraints),
        "notify_latency_s": latency_s,
        "publications": pubs,
        "flights_affected": len(affected),
        "flights_replanned": counts["replanned"],
        "flights_rerouted": counts["rerouted"],
        "flights_held": counts["held"],
        "flights_diverted": counts["diverted"],
        "flights_landed": counts["landed"],
        "flights_kept": counts["kept"],
        "flights_rejected_by_constraint": counts["rejected"],
        "flights_unresolved": counts["unresolved"],
        "constraint_added_delay_s": sum(p["added_delay_s"] for p in pubs),
        "constraint_added_distance_m": sum(p["added_distance_m"] for p in pubs),
        "replanning_time_max_s": max(rep, default=0.0),
        "replanning_time_total_s": sum(rep),
        "replanning_cpu_max_s": max(cpu, default=0.0),
    }
    return DayReport(day.out, day.events, metrics, constraints)


def effective(cs: ConstraintSet, latency_s: float) -> ConstraintSet:
    """The restricting constraints as the traffic knows them: each from its notification
    (``published_s + latency``, or 0 for those known before the day) on."""
    def from_notice(c: Any) -> Any:
        t = 0.0 if c.published_s <= 0 else c.published_s + latency_s
        if t <= 0.0:
            return c
        vols = tuple(dataclasses.replace(v, time_start=t if v.time_start is None
                                         else max(v.time_start, t)) for v in c.volumes)
        return dataclasses.replace(c, volumes=vols)

    r = cs.restricting()
    return dataclasses.replace(r, constraints=tuple(from_notice(c) for c in r.constraints))


def constraint_intrusions(cs: ConstraintSet, latency_s: float,
                          rows: dict[str, tuple[np.ndarray, np.ndarray]]) -> list[Any]:
    """Every time a trajectory (``{flight_id: (t, xyz)}``) is inside a restricting volume
    while active after its notification, exactly (``spacetime.intrusions``)."""
    from ..geometry.constraints import TimedPieces, intrusions

    eff = effective(cs, latency_s)
    out = []
    for fid, (t, p) in rows.items():
        if len(t) < 2:
            continue
        for x in intrusions(eff, TimedPieces.from_rows(t, p)):
            out.append((fid, x))
    return out


def busy_constraints(demand: Demand, n: int = 5, *, radius_m: float = 120.0,
                     lead_s: float = 60.0, duration_s: float = 600.0, cell_m: float = 200.0,
                     upper_m: float = 1000.0, seed: int = 0) -> dict[str, Any]:
    """A ``utm-constraints/1`` document of ``n`` prohibited volumes over the busiest places
    of ``demand`` (where most straight start-goal lines pass, ``cell_m`` apart at least),
    circles and squares of ``radius_m`` (m) from the ground to ``upper_m``, published at
    evenly spread times of its departure window and active ``lead_s`` later for
    ``duration_s`` (s)."""
    rng = np.random.default_rng(seed)
    fl = demand.flights
    if not fl:
        return {"format": "utm-constraints/1", "constraints": []}
    pts = []
    for f in fl:
        u = np.linspace(0.0, 1.0, 21)[:, None]
        pts.append(np.asarray(f.start, float) + u * (np.asarray(f.goal, float)
                                                     - np.asarray(f.start, float)))
    P = np.concatenate(pts)
    keys, counts = np.unique(np.floor(P / cell_m).astype(np.int64), axis=0,
                             return_counts=True)
    chosen: list[np.ndarray] = []
    for k in np.argsort(-counts, kind="stable"):
        c = (keys[k] + 0.5) * cell_m
        if all(np.hypot(*(c - q)) >= 2.0 * cell_m for q in chosen):
            chosen.append(c)
        if len(chosen) == n:
            break
    t = np.array([f.requested_departure_s for f in fl])
    t0, t1 = float(t.min()), float(t.max())
    pubs = np.linspace(t0, t1, len(chosen) + 2)[1:-1]
    out = []
    for i, (c, tp) in enumerate(zip(chosen, pubs, strict=False)):
        c = c + rng.uniform(-0.1, 0.1, 2) * cell_m
        vol: dict[str, Any] = {"altitude_lower": 0.0, "altitude_upper": upper_m,
                               "time_start": float(tp + lead_s),
                               "time_end": float(tp + lead_s + duration_s)}
        if i % 2 == 0:
            vol["outline_circle"] = {"center": [float(c[0]), float(c[1])],
                                     "radius": radius_m}
        else:
            r = radius_m
            vol["outline_polygon"] = [[float(c[0] + dx), float(c[1] + dy)]
                                      for dx, dy in ((-r, -r), (r, -r), (r, r), (-r, r))]
        out.append({"id": f"busy-{i + 1}", "name": f"busy area {i + 1}",
                    "restriction": "prohibited", "published_s": float(tp), "volumes": [vol]})
    return {"format": "utm-constraints/1", "constraints": out}
