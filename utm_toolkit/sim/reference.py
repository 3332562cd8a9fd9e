"""Time-parametrised reference along a route polyline.

Choice (explained): rather than a waypoint follower with an acceptance radius, the route is
turned into a reference ``p(t), v(t), a(t)`` that moves *along the planned polyline itself*:
consecutive nearly collinear segments (grid routes have many) are merged into legs, and each
leg is flown with a trapezoidal speed profile from rest to rest (acceleration ``max_accel``,
speed limited by the cruise speed horizontally and by the climb/descent limits vertically).
Stopping at every real corner keeps the reference exactly on the certified route, so the
cross-track error measures the controller alone and the route's clearance carries over to the
flight; the cost is a short deceleration per corner. Take-off and landing are the route's
vertical segments like any other leg, which is how the paper's modified controller flew them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

#: Consecutive segments whose direction differs by less than this are one leg.
CORNER_DEG = 10.0


@dataclass(frozen=True)
class _Leg:
    t0: float
    duration: float
    length: float
    v: float
    a: float
    points: np.ndarray  # (k, 3)
    cum: np.ndarray  # (k,) arc length at points


def _trapezoid(s_len: float, v_max: float, a: float) -> tuple[float, float, float]:
    """(peak speed, accel time, total time) of a rest-to-rest profile over ``s_len``."""
    v = min(v_max, math.sqrt(s_len * a))
    t_acc = v / a
    t_cruise = max(0.0, (s_len - v * t_acc) / v) if v > 0 else 0.0
    return v, t_acc, 2 * t_acc + t_cruise


class RouteReference:
    """A reference trajectory through ``waypoints`` (N, 3), in m, starting at ``t0_s``.

    Parameters
    ----------
    waypoints
        Route polyline (m), duplicates allowed (dropped).
    cruise_m_s, climb_m_s, descent_m_s
        Horizontal speed and vertical speed limits (m/s), > 0.
    accel_m_s2
        Acceleration along the route (m/s^2), > 0.
    t0_s
        Hold at the first waypoint until this time (s): lets the rotors spin up.
    holds
        Stops of a timed route: waypoint index -> seconds (>= 0) to hold there at rest. A
        stop always ends a leg (even on a straight run), so the reference stops there; a
        waypoint given twice in a row is one point (its holds add up).
    """

    def __init__(
        self,
        waypoints: np.ndarray,
        cruise_m_s: float,
        climb_m_s: float,
        descent_m_s: float,
        accel_m_s2: float,
        t0_s: float = 0.5,
        holds: Mapping[int, float] | None = None,
    ) -> None:
        p = np.asarray(waypoints, dtype=float).reshape(-1, 3)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9])
        dwell: dict[int, float] = {}
        if holds:
            kept = np.cumsum(keep) - 1  # each given waypoint's index among the kept ones
            for i, h in holds.items():
                k = int(kept[int(i)])
                dwell[k] = dwell.get(k, 0.0) + max(0.0, float(h))
        p = p[keep]
        self.points = p
        self.start = p[0].copy()
        self.goal = p[-1].copy()
        self.t0 = float(t0_s)
        legs: list[_Leg] = []
        if len(p) >= 2:
            d = np.diff(p, axis=0)
            u = d / np.linalg.norm(d, axis=1)[:, None]
            cos_c = math.cos(math.radians(CORNER_DEG))
            breaks = [0]
            for i in range(1, len(u)):
                if float(u[i - 1] @ u[i]) < cos_c or i in dwell:
                    breaks.append(i)
            breaks.append(len(u))
            t = self.t0
            for b0, b1 in zip(breaks[:-1], breaks[1:], strict=True):
                t += dwell.get(b0, 0.0) if b0 > 0 else 0.0
                pts = p[b0 : b1 + 1]
                seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
                cum = np.concatenate([[0.0], np.cumsum(seg)])
                vmax = math.inf
                for uu in u[b0:b1]:
                    horiz = math.hypot(uu[0], uu[1])
                    if horiz > 1e-9:
                        vmax = min(vmax, cruise_m_s / horiz)
                    if uu[2] > 1e-9:
                        vmax = min(vmax, climb_m_s / uu[2])
                    elif uu[2] < -1e-9:
                        vmax = min(vmax, descent_m_s / -uu[2])
                v, _, dur = _trapezoid(float(cum[-1]), vmax, accel_m_s2)
                legs.append(_Leg(t, dur, float(cum[-1]), v, accel_m_s2, pts, cum))
                t += dur
        self.legs = legs
        self.duration_s = legs[-1].t0 + legs[-1].duration if legs else self.t0

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Reference position (m), velocity (m/s), acceleration (m/s^2) at times ``t`` (s)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        P = np.repeat(self.start[None, :], len(t), axis=0)
        V = np.zeros((len(t), 3))
        A = np.zeros((len(t), 3))
        if not self.legs:
            return P, V, A
        P[t >= self.duration_s] = self.goal
        for leg in self.legs:
            P[t >= leg.t0 + leg.duration] = leg.points[-1]  # at rest there until the next leg
            m = (t >= leg.t0) & (t < leg.t0 + leg.duration)
            if not m.any():
                continue
            tau = t[m] - leg.t0
            t_acc = leg.v / leg.a
            t_dec = leg.duration - t_acc
            s = np.where(
                tau < t_acc,
                0.5 * leg.a * tau**2,
                np.where(
                    tau < t_dec,
                    0.5 * leg.a * t_acc**2 + leg.v * (tau - t_acc),
                    leg.length - 0.5 * leg.a * (leg.duration - tau) ** 2,
                ),
            )
            sd = np.where(tau < t_acc, leg.a * tau,
                          np.where(tau < t_dec, leg.v, leg.a * (leg.duration - tau)))
            sdd = np.where(tau < t_acc, leg.a, np.where(tau < t_dec, 0.0, -leg.a))
            s = np.clip(s, 0.0, leg.length)
            k = np.clip(np.searchsorted(leg.cum, s, side="right") - 1, 0, len(leg.cum) - 2)
            seg = leg.points[k + 1] - leg.points[k]
            seg_len = leg.cum[k + 1] - leg.cum[k]
            dirs = seg / seg_len[:, None]
            P[m] = leg.points[k] + dirs * (s - leg.cum[k])[:, None]
            V[m] = dirs * sd[:, None]
            A[m] = dirs * sdd[:, None]
        return P, V, A


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Euclidean distance (m) of each of ``points`` (N, 3) to the polyline (M, 3)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    poly = np.asarray(polyline, dtype=float).reshape(-1, 3)
    if len(poly) == 1:
        return np.linalg.norm(pts - poly[0], axis=1)
    a, b = poly[:-1], poly[1:]
    ab = b - a
    ab2 = np.maximum((ab * ab).sum(axis=1), 1e-18)
    best = np.full(len(pts), np.inf)
    chunk = max(1, 200_000 // max(1, len(a)))
    for i in range(0, len(pts), chunk):
        q = pts[i : i + chunk, None, :]
        tt = np.clip(((q - a[None]) * ab[None]).sum(axis=2) / ab2[None], 0.0, 1.0)
        closest = a[None] + tt[..., None] * ab[None]
        best[i : i + chunk] = np.sqrt(((q - closest) ** 2).sum(axis=2)).min(axis=1)
    return best
