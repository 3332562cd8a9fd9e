"""Fly the accepted traffic closed loop: every drone with the quadrotor model and the PID
follower, in one vectorised integration over all airborne drones.

Each drone is what ``utm simulate`` flies (:func:`utm_toolkit.sim.fly`): on the ground with
its rotors idling half a second before its departure, then the follower's reference along
its timed legs (holds included), landing detected the same way (reference finished, below
5 cm, slower than 0.2 m/s; 30 s of settling allowed). The model and controller are the
numba kernels of :mod:`._fly_kernels`, the same equations as ``dynamics/quad.py`` and
``control/pid.py`` (checked against them step by step in the tests). Time advances on one
global clock of period ``dt_s``; at each step every airborne drone is advanced (in chunks
of steps, in parallel over drones).

Reported per drone: the flown deviation from its 4D trajectory at the same instant
(horizontal and vertical maxima, RMS), the share of instants inside its intent's buffers;
over all drones: the flown minimum separation and losses of separation (the exact detector
on the recorded tracks, piecewise linear between samples).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from .separation import ConflictReport, Trajectories, detect_conflicts

STATUS = ("waiting", "flying", "landed", "timeout", "diverged")
#: Rotor spin-up on the ground before the reference starts (s), as ``utm simulate``.
SPINUP_S = 0.5


def vehicle_arrays(vehicle: Any, dt_s: float) -> tuple[Any, ...]:
    """``(mp, rxy, sg, cp, ainv, nsub)`` of :mod:`._fly_kernels` for a vehicle preset."""
    from ..control.pid import CascadedPID
    from ..dynamics import quad

    v = quad.load_vehicle(vehicle)
    mp = np.array([v.mass_kg, *v.inertia_kg_m2, v.thrust_coeff, v.torque_coeff,
                   v.rotor_speed_min_rad_s, v.rotor_speed_max_rad_s, v.motor_time_constant_s,
                   v.drag_coeff_xy, v.drag_coeff_z, quad.GRAVITY_M_S2, quad._GROUND_K,
                   quad._GROUND_C, quad._GROUND_FRICTION, quad._GROUND_SPIN_DAMP],
                  dtype=float)
    rxy = np.ascontiguousarray(v.rotor_positions_m, dtype=float)
    sg = np.asarray(quad.ROTOR_YAW_SIGNS, dtype=float)
    c = CascadedPID(v, dt_s)
    yaw = 0.0  # the yaw setpoint sim.fly flies with (its default)
    g = v.gains
    cp = np.concatenate([
        c.kp_pos, c.kp_vel, c.ki_vel, c.kd_vel, c.kp_att, c.kp_rate, c.ki_rate, c.kd_rate,
        [g.vel_i_limit_m_s2, g.rate_i_limit_rad_s2, c.d_alpha, v.max_speed_m_s,
         v.max_climb_m_s, v.max_descent_m_s, c.tan_tilt, v.max_body_rate_rad_s, c.t_min,
         c.t_max, math.cos(yaw), math.sin(yaw)]]).astype(float)
    ainv = np.ascontiguousarray(c.alloc_inv, dtype=float)
    return mp, rxy, sg, cp, ainv, np.int64(quad.substeps_for(v, dt_s))


@dataclass(frozen=True, eq=False)
class TrafficFlight:
    """The flown traffic.

    ``status`` per drone (``landed``, ``timeout``, ``diverged``); deviations (m) of the
    flown position from the drone's 4D trajectory at the same instant, between departure
    and arrival; ``conformance`` the share of those instants within the intent's buffers;
    ``flown`` the exact loss-of-separation report on the recorded tracks; ``tracks`` the
    recorded positions per drone (``(t (n,), xyz (n, 3))``, airborne part);
    ``beyond_allowance`` the same report at (H - 2 e_h, V - 2 e_v): losses the tracking
    allowance does not explain.
    """

    flight_ids: tuple[str, ...]
    status: tuple[str, ...]
    max_dev_h_m: np.ndarray
    max_dev_v_m: np.ndarray
    rms_dev_m: np.ndarray
    conformance: np.ndarray
    landed_s: np.ndarray
    flown: ConflictReport
    wall_time_s: float
    simulated_s: float
    steps: int
    drone_steps: int
    dt_s: float
    vehicle: str
    tracks: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)
    beyond_allowance: ConflictReport | None = None

    def metrics(self) -> dict[str, Any]:
        n = len(self.flight_ids)

        def q(a: np.ndarray, p: float) -> float | None:
            return float(np.percentile(a, p)) if len(a) else None

        return {
            "flown_flights": n,
            "flown_landed": sum(1 for s in self.status if s == "landed"),
            "flown_timeout": sum(1 for s in self.status if s == "timeout"),
            "flown_diverged": sum(1 for s in self.status if s == "diverged"),
            "flown_min_separation_m": self.flown.min_separation_m,
            "flown_conflict_pairs": self.flown.conflict_pairs,
            "flown_los_events": self.flown.los_events,
            "flown_conflict_pairs_beyond_allowance": (
                self.beyond_allowance.conflict_pairs if self.beyond_allowance else None),
            "deviation_max_h_m": float(self.max_dev_h_m.max()) if n else None,
            "deviation_max_v_m": float(self.max_dev_v_m.max()) if n else None,
            "deviation_p95_h_m": q(self.max_dev_h_m, 95),
            "deviation_rms_m": float(np.sqrt(np.mean(self.rms_dev_m ** 2))) if n else None,
            "intent_conformance_min": float(self.conformance.min()) if n else None,
            "fly_wall_time_s": self.wall_time_s,
            "fly_simulated_s": self.simulated_s,
            "fly_dt_s": self.dt_s,
            "fly_drone_steps": self.drone_steps,
        }


def _flat_plans(plans: Sequence[Any]) -> tuple[np.ndarray, ...]:
    lt0: list[float] = []
    lD: list[float] = []
    lv: list[float] = []
    la: list[float] = []
    lpo: list[int] = []
    lnp: list[int] = []
    dlo: list[int] = []
    dhi: list[int] = []
    pts: list[np.ndarray] = []
    cum: list[np.ndarray] = []
    n_pts = 0
    for plan in plans:
        dlo.append(len(lt0))
        for s, leg in zip(plan.starts, plan.legs, strict=True):
            lt0.append(s)
            lD.append(leg.duration)
            lv.append(leg.v)
            la.append(leg.a)
            lpo.append(n_pts)
            lnp.append(len(leg.points))
            pts.append(leg.points)
            cum.append(leg.cum)
            n_pts += len(leg.points)
        dhi.append(len(lt0))
    f = np.asarray
    return (f(lt0, float), f(lD, float), f(lv, float), f(la, float), f(lpo, np.int64),
            f(lnp, np.int64), np.ascontiguousarray(np.concatenate(pts)),
            np.ascontiguousarray(np.concatenate(cum)), f(dlo, np.int64), f(dhi, np.int64))


def fly_traffic(result: Any, vehicle: Any = "ardrone2", *, dt_s: float = 0.01,
                wind: Sequence[float] = (0.0, 0.0, 0.0), record_every_s: float = 0.5,
                chunk_s: float = 2.0, flights: Sequence[str] | None = None) -> TrafficFlight:
    """Fly the accepted flights of a :class:`~.core.TrafficResult` (or a subset by id).

    Parameters
    ----------
    vehicle
        Preset or file; the plans were timed with its limits (use the same one).
    dt_s
        Control period (s), within the vehicle's stability bound.
    wind
        Constant wind (m/s, world ENU) for every drone.
    record_every_s
        Period (s) of the recorded tracks used for the flown separation.

    Raises
    ------
    InputError
        Bad dt or wind, unknown flight ids.
    """
    from ..dynamics.quad import hover_state, load_vehicle
    from ..sim.flight import check_flight_options
    from ._fly_kernels import N_CTRL, fly_chunk

    veh = load_vehicle(vehicle)
    w, _, dt, _ = check_flight_options(veh, wind, 0.0, None, dt_s)
    acc = [f for f in result.accepted]
    if flights is not None:
        want = set(flights)
        unknown = want - {f.request.flight_id for f in acc}
        if unknown:
            raise InputError(f"flight {sorted(unknown)[0]!r} is not an accepted flight")
        acc = [f for f in acc if f.request.flight_id in want]
    n = len(acc)
    ids = tuple(f.request.flight_id for f in acc)
    if n == 0:
        empty = np.zeros(0)
        return TrafficFlight((), (), empty, empty, empty, empty, empty,
                             ConflictReport(result.h_m, result.v_m), 0.0, 0.0, 0, 0, dt,
                             veh.name)
    mp, rxy, sg, cp, ainv, nsub = vehicle_arrays(veh, dt)
    lt0, lD, lv, la, lpo, lnp, pts, cum, dlo, dhi = _flat_plans([f.plan for f in acc])
    dep = np.array([f.plan.departure_s for f in acc])
    arr = np.array([f.plan.arrival_s for f in acc])
    t0 = float(np.floor((dep.min() - SPINUP_S) / dt) * dt) - dt
    kstart = np.ceil((dep - SPINUP_S - t0) / dt - 1e-9).astype(np.int64)
    X = np.zeros((n, 17))
    for i, f in enumerate(acc):
        X[i] = hover_state(veh, f.plan.legs[0].points[0])
        X[i, 13:17] = veh.rotor_speed_min_rad_s  # on the ground, rotors idling
    S = np.zeros((n, N_CTRL))
    status = np.zeros(n, np.int64)
    lptr = dlo.copy()
    roff = np.concatenate([[0], np.cumsum([len(f.t) for f in acc])]).astype(np.int64)
    rt = np.ascontiguousarray(np.concatenate([f.t for f in acc]))
    rxyz = np.ascontiguousarray(np.concatenate([f.xyz for f in acc]))
    rptr = roff[:-1].copy()
    dev_h = np.zeros(n)
    dev_v = np.zeros(n)
    dev_sq = np.zeros(n)
    dev_n = np.zeros(n, np.int64)
    conf_n = np.zeros(n, np.int64)
    eh, ev = result.tracking_allowance_m
    bh, bv = result.h_m / 2 + eh, result.v_m / 2 + ev
    rec_every = max(1, int(round(record_every_s / dt)))
    cap = np.ceil((arr - dep + SPINUP_S + 31.0) / (dt * rec_every)).astype(np.int64) + 4
    recoff = np.concatenate([[0], np.cumsum(cap)]).astype(np.int64)
    rec_n = np.zeros(n, np.int64)
    rec_t = np.zeros(int(recoff[-1]))
    rec_p = np.zeros((int(recoff[-1]), 3))
    t_end = np.full(n, np.nan)
    chunk = max(1, int(round(chunk_s / dt)))
    k_last = int(np.ceil((arr.max() + 31.0 - t0) / dt))
    order = np.argsort(kstart)
    wall0 = time.perf_counter()
    drone_steps = 0
    k = 0
    while k < k_last:
        k1 = min(k + chunk, k_last)
        started = order[: int(np.searchsorted(kstart[order], k1, side="left"))]
        active = np.ascontiguousarray(started[status[started] < 2])
        if len(active) == 0:  # nobody airborne: jump to the next departure
            if len(started) == n:
                break
            k = max(k1, int(kstart[order[len(started)]]))
            continue
        drone_steps += int(np.sum(k1 - np.maximum(kstart[active], k)))
        fly_chunk(active, k, k1, t0, dt, nsub, mp, rxy, sg, cp, ainv, w, X, S, status,
                  kstart, arr, lptr, dlo, dhi, lt0, lD, lv, la, lpo, lnp, pts, cum, roff, rt,
                  rxyz, rptr, dep, arr, dev_h, dev_v, dev_sq, dev_n, conf_n, bh, bv,
                  rec_every, recoff, cap, rec_n, rec_t, rec_p, t_end)
        k = k1
        if np.all(status >= 2):
            break
    wall = time.perf_counter() - wall0
    status[status < 2] = 3
    tracks: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i, fid in enumerate(ids):
        a, m = int(recoff[i]), int(rec_n[i])
        tt, pp = rec_t[a:a + m], rec_p[a:a + m]
        # airborne part only: from the departure to the touchdown
        keep = (tt >= dep[i]) & (tt <= (t_end[i] if np.isfinite(t_end[i]) else np.inf))
        if keep.sum() >= 2:
            tracks[fid] = (tt[keep].copy(), pp[keep].copy())
    flown_traj = Trajectories.from_rows(tracks)
    flown = detect_conflicts(flown_traj, result.h_m, result.v_m)
    # what the tracking allowance does not explain: closer than (H - 2 e_h, V - 2 e_v)
    beyond = ConflictReport(result.h_m - 2 * eh, result.v_m - 2 * ev)
    if result.h_m - 2 * eh > 0 and result.v_m - 2 * ev > 0:
        beyond = detect_conflicts(flown_traj, result.h_m - 2 * eh, result.v_m - 2 * ev)
    rms = np.sqrt(dev_sq / np.maximum(dev_n, 1))
    return TrafficFlight(
        ids, tuple(STATUS[s] for s in status), dev_h, dev_v, rms,
        conf_n / np.maximum(dev_n, 1), t_end, flown, wall,
        float(np.nanmax(t_end) - (dep.min() - SPINUP_S)) if np.isfinite(t_end).any() else 0.0,
        k_last, drone_steps, dt, veh.name, tracks, beyond)
