"""The corridor of one origin-destination pair: candidate routes, the levels each can use,
and the timed moves a flight through it is made of.

A :class:`Corridor` holds a few solo routes between two pads, each found on a different
flight level (a low level's route follows the streets and is usually valid on every level
above it; a high level's route is more direct but only valid where it was found). Every
horizontal segment is checked on every level against the lattice (it must only cross
unrestricted cells, :func:`~utm_toolkit.geometry.freespace.traverse.segments_free`), and the
segments at the pads, which the lattice may refuse where a pad's cell is restricted, exactly
against the clearance model; the pads' columns are their terminals' (certified exactly), the
level changes at each leg end come from the lattice's column restrictions. Moves are
:class:`~.profile.Leg`: take-off, the route's horizontal legs at a level, level changes,
landing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from .pieces import IntentShape, leg_pieces, rest_pieces
from .profile import LINEARISATION_M, Leg, Speeds, TimedPlan, legs_of, single_leg
from .routes import RouteFinder

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.freespace import Lattice


@dataclass(eq=False)
class RouteOption:
    """One 2D route of a corridor: its horizontal legs (2D points, timing) and validity."""

    found_level: int
    legs2d: list[tuple[np.ndarray, np.ndarray, float, float, float]]  # (xy, cum, v, a, dur)
    valid: np.ndarray  # [k, L] bool: leg k usable at level L
    corners: np.ndarray  # (K + 1, 2): leg ends, from above the start pad to above the goal
    change_ok: np.ndarray  # [k, L] bool: level change L <-> L + 1 allowed at corner k
    suffix_s: np.ndarray = field(default_factory=lambda: np.zeros(1))  # [k] legs k.. (s)

    def __post_init__(self) -> None:
        d = np.array([leg[4] for leg in self.legs2d], dtype=float)
        self.suffix_s = np.concatenate([np.cumsum(d[::-1])[::-1], [0.0]])

    @property
    def n_legs(self) -> int:
        """The number of horizontal legs."""
        return len(self.legs2d)

    def levels_all_valid(self) -> np.ndarray:
        """Levels on which every leg is usable."""
        return np.flatnonzero(self.valid.all(axis=0))

    def length2d(self) -> float:
        """Horizontal length (m) of the route: the sum of its legs'."""
        return float(sum(leg[1][-1] for leg in self.legs2d))


@dataclass(eq=False)
class Corridor:
    """Candidate routes between ground points ``start`` and ``goal`` (m) on a lattice, and
    the moves built from them (cached)."""

    lattice: Lattice
    speeds: Speeds
    start: tuple[float, float]
    goal: tuple[float, float]
    options: list[RouteOption]
    takeoff_ok: np.ndarray  # [L] bool
    landing_ok: np.ndarray  # [L] bool
    linearisation_m: float = LINEARISATION_M
    #: after landing, the pad stays taken this long (s): the landing's pieces include it
    dwell_s: float = 0.0
    #: the intents' buffers and piece sizes
    shape: IntentShape = field(default_factory=lambda: IntentShape(15.0, 5.0))
    _legs: dict[tuple, Leg] = field(default_factory=dict, repr=False)

    # ------------------------------------------------------------------ moves
    def horizontal(self, r: int, k: int, L: int) -> Leg:
        """Horizontal leg ``k`` of route ``r`` flown at level index ``L`` (cached)."""
        key = ("h", r, k, L)
        leg = self._legs.get(key)
        if leg is None:
            proto = self._legs.get(("h", r, k))
            if proto is None:
                xy, cum, v, a, dur = self.options[r].legs2d[k]
                pts = np.column_stack([xy, np.zeros(len(xy))])
                proto = self._legs[("h", r, k)] = Leg(pts, cum, v, a, dur)
            leg = self._legs[key] = proto.translated((0.0, 0.0, self.lattice.levels[L]))
        return leg

    def vertical(self, xy: tuple[float, float] | np.ndarray, z0: float, z1: float) -> Leg:
        """A vertical move at ``xy`` from altitude ``z0`` to ``z1`` (m)."""
        key = ("v", float(xy[0]), float(xy[1]), float(z0), float(z1))
        leg = self._legs.get(key)
        if leg is None:
            proto = _vertical_proto(self.speeds, float(z0), float(z1))
            leg = self._legs[key] = proto.translated((xy[0], xy[1], 0.0))
        return leg

    def takeoff(self, L: int) -> Leg:
        """The climb from the ground at ``start`` to level index ``L``."""
        return self.vertical(self.start, 0.0, self.lattice.levels[L])

    def landing(self, L: int) -> Leg:
        """The descent from level index ``L`` to the ground at ``goal``."""
        return self.vertical(self.goal, self.lattice.levels[L], 0.0)

    def change(self, r: int, k: int, L0: int, L1: int) -> Leg:
        """The vertical move from level index ``L0`` to ``L1`` at corner ``k`` of route ``r``."""
        c = self.options[r].corners[k]
        return self.vertical(c, self.lattice.levels[L0], self.lattice.levels[L1])

    def pieces(self, leg: Leg) -> np.ndarray:
        """The move's intent pieces relative to its start (:func:`.pieces.leg_pieces`); a
        landing also holds the pad for :attr:`dwell_s` after touchdown (at rest). Made
        when asked for from the prototype's (cached there)."""
        P = leg_pieces(leg, self.linearisation_m, self.shape)
        if self.dwell_s > 0 and leg.vertical and leg.points[-1, 2] <= 1e-9 < leg.points[0, 2]:
            return np.concatenate([P, rest_pieces(leg.points[-1], leg.duration,
                                                  leg.duration + self.dwell_s, self.shape)])
        return P

    # ------------------------------------------------------------------ plans
    def direct_plan(self, r: int, L: int, departure_s: float) -> TimedPlan:
        """Take off at ``departure_s``, fly route ``r`` at level ``L``, land; no waits."""
        legs = [self.takeoff(L)] + [self.horizontal(r, k, L)
                                    for k in range(self.options[r].n_legs)] + [self.landing(L)]
        starts = np.concatenate([[0.0], np.cumsum([leg.duration for leg in legs[:-1]])])
        return TimedPlan(tuple(legs), tuple(float(departure_s + s) for s in starts))

    def direct_duration(self, r: int, L: int) -> float:
        """Duration (s) of route ``r`` flown at level index ``L`` without waits, take-off and
        landing included."""
        opt = self.options[r]
        return (self.takeoff(L).duration + sum(leg[4] for leg in opt.legs2d)
                + self.landing(L).duration)

    def direct_choices(self) -> list[tuple[float, int, int]]:
        """``(duration s, route, level)`` of every route flown at one level, fastest first."""
        out = []
        for r, opt in enumerate(self.options):
            for L in opt.levels_all_valid():
                if self.takeoff_ok[L] and self.landing_ok[L]:
                    out.append((self.direct_duration(r, int(L)), r, int(L)))
        out.sort()
        return out

    def remaining(self, r: int, k: int) -> float:
        """Time (s) of route ``r``'s horizontal legs from corner ``k`` on, without waits."""
        return float(self.options[r].suffix_s[k])


def build_corridor(finder: RouteFinder, speeds: Speeds, start: tuple[float, float],
                   goal: tuple[float, float], route_levels: tuple[int, ...],
                   linearisation_m: float = LINEARISATION_M, dwell_s: float = 0.0,
                   shape: IntentShape | None = None) -> Corridor:
    """Routes between two ground points found on ``route_levels`` (duplicates of an earlier
    route dropped), with every leg's validity on every level."""
    lat = finder.lat
    takeoff_ok = np.zeros(lat.n_levels, dtype=bool)
    takeoff_ok[finder.pad_levels(*start)] = True
    landing_ok = np.zeros(lat.n_levels, dtype=bool)
    landing_ok[finder.pad_levels(*goal)] = True
    options: list[RouteOption] = []
    seen: list[np.ndarray] = []
    for Lr in route_levels:
        if not (takeoff_ok[Lr] and landing_ok[Lr]):
            continue
        route = finder.route(start, goal, Lr)
        if route is None:
            continue
        xy = route.path2d
        same = [i for i, s in enumerate(seen)
                if len(s) == len(xy) and np.allclose(s, xy, atol=1e-9)]
        if same:
            # found again at this level: valid here by construction, like where first found
            options[same[0]].valid[:, Lr] = True
            continue
        seen.append(xy)
        legs = legs_of(route.points, speeds)
        horiz = legs[1:-1]
        legs2d = [(leg.points[:, :2].copy(), leg.cum.copy(), leg.v, leg.a, leg.duration)
                  for leg in horiz]
        valid = _legs_valid(finder, legs2d)
        # found there: free segments or certified attach legs, safe by construction
        valid[:, Lr] = True
        corners = np.vstack([legs2d[0][0][0]] + [leg[0][-1] for leg in legs2d])
        options.append(RouteOption(int(Lr), legs2d, valid, corners,
                                   _changes(lat, corners)))
    return Corridor(lat, speeds, start, goal, options, takeoff_ok, landing_ok, linearisation_m,
                    dwell_s, shape if shape is not None else IntentShape(15.0, 5.0))


def _legs_valid(finder: RouteFinder, legs2d: list[tuple[np.ndarray, np.ndarray, float, float,
                                                         float]]) -> np.ndarray:
    """``[k, L]``: whether every segment of leg k keeps the margin at level L: on the
    lattice, or (the first and last segments, which join the pads) exactly."""
    from ..geometry.clearance import TOL_M
    from ..geometry.freespace.traverse import segments_free

    lat = finder.lat
    pts = np.concatenate([leg[0] for leg in legs2d])
    sizes = [len(leg[0]) for leg in legs2d]
    ox, oy = lat.origin
    # consecutive legs share their corner point, so segment k0 + n - 1 (from a leg's last
    # point to the next leg's first) has no length and belongs to no leg
    seg = segments_free(lat.blocked, float(ox), float(oy), float(lat.resolution),
                        np.ascontiguousarray(pts))
    for i in (0, len(pts) - 2):  # the pads' segments, where the lattice may say no
        if len(pts) < 2 or seg[i].all():
            continue
        a = np.column_stack([np.repeat(pts[i:i + 1], lat.n_levels, 0), lat.levels])
        b = np.column_stack([np.repeat(pts[i + 1:i + 2], lat.n_levels, 0), lat.levels])
        seg[i] |= finder.model.segments_keep(a, b, TOL_M)
    out = np.zeros((len(legs2d), lat.n_levels), dtype=bool)
    k0 = 0
    for k, n in enumerate(sizes):
        rows = seg[k0:k0 + n - 1]
        out[k] = rows.all(axis=0) if len(rows) else True
        k0 += n
    return out


def _cells(lat: Lattice, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    iy, ix = lat.cells_of(xy)
    _, ny, nx = lat.shape
    inside = (iy >= 0) & (iy < ny) & (ix >= 0) & (ix < nx)
    return np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1), inside


def _changes(lat: Lattice, corners: np.ndarray) -> np.ndarray:
    """[k, L]: whether the level change L <-> L + 1 at corner k keeps the margin."""
    iy, ix, inside = _cells(lat, corners)
    out = np.zeros((len(corners), lat.n_levels), dtype=bool)
    for L in range(lat.n_levels - 1):
        out[:, L] = lat.column_free(L, L + 1)[iy, ix] & inside
    return out


@lru_cache(maxsize=4096)
def _vertical_proto(speeds: Speeds, z0: float, z1: float) -> Leg:
    """The vertical leg from (0, 0, z0) to (0, 0, z1), timed by the follower (cached by
    value: every vertical move between two altitudes has the same timing)."""
    return single_leg(np.array([[0.0, 0.0, z0], [0.0, 0.0, z1]]), speeds)


def heading_level(start: tuple[float, float], goal: tuple[float, float], n_levels: int) -> int:
    """The `layers` rule: the level whose heading sector holds the start -> goal heading
    (sector i covers [i, i + 1) x 360 / n deg, heading clockwise from north)."""
    hd = math.degrees(math.atan2(goal[0] - start[0], goal[1] - start[1])) % 360.0
    return min(int(hd // (360.0 / n_levels)), n_levels - 1)
