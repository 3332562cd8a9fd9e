"""Closed-loop flight of a route: reference -> controller -> CasADi dynamics.

The controller is pluggable (:class:`utm_toolkit.control.base.Controller`); the default is
the cascaded PID of :mod:`utm_toolkit.control.pid`. One compiled CasADi Function advances the
model over a whole control period (several RK4 substeps, or a CVODES call), so the Python loop
runs once per control period (100 Hz by default); a 2-minute flight is ~12 000 iterations.
"""

from __future__ import annotations

import io
import math
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.base import Controller, ControllerFactory, Setpoint, controller_name, make_controller
from ..control.pid import CascadedPID, tilt_deg
from ..dynamics.quad import (
    N_STATE,
    VehicleParams,
    check_state,
    hover_state,
    load_vehicle,
    step_function,
)
from ..errors import InputError, SimulationError, unknown_name
from ..io.inputs import read_text, shown
from ..io.limits import MAX_SIM_STEPS, MIN_CRUISE_SPEED_M_S, MIN_DT_S, SIM_STEP_BYTES, check_memory
from ..io.outputs import atomic_path, check_output_dir
from ..planners.base import PlanResult
from .reference import RouteReference, distance_to_polyline

#: CSV columns: time, the first 13 state entries, then the four rotor speed commands (rad/s).
CSV_COLUMNS = (
    "t", "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "p", "q", "r",
    "u1", "u2", "u3", "u4",
)
#: Landed: reference finished, below this height (m) and slower than this (m/s).
LANDED_Z_M = 0.05
LANDED_SPEED_M_S = 0.2
#: Extra time (s) after the reference ends to settle and touch down before "timeout".
SETTLE_TIMEOUT_S = 30.0
GUST_TIME_CONSTANT_S = 2.0
INTEGRATORS = ("rk4", "cvodes")


@dataclass(frozen=True)
class SimTrace:
    """Raw closed-loop record: ``t`` (N,) s, ``states`` (N, 17), ``rotor_commands`` (N, 4)
    rad/s (the command applied from t[k] to t[k+1]; the last row repeats), ``p_ref`` (N, 3) m,
    ``wind`` (N, 3) m/s, ``landed`` and the wall-clock time (s)."""

    t: np.ndarray
    states: np.ndarray
    rotor_commands: np.ndarray
    p_ref: np.ndarray
    wind: np.ndarray
    landed: bool
    wall_time_s: float


def _validate_dt(vehicle: VehicleParams, dt_s: float) -> float:
    try:
        dt = float(dt_s)
    except (TypeError, ValueError):
        raise InputError(f"time step dt_s = {dt_s!r} is not a number of seconds") from None
    if not math.isfinite(dt) or dt < MIN_DT_S:
        raise InputError(f"time step dt_s = {shown(dt_s)} must be a finite number of seconds "
                         f">= {MIN_DT_S:g}")
    bound = vehicle.max_stable_dt_s
    if dt > bound:
        raise SimulationError(
            f"time step dt_s = {dt:g} s is too large for a stable control loop on "
            f"{vehicle.name}; the bound is {bound:.4f} s (rate-loop gain "
            f"{vehicle.gains.rate_kp_xy:g} 1/s, motor lag {vehicle.motor_time_constant_s:g} s)"
        )
    return dt


def _wind_vector(wind: Sequence[float] | str) -> np.ndarray:
    if isinstance(wind, str):
        try:
            wind = [float(s) for s in wind.split(",")]
        except ValueError:
            raise InputError(f"wind {wind!r} is not numeric; expected X,Y,Z in m/s") from None
    try:
        w = np.asarray(wind, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(f"wind {wind!r} is not numeric; expected three numbers (m/s)") from None
    if w.shape != (3,) or not np.all(np.isfinite(w)):
        raise InputError(f"wind {wind!r} must be three finite numbers (m/s, world ENU)")
    return w


def wind_series(
    n: int, dt_s: float, mean: np.ndarray, gust_m_s: float, seed: int
) -> np.ndarray:
    """(n, 3) wind (m/s): ``mean`` plus a first-order Gauss-Markov gust of std ``gust_m_s``
    (time constant 2 s; vertical gusts at half the horizontal std)."""
    w = np.repeat(np.asarray(mean, dtype=float)[None, :], n, axis=0)
    if gust_m_s > 0 and n > 0:
        rng = np.random.default_rng(seed)
        phi = math.exp(-dt_s / GUST_TIME_CONSTANT_S)
        sig = gust_m_s * np.array([1.0, 1.0, 0.5])
        noise = rng.standard_normal((n, 3)) * sig * math.sqrt(1 - phi * phi)
        g = np.zeros(3)
        for k in range(n):
            g = phi * g + noise[k]
            w[k] += g
    return w


def simulate(
    vehicle: str | VehicleParams,
    p_ref: np.ndarray,
    v_ref: np.ndarray | None = None,
    a_ref: np.ndarray | None = None,
    *,
    x0: np.ndarray | None = None,
    dt_s: float = 0.01,
    wind: np.ndarray | Sequence[float] = (0.0, 0.0, 0.0),
    integrator: str = "rk4",
    ground: bool = True,
    land_after_s: float | None = None,
    yaw_rad: float = 0.0,
    controller: Controller | ControllerFactory | None = None,
) -> SimTrace:
    """Run the closed loop over a sampled reference.

    Parameters
    ----------
    vehicle
        Preset name, parameter file or :class:`VehicleParams`.
    p_ref, v_ref, a_ref
        (N, 3) reference position (m), velocity (m/s), acceleration (m/s^2) at the control
        instants ``k dt_s`` (the run has N control steps). Velocity and acceleration default
        to zero.
    x0
        Initial state (17,); default hover at ``p_ref[0]``.
    wind
        (3,) constant or (N, 3) per-step wind (m/s).
    land_after_s
        When given, stop as soon as ``t >= land_after_s`` and the vehicle is on the ground
        (z < 5 cm, speed < 0.2 m/s); ``landed`` reports it.
    yaw_rad
        Heading (rad) of every setpoint.
    controller
        A :class:`~utm_toolkit.control.base.Controller` instance, a factory
        ``(vehicle, dt_s) -> Controller`` (e.g. a controller class), or None for the cascaded
        PID. It is reset before the first step.

    Raises
    ------
    InputError
        When ``controller`` is not a controller or factory, or returns something other than
        four finite rotor speeds.
    SimulationError
        When dt_s exceeds the stability bound or the state diverges (NaN, runaway speed or
        body rate); the message gives the time.
    """
    veh = load_vehicle(vehicle)
    dt = _validate_dt(veh, dt_s)
    if integrator not in INTEGRATORS:
        raise unknown_name("integrator", str(integrator), INTEGRATORS)
    P = np.asarray(p_ref, dtype=float).reshape(-1, 3)
    n = len(P)
    V = np.zeros((n, 3)) if v_ref is None else np.asarray(v_ref, float).reshape(n, 3)
    A = np.zeros((n, 3)) if a_ref is None else np.asarray(a_ref, float).reshape(n, 3)
    W = np.asarray(wind, dtype=float)
    W = np.repeat(W.reshape(1, 3), n, axis=0) if W.size == 3 else W.reshape(n, 3)
    x = hover_state(veh, P[0]) if x0 is None else np.asarray(x0, dtype=float).copy()
    if x.shape != (N_STATE,):
        raise InputError(f"initial state has shape {x.shape}; expected ({N_STATE},)")
    if not np.all(np.isfinite(x)) or not (np.all(np.isfinite(P)) and np.all(np.isfinite(W))):
        raise InputError("initial state, reference and wind must be finite (found NaN/inf)")
    F = step_function(veh, dt, integrator, ground)
    ctrl = make_controller(CascadedPID if controller is None else controller, veh, dt)
    ctrl.reset()
    yaw = float(yaw_rad)
    runaway = 5.0 * max(veh.max_speed_m_s, veh.max_climb_m_s) + 20.0
    states = np.empty((n, N_STATE))
    cmds = np.empty((n, 4))
    landed = False
    k_end = n
    t0 = time.perf_counter()
    # A diverging state is reported by check_state (SimulationError, with the time), not
    # by numpy warnings printed from the controller on the way there.
    with np.errstate(all="ignore"):
        for k in range(n):
            states[k] = x
            tk = k * dt
            on_ground = ground and x[2] < 0.01
            if (
                land_after_s is not None
                and tk >= land_after_s
                and x[2] < LANDED_Z_M
                and math.sqrt(x[3] ** 2 + x[4] ** 2 + x[5] ** 2) < LANDED_SPEED_M_S
            ):
                landed = True
                cmds[k] = veh.rotor_speed_min_rad_s  # motors to idle at touchdown
                k_end = k + 1
                break
            u = np.asarray(ctrl.update(tk, x, Setpoint(P[k], V[k], A[k], yaw), on_ground), float)
            if u.shape != (4,) or not math.isfinite(u[0] + u[1] + u[2] + u[3]):
                raise InputError(
                    f"controller {controller_name(ctrl)} returned {np.array2string(u)} at "
                    f"t = {tk:.2f} s; expected four finite rotor speeds (rad/s)"
                )
            cmds[k] = u
            if k == n - 1:
                break
            x = np.asarray(F(x, u, W[k])).reshape(-1)
            check_state(x, (k + 1) * dt, runaway)
    wall = time.perf_counter() - t0
    t = np.arange(k_end) * dt
    return SimTrace(t, states[:k_end], cmds[:k_end], P[:k_end], W[:k_end], landed, wall)


@dataclass(frozen=True)
class FlightResult:
    """A flown route: metrics (named like the ``utm simulate --json`` keys) and the record.

    Metrics: ``flight_time_s`` (s, start to touchdown), ``max_cross_track_m`` /
    ``rms_cross_track_m`` (m, distance of the flown position to the planned polyline),
    ``landing_error_m`` (m, horizontal distance of the touchdown point to the goal),
    ``min_clearance_m`` (m, flown trajectory vs buildings; None without a world),
    ``energy_j`` (J, integral of the rotors' mechanical power sum kM Omega^3),
    ``realtime_factor`` (simulated s per wall-clock s), ``max_speed_m_s``, ``max_tilt_deg``.
    ``margin_violated`` is True when a world is given and the flight came closer than
    ``margin_m`` to a building.
    Record: ``t`` (N,) s, ``states`` (N, 17) (see dynamics/quad.py), ``rotor_commands`` (N, 4)
    rotor speed commands in rad/s, ``route`` (M, 3) the planned waypoints flown.
    ``start_s``: for a timed route, the time (s from its epoch) of the record's ``t = 0``
    (the reference leaves the ground at ``start_s + 0.5``, the route's first time); None
    otherwise.
    """

    status: str
    flight_time_s: float
    max_cross_track_m: float
    rms_cross_track_m: float
    landing_error_m: float
    min_clearance_m: float | None
    energy_j: float
    realtime_factor: float
    max_speed_m_s: float
    max_tilt_deg: float
    margin_m: float
    margin_violated: bool
    vehicle: str
    integrator: str
    dt_s: float
    cruise_speed_m_s: float
    wind_m_s: tuple[float, float, float]
    wall_time_s: float
    message: str = ""
    t: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    states: np.ndarray = field(default_factory=lambda: np.zeros((0, N_STATE)), repr=False)
    rotor_commands: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)), repr=False)
    route: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    start_s: float | None = None

    @property
    def landed(self) -> bool:
        """Whether the flight landed."""
        return self.status == "landed"

    def to_json(self) -> dict[str, Any]:
        """The metrics as one JSON-serialisable object (no arrays; NaN/inf become null)."""

        def num(v: float | None) -> float | None:
            return None if v is None or not math.isfinite(v) else float(v)

        return {
            "status": self.status,
            "flight_time_s": num(self.flight_time_s),
            "max_cross_track_m": num(self.max_cross_track_m),
            "rms_cross_track_m": num(self.rms_cross_track_m),
            "landing_error_m": num(self.landing_error_m),
            "min_clearance_m": num(self.min_clearance_m),
            "margin_m": float(self.margin_m),
            "margin_violated": bool(self.margin_violated),
            "energy_j": num(self.energy_j),
            "realtime_factor": num(self.realtime_factor),
            "max_speed_m_s": num(self.max_speed_m_s),
            "max_tilt_deg": num(self.max_tilt_deg),
            "vehicle": self.vehicle,
            "integrator": self.integrator,
            "dt_s": float(self.dt_s),
            "cruise_speed_m_s": float(self.cruise_speed_m_s),
            "wind_m_s": [float(v) for v in self.wind_m_s],
            "wall_time_s": float(self.wall_time_s),
            "samples": int(len(self.t)),
            "message": self.message,
            **({} if self.start_s is None else {"start_s": float(self.start_s)}),
        }


def _route_points(route: PlanResult | np.ndarray | Sequence[Sequence[float]]) -> np.ndarray:
    if isinstance(route, PlanResult):
        if not route.solved:
            raise InputError(
                f"route from planner {route.planner!r} has status {route.status!r}; "
                "only a solved route can be flown"
            )
        pts = route.path
    else:
        try:
            pts = np.asarray(route, dtype=float)
        except (TypeError, ValueError):
            raise InputError("route is not numeric; expected (N, 3) waypoints in metres") from None
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"route has shape {pts.shape}; expected (N, 3) waypoints in metres")
    if len(pts) < 2:
        raise InputError(f"route has {len(pts)} waypoint(s); a flight needs at least two")
    bad = ~np.all(np.isfinite(pts), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise InputError(f"route waypoint {i} {pts[i].tolist()} has a NaN or infinite coordinate")
    if (pts[:, 2] < -1e-9).any():
        i = int(np.argmax(pts[:, 2] < -1e-9))
        raise InputError(f"route waypoint {i} {pts[i].tolist()} is below the ground (z < 0)")
    return pts


def _flown_clearance(world: Any, pos: np.ndarray) -> float:
    """Minimum distance (m) of the flown path to the buildings: the exact segment clearance
    of the trajectory as a polyline through samples at most 0.2 m apart along it (the 100 Hz
    states, thinned). Points are measured first; segments are measured exactly only where
    their end points are within 0.2 m of the lowest point value, the only places where the
    minimum can lie (a segment of length <= 0.2 m is never more than 0.1 m below its ends)."""
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(step)])
    idx = np.unique(np.searchsorted(cum, np.arange(0.0, cum[-1] + 0.2, 0.2)).clip(0, len(pos) - 1))
    idx = np.union1d(idx, [0, len(pos) - 1])
    pts = pos[idx]
    airborne = pts[:, 2] > 0.05  # the ground itself is not an obstacle
    pts = pts[airborne] if airborne.sum() >= 2 else pts
    d = np.asarray(world.distance(pts), dtype=float)
    best = float(d.min())
    if len(pts) < 2 or not hasattr(world, "segments_clearance"):
        return best
    seg_len = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    near = np.minimum(d[:-1], d[1:]) - 0.5 * seg_len <= best
    if near.any():
        a, b = pts[:-1][near], pts[1:][near]
        best = min(best, float(np.min(world.segments_clearance(a, b))))
    return best


class NoisySensors:
    """A controller that sees the state through noisy sensors: white Gaussian noise of
    standard deviation ``position_m`` on the position and ``velocity_m_s`` on the velocity
    (world frame) added at every control period, seeded; the rest of the state exact."""

    def __init__(self, inner: Controller, position_m: float, velocity_m_s: float,
                 seed: int = 0) -> None:
        self.inner = inner
        self.sigma = (float(position_m), float(velocity_m_s))
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)

    def reset(self) -> None:
        """Reset the wrapped controller and the noise generator (to its seed)."""
        self.inner.reset()
        self.rng = np.random.default_rng(self.seed)

    def update(self, t_s: float, state: np.ndarray, setpoint: Setpoint,
               on_ground: bool) -> np.ndarray:
        """The wrapped controller's rotor speeds for the state with sensor noise added."""
        x = np.array(state, dtype=float)
        x[0:3] += self.rng.normal(0.0, self.sigma[0], 3)
        x[3:6] += self.rng.normal(0.0, self.sigma[1], 3)
        return self.inner.update(t_s, x, setpoint, on_ground)  # type: ignore[no-any-return]


def check_noise(noise: Sequence[float] | str | None) -> tuple[float, float]:
    """``(position m, velocity m/s)`` sensor noise standard deviations, each finite in [0,
    10], from two numbers or ``"P,V"``."""
    if noise is None:
        return (0.0, 0.0)
    parts = noise.split(",") if isinstance(noise, str) else list(noise)
    try:
        p, v = (float(x) for x in parts)
    except (TypeError, ValueError):
        raise InputError(f"sensor noise {shown(noise)}: expected P,V (standard deviations of "
                         "position in m and velocity in m/s)") from None
    for what, x in (("position", p), ("velocity", v)):
        if not math.isfinite(x) or not 0 <= x <= 10:
            raise InputError(f"sensor noise {shown(noise)}: the {what} deviation must be a "
                             "number in [0, 10]")
    return p, v


def check_flight_options(
    vehicle: str | VehicleParams,
    wind: Sequence[float] | str = (0.0, 0.0, 0.0),
    gust_m_s: float = 0.0,
    cruise_speed_m_s: float | None = None,
    dt_s: float = 0.01,
    integrator: str = "rk4",
) -> tuple[np.ndarray, float, float, float]:
    """Validate :func:`fly`'s options; returns ``(wind (3,) m/s, gust m/s, dt s, cruise m/s)``.

    Raises the same errors as :func:`fly` (so a CLI can check before planning).
    """
    veh = load_vehicle(vehicle)
    w_mean = _wind_vector(wind)
    gust = float(gust_m_s)
    if not math.isfinite(gust) or gust < 0:
        raise InputError(f"gust_m_s = {gust_m_s!r} must be a finite number of m/s >= 0")
    if integrator not in INTEGRATORS:
        raise unknown_name("integrator", str(integrator), INTEGRATORS)
    dt = _validate_dt(veh, dt_s)
    cruise = veh.cruise_speed_m_s if cruise_speed_m_s is None else float(cruise_speed_m_s)
    if not math.isfinite(cruise) or cruise < MIN_CRUISE_SPEED_M_S:
        raise InputError(f"cruise speed {shown(cruise_speed_m_s)} must be a number of m/s "
                         f">= {MIN_CRUISE_SPEED_M_S:g}")
    if cruise > veh.max_speed_m_s:
        raise SimulationError(
            f"cruise speed {cruise:g} m/s is above what {veh.name} can reach: its limit is "
            f"{veh.max_speed_m_s:g} m/s (drag-limited top speed at the "
            f"{veh.max_tilt_deg:g} deg tilt limit: {veh.reachable_speed_m_s:.1f} m/s)"
        )
    w_h = math.hypot(w_mean[0], w_mean[1]) + 2.0 * gust
    if w_h > 0.8 * veh.reachable_speed_m_s:
        gusts = f" + 2 x {gust:g} m/s gusts = {w_h:.1f} m/s" if gust > 0 else ""
        raise SimulationError(
            f"wind {math.hypot(w_mean[0], w_mean[1]):.1f} m/s{gusts} is beyond what "
            f"{veh.name} can hold against: limit {0.8 * veh.reachable_speed_m_s:.1f} m/s "
            "(80% of its drag-limited top speed)"
        )
    return w_mean, gust, dt, cruise


def fly(
    route: PlanResult | np.ndarray,
    vehicle: str | VehicleParams = "ardrone2",
    *,
    world: Any = None,
    margin_m: float | None = None,
    wind: Sequence[float] | str = (0.0, 0.0, 0.0),
    gust_m_s: float = 0.0,
    cruise_speed_m_s: float | None = None,
    dt_s: float = 0.01,
    integrator: str = "rk4",
    seed: int = 0,
    warn: bool = True,
    controller: Controller | ControllerFactory | None = None,
    sensor_noise: Sequence[float] | str | None = None,
) -> FlightResult:
    """Fly ``route`` closed loop: take off, follow the waypoints, land at the goal.

    Parameters
    ----------
    route
        A solved :class:`PlanResult` or (N, 3) waypoints in world metres (ENU, z = height).
        When the first (last) waypoint is in the air, a vertical take-off (landing) column
        from (to) the ground below it is added, as the paper's controller flew.
    vehicle
        ``"ardrone2"``, ``"crazyflie"``, a YAML parameter file, or :class:`VehicleParams`.
    world
        Geometry World; when given, the flown trajectory's minimum clearance is measured.
    margin_m
        Margin (m) the flight should keep; default the PlanResult's margin (0 for arrays).
    wind
        Constant wind (m/s, world), three numbers or ``"X,Y,Z"``.
    gust_m_s
        Standard deviation (m/s) of a Gauss-Markov gust added to the wind (seeded).
    cruise_speed_m_s
        Horizontal cruise speed (m/s); default the vehicle's, at most its ``max_speed_m_s``.
    dt_s
        Control period (s); the integrator substeps inside it. Bounded by
        ``vehicle.max_stable_dt_s``.
    integrator
        ``"rk4"`` (fixed step, fast) or ``"cvodes"`` (adaptive BDF, slower, reference).
    warn
        Print a warning line on stderr when the flight leaves the margin.
    sensor_noise
        ``(position m, velocity m/s)``: standard deviations of the white noise the
        controller sees on the state (:class:`NoisySensors`, seeded with ``seed``).
    controller
        The flight controller: a :class:`~utm_toolkit.control.base.Controller`, a factory
        ``(vehicle, dt_s) -> Controller`` (e.g. a controller class), or None for the
        cascaded PID (:class:`~utm_toolkit.control.pid.CascadedPID`). See
        ``utm_toolkit/control/README.md``.

    Raises
    ------
    InputError
        Unknown/invalid vehicle, a route with < 2 waypoints or NaN, bad wind or dt, a
        controller that is not one (or commands something other than four finite speeds).
    SimulationError
        Cruise speed or wind beyond what the vehicle can reach (the limit is in the message),
        dt_s above the stability bound, or a diverging simulation.
    """
    veh = load_vehicle(vehicle)
    pts = _route_points(route)
    w_mean, gust, dt, cruise = check_flight_options(
        veh, wind, gust_m_s, cruise_speed_m_s, dt_s, integrator
    )
    noise = check_noise(sensor_noise)
    if noise != (0.0, 0.0):
        inner = make_controller(CascadedPID if controller is None else controller, veh, dt)
        controller = NoisySensors(inner, noise[0], noise[1], seed)
    if margin_m is None:
        margin = float(route.margin_m) if isinstance(route, PlanResult) else 0.0
    else:
        margin = float(margin_m)
        if not math.isfinite(margin) or margin < 0:
            raise InputError(f"margin {margin_m!r} must be a finite number of metres >= 0")

    flown = pts
    holds = route_holds(route)
    if flown[0, 2] > 1e-6:
        flown = np.vstack([[flown[0, 0], flown[0, 1], 0.0], flown])
        holds = {i + 1: h for i, h in holds.items()}
    if flown[-1, 2] > 1e-6:
        flown = np.vstack([flown, [flown[-1, 0], flown[-1, 1], 0.0]])
    ref = RouteReference(
        flown, cruise, veh.max_climb_m_s, veh.max_descent_m_s, veh.max_accel_m_s2,
        holds=holds,
    )
    steps = (ref.duration_s + SETTLE_TIMEOUT_S) / dt
    if not steps <= MAX_SIM_STEPS:
        raise SimulationError(
            f"flying this route takes {ref.duration_s:.6g} s at {cruise:g} m/s: "
            f"{steps:.3g} control steps of {dt:g} s, more than the {MAX_SIM_STEPS} a flight "
            "may have; use a larger --dt or --cruise-speed, or a shorter route")
    n = int(math.ceil(steps)) + 1
    check_memory(n * SIM_STEP_BYTES, f"a flight of {n} control steps",
                 hint="use a larger --dt or a shorter route")
    tgrid = np.arange(n) * dt
    P, V, A = ref.sample(tgrid)
    W = wind_series(n, dt, w_mean, gust, seed)
    x0 = hover_state(veh, flown[0])
    x0[13:17] = veh.rotor_speed_min_rad_s  # on the ground, rotors idling
    trace = simulate(
        veh, P, V, A, x0=x0, dt_s=dt, wind=W, integrator=integrator, ground=True,
        land_after_s=ref.duration_s, controller=controller,
    )
    pos = trace.states[:, 0:3]
    xt = distance_to_polyline(pos, flown)
    omega = trace.states[:, 13:17]
    power = veh.torque_coeff * (np.abs(omega) ** 3).sum(axis=1)
    energy = float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(trace.t)))
    speed = np.linalg.norm(trace.states[:, 3:6], axis=1)
    final = trace.states[-1, 0:3]
    landing_err = float(math.hypot(final[0] - flown[-1, 0], final[1] - flown[-1, 1]))
    clearance: float | None = None
    violated = False
    msg = ""
    if world is not None:
        clearance = _flown_clearance(world, pos)
        if clearance < margin - 1e-6:
            violated = True
            msg = (
                f"flown trajectory came within {clearance:.2f} m of a building, inside the "
                f"{margin:g} m margin"
            )
            if warn:
                print(f"warning: {msg}", file=sys.stderr)
    status = "landed" if trace.landed else "timeout"
    if not trace.landed:
        extra = (
            f"did not settle on the ground within {SETTLE_TIMEOUT_S:g} s of the reference's "
            f"end (final height {final[2]:.2f} m)"
        )
        msg = f"{msg}; {extra}" if msg else extra
    flight_time = float(trace.t[-1]) if len(trace.t) else 0.0
    return FlightResult(
        status=status,
        flight_time_s=flight_time,
        max_cross_track_m=float(xt.max()),
        rms_cross_track_m=float(np.sqrt(np.mean(xt**2))),
        landing_error_m=landing_err,
        min_clearance_m=clearance,
        energy_j=energy,
        realtime_factor=flight_time / trace.wall_time_s if trace.wall_time_s > 0 else math.inf,
        max_speed_m_s=float(speed.max()),
        max_tilt_deg=float(tilt_deg(trace.states[:, 6:10]).max()),
        margin_m=margin,
        margin_violated=violated,
        vehicle=veh.name,
        integrator=integrator,
        dt_s=dt,
        cruise_speed_m_s=cruise,
        wind_m_s=(float(w_mean[0]), float(w_mean[1]), float(w_mean[2])),
        wall_time_s=trace.wall_time_s,
        message=msg,
        t=trace.t,
        states=trace.states,
        rotor_commands=trace.rotor_commands,
        route=flown,
        start_s=(None if not isinstance(route, PlanResult) or route.times_s is None
                 else float(route.times_s[0]) - ref.t0),
    )


def route_holds(route: Any) -> dict[int, float]:
    """The stops of a timed route (a PlanResult with ``times_s``): the index of each
    waypoint given twice in a row -> the seconds between its two times (a hover; 0 is a
    stop without one). Empty for untimed routes."""
    times = getattr(route, "times_s", None)
    if not isinstance(route, PlanResult) or times is None:
        return {}
    p = route.path
    return {i: float(times[i + 1] - times[i]) for i in range(len(p) - 1)
            if float(np.linalg.norm(p[i + 1] - p[i])) <= 1e-9}


# --------------------------------------------------------------------------- trajectory CSV
@dataclass(frozen=True)
class Trajectory:
    """A trajectory read back from CSV: ``t`` (N,) s, ``states`` (N, 13) = x..r (see
    :data:`CSV_COLUMNS`), ``rotor_commands`` (N, 4) rad/s."""

    t: np.ndarray
    states: np.ndarray
    rotor_commands: np.ndarray

    @property
    def positions(self) -> np.ndarray:
        """Positions (N, 3), m."""
        return self.states[:, 0:3]

    @property
    def velocities(self) -> np.ndarray:
        """Velocities (N, 3), m/s."""
        return self.states[:, 3:6]

    @property
    def quaternions(self) -> np.ndarray:
        """(N, 4) body-to-world quaternions (w, x, y, z)."""
        return self.states[:, 6:10]

    @property
    def body_rates(self) -> np.ndarray:
        """Body angular rates (N, 3), rad/s."""
        return self.states[:, 10:13]


def write_trajectory_csv(result: FlightResult, path: str | Path) -> Path:
    """Write ``t,x,y,z,vx,vy,vz,qw,qx,qy,qz,p,q,r,u1,u2,u3,u4`` (SI; u1..u4 are the rotor
    speed commands in rad/s, rotors at 45/135/225/315 deg from body x) to ``path``, through
    a temporary file (a failed write leaves no truncated CSV).

    Raises
    ------
    OutputError
        When the file cannot be written (folder not writable, full disk, not a file).
    """
    out = Path(path)
    data = np.column_stack([result.t, result.states[:, 0:13], result.rotor_commands])
    if str(out.parent) not in ("", "."):
        check_output_dir(out.parent, "trajectory CSV folder")
    with atomic_path(out, "trajectory CSV") as tmp:
        np.savetxt(tmp, data, delimiter=",", header=",".join(CSV_COLUMNS), comments="",
                   fmt="%.9g")
    return out


def read_trajectory_csv(path: str | Path) -> Trajectory:
    """Read a file written by :func:`write_trajectory_csv`.

    Raises
    ------
    InputError
        When the file is missing, its header is not exactly :data:`CSV_COLUMNS`, or a value
        is not numeric.
    """
    p = Path(path)
    text = read_text(p, "flight file")
    header = text.partition("\n")[0].strip()
    if header != ",".join(CSV_COLUMNS):
        raise InputError(
            f"trajectory CSV {str(p)!r} has header {header[:80]!r}; "
            f"expected {','.join(CSV_COLUMNS)}"
        )
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise InputError(f"trajectory CSV {str(p)!r} has a non-numeric value: "
                         f"{str(exc)[:120]}") from None
    if data.shape[1] != len(CSV_COLUMNS):
        raise InputError(f"trajectory CSV {str(p)!r} has {data.shape[1]} columns; expected 18")
    return Trajectory(data[:, 0], data[:, 1:14], data[:, 14:18])
