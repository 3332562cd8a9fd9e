"""Speed profiles: a route becomes the follower's timed legs, and timed legs become 4D rows.

The route follower (:class:`utm_toolkit.sim.reference.RouteReference`, what ``utm simulate``
flies) splits a route at every corner of 10 deg or more and flies each leg rest to rest with
a trapezoidal speed profile (acceleration ``max_accel``; speed limited by the cruise speed
horizontally and by the climb/descent limits vertically). Traffic uses the same legs, taken
from :class:`RouteReference` itself, so a flight without waits has exactly the timing
``utm simulate`` flies. A wait (ground delay before take-off, or a hover at a leg's end) is a
gap between legs: the drone is at rest there anyway.

A 4D trajectory (the contract: rows ``t, x, y, z``, constant velocity between rows) cannot hold
the trapezoid's accelerations exactly, so each acceleration and deceleration phase is split
into pieces short enough that the chord stays within ``linearisation_m`` of the true
position (``a dt^2 / 8``); the rows sit exactly on the profile, at the phase changes, at
every bend inside a leg, and at the split points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError

#: Default bound (m) between a 4D trajectory row chord and the follower's reference.
LINEARISATION_M = 0.25


@dataclass(frozen=True)
class Speeds:
    """The follower's limits (m/s, m/s^2) for one vehicle."""

    cruise_m_s: float
    climb_m_s: float
    descent_m_s: float
    accel_m_s2: float

    def __post_init__(self) -> None:
        for k in ("cruise_m_s", "climb_m_s", "descent_m_s", "accel_m_s2"):
            v = float(getattr(self, k))
            if not math.isfinite(v) or v <= 0:
                raise InputError(f"speed profile {k} = {v!r} must be a number > 0")

    @staticmethod
    def of_vehicle(vehicle: object, cruise_m_s: float | None = None) -> Speeds:
        """The preset's cruise (or ``cruise_m_s``), climb, descent and acceleration limits."""
        from ..dynamics.quad import load_vehicle

        v = load_vehicle(vehicle)  # type: ignore[arg-type]
        cruise = v.cruise_speed_m_s if cruise_m_s is None else float(cruise_m_s)
        return Speeds(cruise, v.max_climb_m_s, v.max_descent_m_s, v.max_accel_m_s2)


@dataclass(frozen=True, eq=False)
class Leg:
    """One rest-to-rest move: ``points`` (k, 3) m, ``cum`` (k,) arc length (m), peak speed
    ``v`` (m/s), acceleration ``a`` (m/s^2), ``duration`` (s)."""

    points: np.ndarray
    cum: np.ndarray
    v: float
    a: float
    duration: float

    @property
    def length(self) -> float:
        """Arc length of the leg (m)."""
        return float(self.cum[-1])

    @property
    def start(self) -> np.ndarray:
        """The first point (3,) m."""
        return self.points[0]

    @property
    def end(self) -> np.ndarray:
        """The last point (3,) m."""
        return self.points[-1]

    @property
    def vertical(self) -> bool:
        """Whether the leg ends straight above or below its start (a climb or descent)."""
        d = self.points[-1] - self.points[0]
        return bool(math.hypot(d[0], d[1]) < 1e-9)

    def arc(self, tau: np.ndarray) -> np.ndarray:
        """Arc length (m) reached ``tau`` s after the leg starts (clipped to the leg)."""
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, self.duration)
        a, v, D, L = self.a, self.v, self.duration, self.length
        t_acc = v / a
        t_dec = D - t_acc
        s = np.where(tau < t_acc, 0.5 * a * tau**2,
                     np.where(tau < t_dec, 0.5 * a * t_acc**2 + v * (tau - t_acc),
                              L - 0.5 * a * (D - tau) ** 2))
        return np.clip(s, 0.0, L)  # type: ignore[no-any-return]

    def position(self, tau: np.ndarray) -> np.ndarray:
        """Positions (n, 3) m at ``tau`` s after the start (the follower's reference)."""
        s = np.atleast_1d(self.arc(tau))
        k = np.clip(np.searchsorted(self.cum, s, side="right") - 1, 0, len(self.cum) - 2)
        seg = self.points[k + 1] - self.points[k]
        seg_len = np.maximum(self.cum[k + 1] - self.cum[k], 1e-300)
        return self.points[k] + seg * ((s - self.cum[k]) / seg_len)[:, None]  # type: ignore[no-any-return]

    def time_of_arc(self, s: float) -> float:
        """Inverse of :meth:`arc` (s) for ``0 <= s <= length``."""
        a, v, D, L = self.a, self.v, self.duration, self.length
        t_acc = v / a
        s_acc = 0.5 * a * t_acc**2
        if s <= s_acc:
            return math.sqrt(max(0.0, 2.0 * s / a))
        if s <= L - s_acc:
            return t_acc + (s - s_acc) / v
        return D - math.sqrt(max(0.0, 2.0 * (L - s) / a))

    def rel_rows(self, linearisation_m: float = LINEARISATION_M
                 ) -> tuple[np.ndarray, np.ndarray]:
        """The leg's 4D rows relative to its start: times (m,) s from the start and
        positions (m, 3) m (exactly on the profile; first and last are the end points).
        Cached per linearisation; a translated leg's are its prototype's, moved."""
        base = self.__dict__.get("_proto")
        if base is not None:
            proto, off = base
            tau, p = proto.rel_rows(linearisation_m)
            return tau, p + off
        cache: dict[float, tuple[np.ndarray, np.ndarray]] = self.__dict__.setdefault(
            "_rows", {})
        hit = cache.get(linearisation_m)
        if hit is None:
            tau = self.breakpoints(linearisation_m)
            p = self.position(tau)
            p[0] = self.points[0]
            p[-1] = self.points[-1]
            tau.flags.writeable = False
            p.flags.writeable = False
            hit = cache[linearisation_m] = (tau, p)
        return hit

    @property
    def prototype(self) -> tuple[Leg, np.ndarray]:
        """The leg this one is a translation of and the offset (m), or itself and 0."""
        base = self.__dict__.get("_proto")
        return base if base is not None else (self, np.zeros(3))

    def translated(self, offset: np.ndarray | Sequence[float]) -> Leg:
        """The same leg moved by ``offset`` (m): same timing; its rows and intent pieces are
        the prototype's (cached there), moved when asked for, so the many translations of
        one prototype hold no copies."""
        off = np.asarray(offset, dtype=float).reshape(3)
        proto, base = self.prototype
        leg = Leg(self.points + off, self.cum, self.v, self.a, self.duration)
        leg.__dict__["_proto"] = (proto, base + off)
        return leg

    def breakpoints(self, linearisation_m: float = LINEARISATION_M) -> np.ndarray:
        """Times (s from the leg's start) of its 4D rows: phase changes, bends, and splits of
        the acceleration phases so each chord stays within ``linearisation_m``."""
        a, v, D = self.a, self.v, self.duration
        t_acc = min(v / a, D / 2)
        n = max(1, math.ceil(t_acc * math.sqrt(a / (8.0 * linearisation_m)) - 1e-9))
        acc = np.linspace(0.0, t_acc, n + 1)
        taus = [acc, D - acc[::-1]]
        if len(self.cum) > 2:
            taus.append(np.array([self.time_of_arc(float(s)) for s in self.cum[1:-1]]))
        t = np.unique(np.clip(np.concatenate(taus), 0.0, D))
        keep = np.concatenate([[True], np.diff(t) > 1e-9])
        t = t[keep]
        t[-1] = D
        return t  # type: ignore[no-any-return]


def _leg_from_reference(rl: Any) -> Leg:
    pts = np.asarray(rl.points, dtype=np.float64)
    cum = np.asarray(rl.cum, dtype=np.float64)
    return Leg(pts, cum, float(rl.v), float(rl.a), float(rl.duration))


def legs_of(points: np.ndarray | Sequence[Sequence[float]], speeds: Speeds) -> list[Leg]:
    """The follower's legs of a route polyline (m), exactly as :class:`RouteReference`
    splits and times them."""
    from ..sim.reference import RouteReference

    ref = RouteReference(np.asarray(points, dtype=float), speeds.cruise_m_s, speeds.climb_m_s,
                         speeds.descent_m_s, speeds.accel_m_s2, t0_s=0.0)
    return [_leg_from_reference(rl) for rl in ref.legs]


def single_leg(points: np.ndarray | Sequence[Sequence[float]], speeds: Speeds) -> Leg:
    """One leg through ``points`` (a straight or gently bent run the follower flies without
    stopping), timed by :class:`RouteReference`.

    Raises
    ------
    InputError
        When the follower would split the points into several legs.
    """
    legs = legs_of(points, speeds)
    if len(legs) != 1:
        raise InputError(f"points {np.asarray(points).tolist()} make {len(legs)} legs, not one")
    return legs[0]


@dataclass(frozen=True, eq=False)
class TimedPlan:
    """A flight as timed legs: leg ``i`` starts at ``starts[i]`` (s from the scenario start)
    and the drone is at rest between legs. Airborne from ``starts[0]`` to the end."""

    legs: tuple[Leg, ...]
    starts: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.legs) != len(self.starts) or not self.legs:
            raise InputError("a timed plan needs one start time per leg, and at least one leg")
        for i in range(1, len(self.legs)):
            if self.starts[i] < self.starts[i - 1] + self.legs[i - 1].duration - 1e-9:
                raise InputError(f"leg {i} starts before leg {i - 1} ends")

    @property
    def departure_s(self) -> float:
        """Take-off time (s): the first leg's start."""
        return float(self.starts[0])

    @property
    def arrival_s(self) -> float:
        """Arrival time (s): the end of the last leg."""
        return float(self.starts[-1] + self.legs[-1].duration)

    @property
    def length_m(self) -> float:
        """Flown length (m): the sum of the legs' arc lengths."""
        return float(sum(leg.length for leg in self.legs))

    @property
    def hover_s(self) -> float:
        """Time spent waiting in the air between legs (s)."""
        ends = [s + leg.duration for s, leg in zip(self.starts, self.legs, strict=True)]
        gaps = (self.starts[i + 1] - ends[i] for i in range(len(self.legs) - 1))
        return float(sum(g for g in gaps if g > 1e-9))  # round-off of back-to-back legs is 0

    def waypoints(self) -> np.ndarray:
        """The route polyline (m): every leg's points, shared ends once."""
        parts = [self.legs[0].points]
        parts += [leg.points[1:] for leg in self.legs[1:]]
        return np.concatenate(parts)

    def shifted(self, dt: float) -> TimedPlan:
        """The same plan ``dt`` s later (earlier when negative)."""
        return TimedPlan(self.legs, tuple(s + dt for s in self.starts))

    def rows(self, linearisation_m: float = LINEARISATION_M) -> tuple[np.ndarray, np.ndarray]:
        """The 4D trajectory rows: times (n,) s and positions (n, 3) m."""
        ts: list[np.ndarray] = []
        ps: list[np.ndarray] = []
        for s, leg in zip(self.starts, self.legs, strict=True):
            tau, p = leg.rel_rows(linearisation_m)
            ts.append(s + tau)
            ps.append(p)
        t = np.concatenate(ts)
        p = np.concatenate(ps)
        # a leg's last row and the next leg's first row coincide when there is no wait
        keep = np.concatenate([[True], (np.diff(t) > 1e-9)
                               | (np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9)])
        return t[keep], p[keep]

    def position(self, t: np.ndarray) -> np.ndarray:
        """The follower's reference position (n, 3) m at times ``t`` (s); at rest between
        legs, at the start before departure and at the goal after arrival."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.repeat(self.legs[0].points[:1], len(t), axis=0)
        for s, leg in zip(self.starts, self.legs, strict=True):
            after = t >= s
            out[after] = leg.points[-1]
            m = after & (t < s + leg.duration)
            if m.any():
                out[m] = leg.position(t[m] - s)
        return out

