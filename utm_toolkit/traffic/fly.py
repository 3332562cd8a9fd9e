"""Fly the accepted traffic closed loop: every drone with the quadrotor model and the PID
follower, in one vectorised integration over all airborne drones, and monitor how each
conforms to its operational intent.

Each drone is what ``utm simulate`` flies (:func:`utm_toolkit.sim.fly`): on the ground with
its rotors idling half a second before its departure, then the follower's 4D reference
along its timed legs (holds included): the reference is a function of time, so a drone that
falls behind is driven back to where it should be within its speed, climb and tilt limits;
landing detected the same way (reference finished, below 5 cm, slower than 0.2 m/s; 30 s of
settling allowed). The model and controller are the numba kernels of :mod:`._fly_kernels`,
the same equations as ``dynamics/quad.py`` and ``control/pid.py`` (checked against them step
by step in the tests). Inputs: a constant wind, gusts (first-order Gauss-Markov, 2 s time
constant, vertical at half the horizontal deviation) and white sensor noise on the
controller's position and velocity, all seeded (the same seed, the same flight). Time
advances on one global clock of period ``dt_s``; every airborne drone is advanced in chunks
of steps, in parallel over drones.

Recorded: each drone's airborne states as rows where straight lines between rows stay
within ``tol_m`` (5 cm) of every simulated state (``flown.csv``). On them, exactly: the
flown separation (losses of separation by the exact detector on the piecewise-linear flown
trajectories), the flown clearance (exact segment distances to the buildings; the margin by
the traffic's clearance model) and the deviation from the 4D trajectory at the same instant.
Conformance (ASTM F3548): per flight, the share of its flown time inside its intent's
volumes (the flown trajectory sampled every 0.1 s and each sample tested against the
volumes of its instant, exactly), its excursions (maximal spans outside) per flight hour and
the longest one, against ``OiMinConformancePercent``, ``OiMaxExcursionsPerFlightHour`` and
``OiMaxDurationPerExcursionSeconds`` of ``uas_standards``; a flight beyond any of them is
non-conforming.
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


#: Straight lines between the recorded rows stay within this (m) of the simulated states.
TOL_M = 0.05
#: Conformance samples the flown trajectory this often (s).
CONFORMANCE_DT_S = 0.1


def f3548_thresholds() -> dict[str, float]:
    """F3548's conformance thresholds (uas_standards constants)."""
    from uas_standards.astm.f3548.v21 import constants as c

    return {"min_conformance_percent": float(c.OiMinConformancePercent),
            "max_excursions_per_flight_hour": float(c.OiMaxExcursionsPerFlightHour),
            "max_duration_per_excursion_s": float(c.OiMaxDurationPerExcursionSeconds)}


@dataclass(frozen=True, eq=False)
class TrafficFlight:
    """The flown traffic (per drone, in ``flight_ids`` order).

    ``status`` (``landed``, ``timeout``, ``diverged``); deviations (m) of the flown position
    from the drone's 4D trajectory at the same instant, between departure and arrival;
    ``conformance`` the share of its flown time inside its intent, ``excursions`` how many
    maximal spans it spent outside, ``longest_excursion_s`` the longest, ``flight_h`` its
    flown hours; ``min_clearance_m``/``min_excess_m`` exact on its flown trajectory (to
    the buildings; over its obstacles' margins); ``landing_delay_s`` touchdown minus the
    planned arrival; ``flown`` the exact loss-of-separation report of the flown
    trajectories; ``tracks`` the flown rows (``(t (n,), xyz (n, 3))``, airborne part).
    """

    flight_ids: tuple[str, ...]
    status: tuple[str, ...]
    max_dev_h_m: np.ndarray
    max_dev_v_m: np.ndarray
    rms_dev_m: np.ndarray
    conformance: np.ndarray
    excursions: np.ndarray
    longest_excursion_s: np.ndarray
    flight_h: np.ndarray
    min_clearance_m: np.ndarray
    min_excess_m: np.ndarray
    landing_delay_s: np.ndarray
    landed_s: np.ndarray
    flown: ConflictReport
    wall_time_s: float
    simulated_s: float
    steps: int
    drone_steps: int
    dt_s: float
    vehicle: str
    wind_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_m_s: float = 0.0
    sensor_noise: tuple[float, float] = (0.0, 0.0)
    seed: int = 0
    margin_m: float = 0.0
    tracks: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)
    #: per flight, the (start, end) times (s) of its excursions outside its intent
    excursion_spans: dict[str, list[tuple[float, float]]] = field(default_factory=dict,
                                                                   repr=False)

    @property
    def excursions_per_h(self) -> np.ndarray:
        """Per flight: excursions outside its intent per flown hour (1/h)."""
        return self.excursions / np.maximum(self.flight_h, 1e-9)

    def conforming(self) -> np.ndarray:
        """Per flight: within every F3548 conformance threshold."""
        th = f3548_thresholds()
        return ((self.conformance * 100.0 >= th["min_conformance_percent"] - 1e-9)
                & (self.excursions_per_h <= th["max_excursions_per_flight_hour"] + 1e-9)
                & (self.longest_excursion_s <= th["max_duration_per_excursion_s"] + 1e-9))

    def metrics(self) -> dict[str, Any]:
        """The flown traffic's entries of ``metrics.json``: counts by status, separation, clearance,
        deviation (m), conformance, F3548 thresholds and the simulation's settings."""
        n = len(self.flight_ids)

        def q(a: np.ndarray, p: float) -> float | None:
            return float(np.percentile(a, p)) if len(a) else None

        def mx(a: np.ndarray) -> float | None:
            a = a[np.isfinite(a)]
            return float(a.max()) if len(a) else None

        def mn(a: np.ndarray) -> float | None:
            a = a[np.isfinite(a)]
            return float(a.min()) if len(a) else None

        ok = self.conforming()
        return {
            "flown_flights": n,
            "flown_landed": sum(1 for s in self.status if s == "landed"),
            "flown_timeout": sum(1 for s in self.status if s == "timeout"),
            "flown_diverged": sum(1 for s in self.status if s == "diverged"),
            "flown_min_separation_m": self.flown.min_separation_m,
            "flown_conflict_pairs": self.flown.conflict_pairs,
            "flown_los_events": self.flown.los_events,
            "flown_min_clearance_m": mn(self.min_clearance_m),
            "flown_min_excess_m": mn(self.min_excess_m),
            "flown_margin_m": self.margin_m,
            "flown_margin_kept": bool(np.all(self.min_excess_m >= -1e-7)) if n else True,
            "deviation_max_h_m": float(self.max_dev_h_m.max()) if n else None,
            "deviation_max_v_m": float(self.max_dev_v_m.max()) if n else None,
            "deviation_p95_h_m": q(self.max_dev_h_m, 95),
            "deviation_rms_m": float(np.sqrt(np.mean(self.rms_dev_m ** 2))) if n else None,
            "landing_delay_max_s": mx(self.landing_delay_s),
            "conformance_min": mn(self.conformance),
            "conformance_mean": float(self.conformance.mean()) if n else None,
            "excursions_per_h_max": mx(self.excursions_per_h),
            "longest_excursion_s": mx(self.longest_excursion_s),
            "flights_nonconforming": int(n - ok.sum()),
            "f3548_thresholds": f3548_thresholds(),
            "fly_wind_m_s": list(self.wind_m_s),
            "fly_gust_m_s": self.gust_m_s,
            "fly_sensor_noise": list(self.sensor_noise),
            "fly_seed": self.seed,
            "fly_wall_time_s": self.wall_time_s,
            "fly_simulated_s": self.simulated_s,
            "fly_dt_s": self.dt_s,
            "fly_drone_steps": self.drone_steps,
        }

    def columns(self, flight_id: str) -> dict[str, Any]:
        """The flown columns of one flight's ``flights.csv`` row."""
        i = self.flight_ids.index(flight_id)
        return {"flown_status": self.status[i], "conformance": float(self.conformance[i]),
                "excursions_per_h": float(self.excursions_per_h[i]),
                "longest_excursion_s": float(self.longest_excursion_s[i]),
                "conforming": bool(self.conforming()[i]),
                "flown_min_clearance_m": float(self.min_clearance_m[i]),
                "landing_delay_s": float(self.landing_delay_s[i]),
                "deviation_max_h_m": float(self.max_dev_h_m[i]),
                "deviation_max_v_m": float(self.max_dev_v_m[i])}

    def write_csv(self, path: Any) -> Any:
        """``flown.csv``: the flown rows ``flight_id, t, x, y, z`` of every flight."""
        import csv
        from pathlib import Path

        from ..io.outputs import atomic_open

        p = Path(path)
        with atomic_open(p, "flown CSV") as fh:
            w = csv.writer(fh)
            w.writerow(("flight_id", "t", "x", "y", "z"))
            for fid in self.flight_ids:
                if fid not in self.tracks:
                    continue
                t, xyz = self.tracks[fid]
                for tt, (x, y, z) in zip(t.tolist(), xyz.tolist(), strict=True):
                    w.writerow([fid, repr(tt), repr(x), repr(y), repr(z)])
        return p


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
                wind: Sequence[float] = (0.0, 0.0, 0.0), gust_m_s: float = 0.0,
                sensor_noise: Sequence[float] | str | None = None, seed: int = 0,
                chunk_s: float = 2.0, flights: Sequence[str] | None = None,
                tol_m: float = TOL_M) -> TrafficFlight:
    """Fly the accepted flights of a :class:`~.core.TrafficResult` (or a subset by id).

    Parameters
    ----------
    vehicle
        Preset or file; the plans were timed with its limits (use the same one).
    dt_s
        Control period (s), within the vehicle's stability bound.
    wind
        Constant wind (m/s, world ENU) for every drone.
    gust_m_s
        Deviation (m/s) of each drone's gusts.
    sensor_noise
        ``(position m, velocity m/s)`` deviations of the white noise the controllers see.
    seed
        Seed of the gusts and the noise.
    tol_m
        How far (m) straight lines between recorded rows may stray from the states.

    Raises
    ------
    InputError
        Bad dt, wind, gust or noise, unknown flight ids.
    """
    from ..dynamics.quad import hover_state, load_vehicle
    from ..sim.flight import GUST_TIME_CONSTANT_S, check_flight_options, check_noise
    from ._fly_kernels import N_CTRL, fly_chunk

    veh = load_vehicle(vehicle)
    w, gust, dt, _ = check_flight_options(veh, wind, gust_m_s, None, dt_s)
    noise = check_noise(sensor_noise)
    from ..io.inputs import check_number

    sd = int(check_number(seed, "seed", 0, 2**31 - 1, integer=True))
    acc = [f for f in result.accepted]
    if flights is not None:
        want = set(flights)
        unknown = want - {f.request.flight_id for f in acc}
        if unknown:
            raise InputError(f"flight {sorted(unknown)[0]!r} is not an accepted flight")
        acc = [f for f in acc if f.request.flight_id in want]
    n = len(acc)
    ids = tuple(f.request.flight_id for f in acc)
    margin = float(getattr(result, "flown_margin_m", result.margin_m))
    if n == 0:
        e = np.zeros(0)
        return TrafficFlight((), (), e, e, e, e, e, e, e, e, e, e, e,
                             ConflictReport(result.h_m, result.v_m), 0.0, 0.0, 0, 0, dt,
                             veh.name, (float(w[0]), float(w[1]), float(w[2])), gust, noise,
                             sd, margin)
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
    G = np.zeros((n, 3))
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
    last_t = np.full(n, np.nan)
    last_p = np.zeros((n, 3))
    prev_t = np.full(n, -np.inf)
    prev_p = np.zeros((n, 3))
    prev_v = np.zeros((n, 3))
    amax = np.zeros(n)
    t_end = np.full(n, np.nan)
    rows_t: list[list[np.ndarray]] = [[] for _ in range(n)]
    rows_p: list[list[np.ndarray]] = [[] for _ in range(n)]
    gsig = gust * np.array([1.0, 1.0, 0.5])
    phi = math.exp(-dt / GUST_TIME_CONSTANT_S)
    nz = np.asarray(noise, dtype=float)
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
        out_n = np.zeros(len(active), np.int64)
        out_t = np.empty((len(active), k1 - k + 2))
        out_p = np.empty((len(active), k1 - k + 2, 3))
        fly_chunk(active, k, k1, t0, dt, nsub, mp, rxy, sg, cp, ainv, w, gsig, phi, nz, sd,
                  G, X, S, status, kstart, arr, lptr, dlo, dhi, lt0, lD, lv, la, lpo, lnp,
                  pts, cum, roff, rt, rxyz, rptr, dep, arr, dev_h, dev_v, dev_sq, dev_n,
                  float(tol_m), last_t, last_p, prev_t, prev_p, prev_v, amax, out_n, out_t,
                  out_p, t_end)
        for q in np.flatnonzero(out_n).tolist():
            d = int(active[q])
            rows_t[d].append(out_t[q, :out_n[q]].copy())
            rows_p[d].append(out_p[q, :out_n[q]].copy())
        k = k1
        if np.all(status >= 2):
            break
    wall = time.perf_counter() - wall0
    for d in np.flatnonzero(status < 2).tolist():  # still flying at the end: a timeout
        status[d] = 3
        if prev_t[d] > (last_t[d] if math.isfinite(last_t[d]) else -np.inf):
            rows_t[d].append(np.array([prev_t[d]]))
            rows_p[d].append(prev_p[d:d + 1].copy())
        t_end[d] = prev_t[d]
    tracks: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i, fid in enumerate(ids):
        if rows_t[i]:
            tt = np.concatenate(rows_t[i])
            pp = np.concatenate(rows_p[i])
            keep = np.concatenate([[True], np.diff(tt) > 1e-12])
            if keep.sum() >= 2:
                tracks[fid] = (tt[keep], pp[keep])
    flown = detect_conflicts(Trajectories.from_rows(tracks), result.h_m, result.v_m)
    conf, exc, longest, hours, spans = _conformance(result, ids, tracks)
    clear, excess = _flown_clearance(result, ids, tracks, margin)
    rms = np.sqrt(dev_sq / np.maximum(dev_n, 1))
    return TrafficFlight(
        ids, tuple(STATUS[s] for s in status), dev_h, dev_v, rms, conf, exc, longest, hours,
        clear, excess, t_end - arr, t_end, flown, wall,
        float(np.nanmax(t_end) - (dep.min() - SPINUP_S)) if np.isfinite(t_end).any() else 0.0,
        k_last, drone_steps, dt, veh.name, (float(w[0]), float(w[1]), float(w[2])), gust, noise, sd,
        margin, tracks, spans)


def _conformance(result: Any, ids: Sequence[str],
                 tracks: dict[str, tuple[np.ndarray, np.ndarray]]
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                            dict[str, list[tuple[float, float]]]]:
    """Per flight: share of flown time inside its intent, excursions, the longest (s),
    flown hours, and the excursions' spans (see the module docstring)."""
    from .intents import precision_m

    iset = result.intents()
    n = len(ids)
    conf = np.ones(n)
    exc = np.zeros(n)
    longest = np.zeros(n)
    hours = np.zeros(n)
    spans: dict[str, list[tuple[float, float]]] = {}
    for i, fid in enumerate(ids):
        if fid not in tracks:
            continue
        t, p = tracks[fid]
        m = max(2, int(math.ceil((t[-1] - t[0]) / CONFORMANCE_DT_S)) + 1)
        ts = np.linspace(t[0], t[-1], m)
        ps = np.column_stack([np.interp(ts, t, p[:, c]) for c in range(3)])
        # within F3548's intersection precision (1 cm): a drone settling on its pad is
        # a fraction of a millimetre below the ground, not outside its volume
        inside = iset.contains(fid, ts, ps, tol_m=precision_m())
        step = ts[1] - ts[0]
        conf[i] = float(inside.mean())
        hours[i] = (t[-1] - t[0]) / 3600.0
        out = ~inside
        if out.any():
            edges = np.diff(np.concatenate([[0], out.astype(np.int8), [0]]))
            starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            spans[fid] = [(float(ts[a]), float(ts[b - 1])) for a, b in zip(starts, ends,
                                                                           strict=True)]
            exc[i] = len(starts)
            longest[i] = float(((ends - starts) * step).max())
    return conf, exc, longest, hours, spans


def _flown_clearance(result: Any, ids: Sequence[str],
                     tracks: dict[str, tuple[np.ndarray, np.ndarray]], margin: float
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Per flight: exact minimum clearance (m) of its flown trajectory to the buildings and
    minimum excess over the traffic's clearance model at the flown margin."""
    from ..geometry.clearance import ClearanceModel

    world = result.world
    n = len(ids)
    clear = np.full(n, np.inf)
    excess = np.full(n, np.inf)
    if world is None:
        return clear, excess
    model = ClearanceModel.for_world(world, margin, getattr(result, "regulation", None))
    segs = [(i, tracks[fid][1]) for i, fid in enumerate(ids) if fid in tracks]
    if not segs:
        return clear, excess
    A = np.concatenate([p[:-1] for _, p in segs])
    B = np.concatenate([p[1:] for _, p in segs])
    d = (np.asarray(world.segments_clearance(A, B), float) if world.buildings
         else np.full(len(A), np.inf))
    e = model.excess_segments(A, B)
    k = 0
    for i, p in segs:
        m = len(p) - 1
        clear[i] = float(d[k:k + m].min())
        excess[i] = float(e[k:k + m].min())
        k += m
    return clear, excess
