"""Quadrotor rigid-body model in CasADi symbolics, vehicle presets, and fixed-period integrators.

State ``x`` (17 entries, SI units, world frame ENU, body frame FLU = x forward, y left, z up):

====== ======================================================================
index  meaning
====== ======================================================================
0:3    position p (m), world
3:6    velocity v (m/s), world
6:10   attitude quaternion q = (qw, qx, qy, qz), body -> world, unit norm
10:13  body rates omega = (p, q, r) (rad/s), body frame
13:17  rotor speeds Omega_1..4 (rad/s), first-order lag behind the commands
====== ======================================================================

Input ``u`` (4): rotor speed commands (rad/s), clipped to the vehicle's rotor speed limits.
Disturbance ``w`` (3): wind velocity (m/s), world frame.

Rotors sit in an X layout at angles 45, 135, 225, 315 deg from body x at ``arm_length_m``;
rotor i produces thrust ``kT Omega_i^2`` along body z and a reaction yaw torque
``s_i kM Omega_i^2`` with s = (+1, -1, +1, -1). Drag is linear in the air-relative velocity,
per body axis. The quaternion avoids the Euler-angle singularity; it is re-normalised after
every integration step. An optional ground (z = 0) is a stiff spring-damper with friction,
so take-off and landing are physical rather than special cases.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, SimulationError, UnknownNameError, unknown_name
from ..io.inputs import parse_yaml, read_text, shown

GRAVITY_M_S2 = 9.81
N_STATE = 17
#: Rotor angles (rad) from body x, and the sign of each rotor's reaction yaw torque.
ROTOR_ANGLES_RAD = tuple(math.radians(a) for a in (45.0, 135.0, 225.0, 315.0))
ROTOR_YAW_SIGNS = (1.0, -1.0, 1.0, -1.0)

# Ground contact: stiffness (1/s^2, per unit mass) and damping (1/s); static sag g/k = 5 mm.
_GROUND_K = 2000.0
_GROUND_C = 60.0
_GROUND_FRICTION = 8.0  # 1/s, horizontal velocity damping while in contact
_GROUND_SPIN_DAMP = 20.0  # 1/s, body-rate damping while in contact


@dataclass(frozen=True)
class Gains:
    """Cascaded PID gains (see control/pid.py for the loop structure and units)."""

    pos_kp_xy: float = 1.0
    pos_kp_z: float = 1.2
    vel_kp_xy: float = 3.5
    vel_ki_xy: float = 1.5
    vel_kd_xy: float = 0.05
    vel_kp_z: float = 4.0
    vel_ki_z: float = 1.0
    vel_kd_z: float = 0.0
    vel_i_limit_m_s2: float = 2.0
    att_kp_xy: float = 6.0
    att_kp_z: float = 2.0
    rate_kp_xy: float = 18.0
    rate_ki_xy: float = 5.0
    rate_kd_xy: float = 0.02
    rate_kp_z: float = 8.0
    rate_ki_z: float = 1.0
    rate_kd_z: float = 0.0
    rate_i_limit_rad_s2: float = 10.0
    d_filter_hz: float = 20.0


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters, flight limits and controller gains of one quadrotor (SI units).

    ``thrust_coeff`` kT in N/(rad/s)^2 and ``torque_coeff`` kM in N m/(rad/s)^2 are per rotor;
    ``drag_coeff_xy``/``drag_coeff_z`` in N s/m act on the air-relative velocity in body axes.
    """

    name: str
    mass_kg: float
    inertia_kg_m2: tuple[float, float, float]
    arm_length_m: float
    thrust_coeff: float
    torque_coeff: float
    rotor_speed_min_rad_s: float
    rotor_speed_max_rad_s: float
    motor_time_constant_s: float
    drag_coeff_xy: float = 0.0
    drag_coeff_z: float = 0.0
    max_speed_m_s: float = 5.0
    cruise_speed_m_s: float = 3.0
    max_climb_m_s: float = 1.5
    max_descent_m_s: float = 1.0
    max_accel_m_s2: float = 2.0
    max_tilt_deg: float = 25.0
    max_body_rate_rad_s: float = 3.5
    gains: Gains = field(default_factory=Gains)
    description: str = ""
    source: str = ""

    # -- derived quantities -------------------------------------------------------------
    @property
    def weight_n(self) -> float:
        """Weight (N): mass times standard gravity."""
        return self.mass_kg * GRAVITY_M_S2

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        """Rotor speed (rad/s) at which the four rotors carry the weight."""
        return math.sqrt(self.weight_n / (4.0 * self.thrust_coeff))

    @property
    def thrust_to_weight(self) -> float:
        """Maximum total rotor thrust over the weight (dimensionless)."""
        return 4.0 * self.thrust_coeff * self.rotor_speed_max_rad_s**2 / self.weight_n

    @property
    def reachable_speed_m_s(self) -> float:
        """Steady horizontal speed (m/s) at the tilt limit with linear drag (inf if no drag)."""
        if self.drag_coeff_xy <= 0:
            return math.inf
        return self.weight_n * math.tan(math.radians(self.max_tilt_deg)) / self.drag_coeff_xy

    @property
    def rotor_positions_m(self) -> np.ndarray:
        """(4, 2) body x, y of the rotors (m)."""
        a = np.asarray(ROTOR_ANGLES_RAD)
        return self.arm_length_m * np.stack([np.cos(a), np.sin(a)], axis=1)

    @property
    def allocation_matrix(self) -> np.ndarray:
        """(4, 4) A with [T, tau_x, tau_y, tau_z] = A @ (per-rotor thrusts, N)."""
        xy = self.rotor_positions_m
        ratio = self.torque_coeff / self.thrust_coeff
        return np.array(
            [np.ones(4), xy[:, 1], -xy[:, 0], ratio * np.asarray(ROTOR_YAW_SIGNS)], dtype=float
        )

    @property
    def marginal_dt_s(self) -> float:
        """Control period (s) at which the sampled inner rate loop becomes unstable.

        Model: proportional rate loop (gain ``k = max(rate_kp_xy, rate_kp_z)``, 1/s) acting
        through the first-order motor lag ``tau`` on an integrator, with a zero-order hold of
        period dt, discretised exactly; the bound is where the closed loop's spectral radius
        reaches 1 (bisection).
        """
        return _marginal_dt(max(self.gains.rate_kp_xy, self.gains.rate_kp_z),
                            self.motor_time_constant_s)

    @property
    def max_stable_dt_s(self) -> float:
        """Largest control period (s) accepted: a third of :attr:`marginal_dt_s`.

        Why a third: with rotor saturation the closed loop stays bounded past the marginal
        value but oscillates (a limit cycle, not NaN), and it degrades well before it (a 1 m
        step overshoots badly from about 0.7 x the marginal period on the presets); a third
        keeps every preset well inside the good region.
        """
        return self.marginal_dt_s / 3.0


def _marginal_dt(k: float, tau: float) -> float:
    if k <= 0:
        return 1.0

    def rho(dt: float) -> float:
        e = math.exp(-dt / tau)
        phi = np.array(
            [[1.0 - k * (dt - tau * (1.0 - e)), tau * (1.0 - e)], [-k * (1.0 - e), e]]
        )
        return float(np.abs(np.linalg.eigvals(phi)).max())

    lo, hi = 1e-6, 10.0 * tau + 4.0 / k
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if rho(mid) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


_REQUIRED_POSITIVE = (
    "mass_kg",
    "arm_length_m",
    "thrust_coeff",
    "torque_coeff",
    "rotor_speed_max_rad_s",
    "motor_time_constant_s",
)
_LIMIT_KEYS = (
    "max_speed_m_s",
    "cruise_speed_m_s",
    "max_climb_m_s",
    "max_descent_m_s",
    "max_accel_m_s2",
    "max_tilt_deg",
    "max_body_rate_rad_s",
)


#: Largest magnitude of any vehicle parameter (SI): far beyond any drone, small enough that
#: the CasADi model stays in floating-point range.
MAX_PARAMETER = 1e9
#: Smallest non-zero magnitude (SI): a tiny drone's torque coefficient is ~1e-10 N m s^2;
#: denormal values like 1e-310 only make the model divide by almost zero.
MIN_PARAMETER = 1e-15


def _number(where: str, key: str, value: Any, *, positive: bool, allow_zero: bool = False) -> float:
    if isinstance(value, bool):
        raise InputError(f"{where}: {key} = {shown(value)} is not a number")
    try:
        num = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{where}: {key} = {shown(value)} is not a number") from None
    if not math.isfinite(num) or abs(num) > MAX_PARAMETER or 0 < abs(num) < MIN_PARAMETER:
        raise InputError(f"{where}: {key} = {shown(value)} must be 0 or a finite number "
                         f"between {MIN_PARAMETER:g} and {MAX_PARAMETER:g} in magnitude")
    if positive and (num < 0 or (num == 0 and not allow_zero)):
        need = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{where}: {key} = {shown(value)} must be {need}")
    return num


def vehicle_from_mapping(data: Mapping[str, Any], where: str = "vehicle") -> VehicleParams:
    """Build and validate a :class:`VehicleParams` from a parsed YAML mapping.

    Raises
    ------
    InputError
        Naming ``where`` and the key for a missing, non-numeric or non-positive mass, inertia,
        coefficient or limit.
    """
    if not isinstance(data, Mapping):
        raise InputError(
            f"{where}: expected a mapping of vehicle parameters, got {type(data).__name__}"
        )
    kw: dict[str, Any] = {"name": str(data.get("name", Path(where).stem))}
    for key in _REQUIRED_POSITIVE:
        if key not in data:
            raise InputError(f"{where}: missing required parameter {key!r}")
        kw[key] = _number(where, key, data[key], positive=True)
    inertia = data.get("inertia_kg_m2")
    if inertia is None:
        raise InputError(f"{where}: missing required parameter 'inertia_kg_m2' ([Ixx, Iyy, Izz])")
    if not isinstance(inertia, list | tuple) or len(inertia) != 3:
        raise InputError(
            f"{where}: inertia_kg_m2 = {inertia!r}; expected [Ixx, Iyy, Izz] in kg m^2"
        )
    kw["inertia_kg_m2"] = tuple(
        _number(where, f"inertia_kg_m2[{i}]", v, positive=True) for i, v in enumerate(inertia)
    )
    kw["rotor_speed_min_rad_s"] = _number(
        where, "rotor_speed_min_rad_s", data.get("rotor_speed_min_rad_s", 0.0),
        positive=True, allow_zero=True,
    )
    if kw["rotor_speed_min_rad_s"] >= kw["rotor_speed_max_rad_s"]:
        raise InputError(f"{where}: rotor_speed_min_rad_s must be below rotor_speed_max_rad_s")
    for key in ("drag_coeff_xy", "drag_coeff_z"):
        kw[key] = _number(where, key, data.get(key, 0.0), positive=True, allow_zero=True)
    limits = data.get("limits", {}) or {}
    if not isinstance(limits, Mapping):
        raise InputError(f"{where}: limits must be a mapping")
    for key in _LIMIT_KEYS:
        if key in limits:
            kw[key] = _number(where, f"limits.{key}", limits[key], positive=True)
    gains_in = data.get("gains", {}) or {}
    if not isinstance(gains_in, Mapping):
        raise InputError(f"{where}: gains must be a mapping")
    gnames = {f.name for f in fields(Gains)}
    bad = [k for k in gains_in if k not in gnames]
    if bad:
        raise unknown_name(f"gain in {where}:", str(bad[0]), sorted(gnames))
    gkw = {
        k: _number(where, f"gains.{k}", v, positive=True, allow_zero=True)
        for k, v in gains_in.items()
    }
    kw["gains"] = Gains(**gkw)
    kw["description"] = str(data.get("description", ""))
    kw["source"] = where
    params = VehicleParams(**kw)
    if params.thrust_to_weight <= 1.05:
        raise InputError(
            f"{where}: thrust-to-weight {params.thrust_to_weight:.2f} at rotor_speed_max_rad_s; "
            "expected > 1.05 to hover and manoeuvre"
        )
    if params.max_tilt_deg >= 80:
        raise InputError(f"{where}: limits.max_tilt_deg = {params.max_tilt_deg} must be < 80")
    return params


def _preset_dir() -> Any:
    return resources.files("utm_toolkit").joinpath("data", "vehicles")


#: The documented example file beside the presets: a starting point, not a preset.
TEMPLATE_FILE = "TEMPLATE.yaml"


def list_vehicles() -> list[str]:
    """Names of the bundled vehicle presets (``ardrone2``, ``crazyflie``, ...): every
    ``data/vehicles/*.yaml`` except :data:`TEMPLATE_FILE`."""
    return sorted(
        p.name[:-5] for p in _preset_dir().iterdir()
        if p.name.endswith(".yaml") and p.name != TEMPLATE_FILE
    )


def vehicle_template_path() -> Path:
    """Path of ``TEMPLATE.yaml``, every vehicle field documented; copy it to make a vehicle
    file for ``load_vehicle(path)`` / ``utm simulate --vehicle FILE``."""
    return Path(str(_preset_dir().joinpath(TEMPLATE_FILE)))


@lru_cache(maxsize=32)
def _load_cached(name_or_path: str) -> VehicleParams:
    presets = list_vehicles()
    if name_or_path in presets:
        res = _preset_dir().joinpath(f"{name_or_path}.yaml")
        text = res.read_text(encoding="utf-8")
        where = f"vehicle preset {name_or_path!r}"
    else:
        path = Path(name_or_path)
        looks_like_file = path.suffix.lower() in (".yaml", ".yml") or "/" in name_or_path
        if not looks_like_file:
            raise UnknownNameError(
                f"unknown vehicle {name_or_path!r}; expected one of: {', '.join(presets)} "
                "(or a .yaml parameter file)"
            )
        if not os.path.lexists(path):
            raise InputError(f"vehicle file {shown(name_or_path)} does not exist")
        text = read_text(path, "vehicle file")
        where = f"vehicle file {shown(name_or_path)}"
    data = parse_yaml(text, where)
    params = vehicle_from_mapping(data if data is not None else {}, where)
    return replace(params, source=where)


def load_vehicle(name_or_path: str | VehicleParams) -> VehicleParams:
    """A preset by name (see :func:`list_vehicles`) or a YAML parameter file, validated.

    Raises
    ------
    UnknownNameError
        For an unknown preset name (the message lists the presets).
    InputError
        For a missing file or a missing, non-numeric or non-positive parameter.
    """
    if isinstance(name_or_path, VehicleParams):
        return name_or_path
    return _load_cached(str(name_or_path))


# --------------------------------------------------------------------------- CasADi model
def _ode_expr(params: VehicleParams, x: Any, u: Any, w: Any, ground: bool) -> Any:
    """Symbolic xdot(x, u, w) (casadi SX)."""
    import casadi as ca

    m = params.mass_kg
    Jx, Jy, Jz = params.inertia_kg_m2
    kT, kM = params.thrust_coeff, params.torque_coeff
    vel = x[3:6]
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    om = x[10:13]
    rot = x[13:17]
    R = ca.vertcat(
        ca.horzcat(1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)),
        ca.horzcat(2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)),
        ca.horzcat(2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)),
    )
    thrusts = kT * rot * rot
    xy = params.rotor_positions_m
    T = ca.sum1(thrusts)
    tau = ca.vertcat(
        ca.dot(ca.DM(xy[:, 1]), thrusts),
        -ca.dot(ca.DM(xy[:, 0]), thrusts),
        kM * ca.dot(ca.DM(ROTOR_YAW_SIGNS), rot * rot),
    )
    drag = ca.DM([params.drag_coeff_xy, params.drag_coeff_xy, params.drag_coeff_z])
    v_air_body = R.T @ (vel - w)
    force = R[:, 2] * T - R @ (drag * v_air_body) + ca.vertcat(0, 0, -m * GRAVITY_M_S2)
    alpha_extra = ca.DM.zeros(3)
    if ground:
        z, vz = x[2], x[5]
        contact = ca.if_else(z < 0, 1.0, 0.0)
        fz = ca.fmax(0.0, m * (_GROUND_K * (-z) - _GROUND_C * vz)) * contact
        force = force + ca.vertcat(
            -m * _GROUND_FRICTION * vel[0] * contact, -m * _GROUND_FRICTION * vel[1] * contact, fz
        )
        alpha_extra = -_GROUND_SPIN_DAMP * om * contact
    acc = force / m
    # q_dot = 0.5 * q (x) (0, omega)
    p_, q_, r_ = om[0], om[1], om[2]
    qdot = 0.5 * ca.vertcat(
        -qx * p_ - qy * q_ - qz * r_,
        qw * p_ + qy * r_ - qz * q_,
        qw * q_ + qz * p_ - qx * r_,
        qw * r_ + qx * q_ - qy * p_,
    )
    J = ca.DM([Jx, Jy, Jz])
    omdot = (tau - ca.cross(om, J * om)) / J + alpha_extra
    u_clip = ca.fmin(ca.fmax(u, params.rotor_speed_min_rad_s), params.rotor_speed_max_rad_s)
    rotdot = (u_clip - rot) / params.motor_time_constant_s
    return ca.vertcat(vel, acc, qdot, omdot, rotdot)


@lru_cache(maxsize=16)
def dynamics_function(params: VehicleParams, ground: bool = False) -> Any:
    """CasADi Function ``f(x[17], u[4], w[3]) -> xdot[17]`` of the continuous model."""
    import casadi as ca

    x = ca.SX.sym("x", N_STATE)
    u = ca.SX.sym("u", 4)
    w = ca.SX.sym("w", 3)
    return ca.Function("quad_ode", [x, u, w], [_ode_expr(params, x, u, w, ground)],
                       ["x", "u", "w"], ["xdot"])


def _normalise_q(ca: Any, x: Any) -> Any:
    q = x[6:10]
    return ca.vertcat(x[0:6], q / ca.norm_2(q), x[10:N_STATE])


def substeps_for(params: VehicleParams, dt_s: float) -> int:
    """RK4 substeps per control period: keep h <= min(tau_motor / 4, 2.5 ms)."""
    h_max = min(params.motor_time_constant_s / 4.0, 0.0025)
    return max(1, math.ceil(dt_s / h_max - 1e-9))


@lru_cache(maxsize=32)
def step_function(
    params: VehicleParams, dt_s: float, integrator: str = "rk4", ground: bool = True
) -> Any:
    """CasADi Function ``F(x, u, w) -> x_next`` advancing one control period ``dt_s`` (s).

    ``integrator="rk4"``: fixed-step RK4 with :func:`substeps_for` substeps unrolled into one
    expression graph, so one Python call covers a whole control period. ``"cvodes"``: SUNDIALS
    CVODES (BDF, adaptive, reltol 1e-8). The quaternion is re-normalised at the end.
    """
    import casadi as ca

    f = dynamics_function(params, ground)
    x = ca.SX.sym("x", N_STATE)
    u = ca.SX.sym("u", 4)
    w = ca.SX.sym("w", 3)
    if integrator == "rk4":
        n = substeps_for(params, dt_s)
        h = dt_s / n
        xk = x
        for _ in range(n):
            k1 = f(xk, u, w)
            k2 = f(xk + 0.5 * h * k1, u, w)
            k3 = f(xk + 0.5 * h * k2, u, w)
            k4 = f(xk + h * k3, u, w)
            xk = xk + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
        return ca.Function("quad_rk4", [x, u, w], [_normalise_q(ca, xk)], ["x", "u", "w"], ["xf"])
    if integrator == "cvodes":
        pu = ca.SX.sym("p", 7)
        dae = {"x": x, "p": pu, "ode": f(x, pu[0:4], pu[4:7])}
        opts = {"reltol": 1e-8, "abstol": 1e-10, "max_num_steps": 100000}
        intg = ca.integrator("quad_cvodes", "cvodes", dae, 0.0, dt_s, opts)
        xm = ca.MX.sym("x", N_STATE)
        um = ca.MX.sym("u", 4)
        wm = ca.MX.sym("w", 3)
        xf = intg(x0=xm, p=ca.vertcat(um, wm))["xf"]
        return ca.Function("quad_cvodes_step", [xm, um, wm], [_normalise_q(ca, xf)],
                           ["x", "u", "w"], ["xf"])
    raise unknown_name("integrator", integrator, ["rk4", "cvodes"])


def linearize(
    params: VehicleParams,
    x0: np.ndarray | None = None,
    u0: np.ndarray | None = None,
    wind: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Jacobians ``A = df/dx`` (17x17) and ``B = df/du`` (17x4) of the model at (x0, u0).

    Defaults to hover at the origin (rotors at the hover speed). Uses CasADi's algorithmic
    differentiation of the same symbolic model the simulator integrates.
    """
    import casadi as ca

    x0 = hover_state(params) if x0 is None else np.asarray(x0, dtype=float)
    u0 = np.full(4, params.hover_rotor_speed_rad_s) if u0 is None else np.asarray(u0, float)
    x = ca.SX.sym("x", N_STATE)
    u = ca.SX.sym("u", 4)
    w = ca.SX.sym("w", 3)
    xdot = _ode_expr(params, x, u, w, ground=False)
    jac = ca.Function("quad_jacobians", [x, u, w], [ca.jacobian(xdot, x), ca.jacobian(xdot, u)])
    A, B = jac(x0, u0, np.asarray(wind, dtype=float))
    return np.array(A), np.array(B)


def hover_state(
    params: VehicleParams, position: tuple[float, float, float] | np.ndarray = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """State (17,) at rest at ``position`` (m), level, rotors at the hover speed."""
    x = np.zeros(N_STATE)
    x[0:3] = np.asarray(position, dtype=float)
    x[6] = 1.0
    x[13:17] = params.hover_rotor_speed_rad_s
    return x


def check_state(x: np.ndarray, t_s: float, speed_limit_m_s: float) -> None:
    """Raise SimulationError if the state is non-finite or physically runaway."""
    if not np.all(np.isfinite(x)):
        raise SimulationError(f"simulation diverged at t = {t_s:.2f} s: state became NaN/inf")
    speed = float(np.linalg.norm(x[3:6]))
    if speed > speed_limit_m_s:
        raise SimulationError(
            f"simulation diverged at t = {t_s:.2f} s: speed {speed:.1f} m/s exceeds the "
            f"runaway limit {speed_limit_m_s:.1f} m/s"
        )
    rate = float(np.abs(x[10:13]).max())
    if rate > 200.0:
        raise SimulationError(
            f"simulation diverged at t = {t_s:.2f} s: body rate {rate:.0f} rad/s (> 200)"
        )
