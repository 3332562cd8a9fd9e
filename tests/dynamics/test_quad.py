"""The CasADi quadrotor model against closed-form physics and finite differences."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from utm_toolkit.dynamics.quad import (
    GRAVITY_M_S2,
    dynamics_function,
    hover_state,
    linearize,
    list_vehicles,
    load_vehicle,
    step_function,
)
from utm_toolkit.errors import InputError, UnknownNameError

G = GRAVITY_M_S2


def run_open_loop(params, x0, u, seconds, dt=0.01, integrator="rk4", ground=False):
    F = step_function(params, dt, integrator, ground)
    x = np.asarray(x0, float)
    xs = [x]
    for _ in range(int(round(seconds / dt))):
        x = np.asarray(F(x, u, np.zeros(3))).reshape(-1)
        xs.append(x)
    return np.array(xs)


def test_presets_listed_and_hover_speed_matches_their_sources():
    assert {"ardrone2", "crazyflie"} <= set(list_vehicles())
    ar = load_vehicle("ardrone2")
    cf = load_vehicle("crazyflie")
    # the YAML files state these hover speeds from their sources (350 rad/s; 14 480 rpm)
    assert ar.hover_rotor_speed_rad_s == pytest.approx(350.0, rel=0.01)
    assert cf.hover_rotor_speed_rad_s == pytest.approx(14480 * 2 * math.pi / 60, rel=0.01)
    assert cf.thrust_to_weight == pytest.approx(2.25, rel=0.01)


def test_free_fall_at_g_without_thrust_or_drag():
    p = replace(load_vehicle("ardrone2"), rotor_speed_min_rad_s=0.0, drag_coeff_xy=0.0,
                drag_coeff_z=0.0)
    x0 = hover_state(p, (0, 0, 100))
    x0[13:17] = 0.0
    xs = run_open_loop(p, x0, np.zeros(4), 2.0)
    t = np.arange(len(xs)) * 0.01
    np.testing.assert_allclose(xs[:, 2], 100 - 0.5 * G * t**2, atol=1e-9)
    np.testing.assert_allclose(xs[:, 5], -G * t, atol=1e-9)
    # mechanical energy per unit mass is conserved
    e = 0.5 * xs[:, 5] ** 2 + G * xs[:, 2]
    np.testing.assert_allclose(e, e[0], atol=1e-8)


def test_free_fall_with_linear_drag_matches_closed_form():
    p = replace(load_vehicle("ardrone2"), rotor_speed_min_rad_s=0.0)
    x0 = hover_state(p, (0, 0, 100))
    x0[13:17] = 0.0
    xs = run_open_loop(p, x0, np.zeros(4), 3.0)
    t = np.arange(len(xs)) * 0.01
    m, d = p.mass_kg, p.drag_coeff_z
    vt = m * G / d
    v = -vt * (1 - np.exp(-d * t / m))
    z = 100 - vt * t + vt * m / d * (1 - np.exp(-d * t / m))
    np.testing.assert_allclose(xs[:, 5], v, atol=1e-8)
    np.testing.assert_allclose(xs[:, 2], z, atol=1e-8)


@pytest.mark.parametrize("name", ["ardrone2", "crazyflie"])
def test_pure_yaw_torque_spins_up_at_torque_over_inertia(name):
    p = load_vehicle(name)
    hi, lo = 1.1 * p.hover_rotor_speed_rad_s, 0.9 * p.hover_rotor_speed_rad_s
    rotors = np.array([hi, lo, hi, lo])  # yaw signs (+, -, +, -): net yaw torque, no roll/pitch
    x0 = hover_state(p, (0, 0, 50))
    x0[13:17] = rotors
    xs = run_open_loop(p, x0, rotors, 1.0, dt=0.005)
    t = np.arange(len(xs)) * 0.005
    tau_z = p.torque_coeff * 2 * (hi**2 - lo**2)
    alpha = tau_z / p.inertia_kg_m2[2]
    np.testing.assert_allclose(xs[:, 12], alpha * t, rtol=1e-9, atol=1e-12)
    assert np.abs(xs[:, 10:12]).max() < 1e-9
    yaw = np.unwrap(2 * np.arctan2(xs[:, 9], xs[:, 6]))
    np.testing.assert_allclose(yaw, 0.5 * alpha * t**2, atol=1e-9)


def test_torque_free_asymmetric_spin_conserves_momentum_and_energy():
    p = replace(load_vehicle("ardrone2"), rotor_speed_min_rad_s=0.0)
    J = np.array(p.inertia_kg_m2)
    x0 = hover_state(p, (0, 0, 100))
    x0[13:17] = 0.0
    x0[10:13] = [1.0, 0.1, 4.0]  # spin near the major axis plus wobble
    xs = run_open_loop(p, x0, np.zeros(4), 3.0, dt=0.002)
    from utm_toolkit.control.pid import quat_to_rot

    L = np.array([quat_to_rot(x[6:10]) @ (J * x[10:13]) for x in xs])
    np.testing.assert_allclose(L, np.repeat(L[:1], len(L), axis=0), atol=1e-9)
    ke = 0.5 * (J * xs[:, 10:13] ** 2).sum(axis=1)
    np.testing.assert_allclose(ke, ke[0], rtol=1e-8)
    # the body rates really did move (it is not a trivial steady spin)
    assert np.ptp(xs[:, 10]) > 0.1
    np.testing.assert_allclose(np.linalg.norm(xs[:, 6:10], axis=1), 1.0, atol=1e-12)


def test_rk4_and_cvodes_agree_open_loop():
    p = load_vehicle("crazyflie")
    x0 = hover_state(p, (0, 0, 10))
    h = p.hover_rotor_speed_rad_s
    u = np.array([1.02 * h, 1.0 * h, 0.99 * h, 1.01 * h])
    a = run_open_loop(p, x0, u, 1.0, dt=0.01, integrator="rk4")
    b = run_open_loop(p, x0, u, 1.0, dt=0.01, integrator="cvodes")
    assert np.abs(a[-1, 0:3] - x0[0:3]).max() > 0.05  # it moved
    np.testing.assert_allclose(a[:, 0:13], b[:, 0:13], atol=2e-6)


def test_linearisation_matches_finite_differences_and_hover_physics():
    p = load_vehicle("ardrone2")
    x0 = hover_state(p, (1, 2, 3))
    x0[6:10] = [math.cos(0.1), 0.0, 0.0, math.sin(0.1)]  # some yaw
    x0[3:6] = [0.5, -0.2, 0.1]
    u0 = np.full(4, 1.05 * p.hover_rotor_speed_rad_s)
    A, B = linearize(p, x0, u0)
    f = dynamics_function(p, False)
    eps = 1e-6
    Afd = np.zeros_like(A)
    for i in range(17):
        dx = np.zeros(17)
        dx[i] = eps
        Afd[:, i] = (np.array(f(x0 + dx, u0, np.zeros(3))) - np.array(f(x0 - dx, u0, np.zeros(3)))
                     ).reshape(-1) / (2 * eps)
    np.testing.assert_allclose(A, Afd, atol=1e-5, rtol=1e-6)
    # at hover: tilting the quaternion by qy accelerates +x at 2 g; rotor speed -> z accel
    A0, B0 = linearize(p)
    assert A0[3, 8] == pytest.approx(2 * G, rel=1e-9)
    assert A0[4, 7] == pytest.approx(-2 * G, rel=1e-9)
    wh = p.hover_rotor_speed_rad_s
    assert A0[5, 13] == pytest.approx(2 * p.thrust_coeff * wh / p.mass_kg, rel=1e-9)
    np.testing.assert_allclose(B0[13:17], np.eye(4) / p.motor_time_constant_s)


def test_ground_holds_a_resting_vehicle():
    p = load_vehicle("ardrone2")
    x0 = hover_state(p, (0, 0, 0))
    x0[13:17] = p.rotor_speed_min_rad_s
    xs = run_open_loop(p, x0, np.zeros(4), 2.0, ground=True)
    # static sag of the contact spring is g / k = 4.9 mm
    assert xs[-1, 2] == pytest.approx(-G / 2000.0, abs=5e-4)
    assert abs(xs[-1, 5]) < 1e-3


# ----------------------------------------------------------------------------- bad input
GOOD = """
name: mine
mass_kg: 0.5
inertia_kg_m2: [3.0e-3, 3.0e-3, 5.0e-3]
arm_length_m: 0.2
thrust_coeff: 1.0e-5
torque_coeff: 2.0e-7
rotor_speed_min_rad_s: 50
rotor_speed_max_rad_s: 600
motor_time_constant_s: 0.03
"""


def write(tmp_path, text, name="v.yaml"):
    f = tmp_path / name
    f.write_text(text)
    return str(f)


def test_user_vehicle_file_loads(tmp_path):
    v = load_vehicle(write(tmp_path, GOOD))
    assert v.name == "mine" and v.mass_kg == 0.5
    assert v.hover_rotor_speed_rad_s == pytest.approx(math.sqrt(0.5 * G / 4e-5))


def test_unknown_preset_lists_presets():
    with pytest.raises(UnknownNameError, match="ardrone2.*crazyflie"):
        load_vehicle("phantom4")


@pytest.mark.parametrize(
    "old,new,match",
    [
        ("mass_kg: 0.5\n", "", "missing required parameter 'mass_kg'"),
        ("mass_kg: 0.5", "mass_kg: 0", r"mass_kg = 0 must be > 0"),
        ("mass_kg: 0.5", "mass_kg: -1", r"mass_kg = -1 must be > 0"),
        ("[3.0e-3, 3.0e-3, 5.0e-3]", "[3.0e-3, -3.0e-3, 5.0e-3]", r"inertia_kg_m2\[1\]"),
        ("[3.0e-3, 3.0e-3, 5.0e-3]", "[3.0e-3, 5.0e-3]", "expected \\[Ixx, Iyy, Izz\\]"),
        ("thrust_coeff: 1.0e-5", "thrust_coeff: abc", "thrust_coeff = 'abc' is not a number"),
        ("torque_coeff: 2.0e-7", "torque_coeff: 0", "torque_coeff = 0 must be > 0"),
        ("rotor_speed_max_rad_s: 600", "rotor_speed_max_rad_s: 150", "thrust-to-weight"),
    ],
)
def test_bad_vehicle_file(tmp_path, old, new, match):
    assert old in GOOD
    with pytest.raises(InputError, match=match):
        load_vehicle(write(tmp_path, GOOD.replace(old, new)))


def test_vehicle_file_missing_or_not_yaml(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_vehicle(str(tmp_path / "nope.yaml"))
    with pytest.raises(InputError, match="not valid YAML"):
        load_vehicle(write(tmp_path, "mass_kg: [1, 2\n"))
    with pytest.raises(UnknownNameError, match="gain"):
        load_vehicle(write(tmp_path, GOOD + "gains:\n  kp_magic: 3\n"))


@pytest.mark.parametrize("name", ["ardrone2", "crazyflie"])
def test_time_step_bound_matches_an_independent_discretisation(name):
    import scipy.linalg as sl

    p = load_vehicle(name)
    k, tau = max(p.gains.rate_kp_xy, p.gains.rate_kp_z), p.motor_time_constant_s

    def rho(dt):  # ZOH discretisation by the matrix exponential of [[A, B], [0, 0]]
        Ac = np.array([[0.0, 1.0], [0.0, -1.0 / tau]])
        Bc = np.array([[0.0], [1.0 / tau]])
        M = sl.expm(np.block([[Ac, Bc], [np.zeros((1, 3))]]) * dt)
        return np.abs(np.linalg.eigvals(M[:2, :2] - M[:2, 2:] @ np.array([[k, 0.0]]))).max()

    dtm = p.marginal_dt_s
    assert rho(0.98 * dtm) < 1.0 < rho(1.02 * dtm)
    assert p.max_stable_dt_s == pytest.approx(dtm / 3)
    assert p.max_stable_dt_s > 0.01  # the default control period is inside the bound


def test_import_stays_light():
    import subprocess
    import sys

    code = "import sys, utm_toolkit.sim; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
