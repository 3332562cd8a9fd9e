"""The batched closed loop against dynamics/quad.py and control/pid.py, step by step, and
flying traffic: one drone exactly as `utm simulate` flies it, many drones within their
allowance."""

from __future__ import annotations

import numpy as np
import pytest

from utm_toolkit.control.base import Setpoint
from utm_toolkit.control.pid import CascadedPID
from utm_toolkit.dynamics.quad import hover_state, load_vehicle, step_function
from utm_toolkit.sim import fly
from utm_toolkit.sim.reference import RouteReference
from utm_toolkit.traffic._fly_kernels import N_CTRL, pid_update, reference, rk4_period
from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.demand import Demand, FlightRequest
from utm_toolkit.traffic.fly import _flat_plans, fly_traffic, vehicle_arrays
from utm_toolkit.traffic.profile import Speeds, TimedPlan, legs_of

from .conftest import random_demand


@pytest.mark.parametrize("name", ["ardrone2", "crazyflie"])
def test_batched_model_step_equals_quad_step_function(name: str) -> None:
    v = load_vehicle(name)
    dt = 0.01
    mp, rxy, sg, cp, ainv, nsub = vehicle_arrays(v, dt)
    F = step_function(v, dt, "rk4", True)
    rng = np.random.default_rng(1)
    for _ in range(100):
        x = hover_state(v, rng.uniform(-5, 5, 3))
        x[2] = rng.uniform(-0.02, 3.0)  # in and out of ground contact
        x[3:6] = rng.normal(0, 2, 3)
        q = rng.normal(0, 1, 4)
        q[0] += 3
        x[6:10] = q / np.linalg.norm(q)
        x[10:13] = rng.normal(0, 1, 3)
        x[13:17] = rng.uniform(0.3, 1.0, 4) * v.rotor_speed_max_rad_s
        u = rng.uniform(0, 1.1, 4) * v.rotor_speed_max_rad_s  # clipping included
        w = rng.normal(0, 1, 3)
        ref = np.asarray(F(x, u, w)).ravel()
        got = rk4_period(x, u, w, mp, rxy, sg, dt, int(nsub))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def test_batched_pid_equals_cascaded_pid() -> None:
    v = load_vehicle("ardrone2")
    dt = 0.01
    mp, rxy, sg, cp, ainv, nsub = vehicle_arrays(v, dt)
    F = step_function(v, dt, "rk4", True)
    ctrl = CascadedPID(v, dt)
    st = np.zeros(N_CTRL)
    u = np.zeros(4)
    rng = np.random.default_rng(2)
    x = hover_state(v, (0, 0, 5))
    for k in range(400):  # a closed loop through saturation and a frozen integrator
        pr = np.array([8 * np.sin(0.02 * k), 3.0, 5 + 4 * np.cos(0.03 * k)])
        vr, ar = rng.normal(0, 2, 3), rng.normal(0, 2, 3)
        integ = k % 9 != 0
        ref = ctrl.update(k * dt, x, Setpoint(pr.copy(), vr.copy(), ar.copy(), 0.0),
                          on_ground=not integ)
        pid_update(x, pr, vr, ar, st, integ, cp, ainv, mp, dt, u)
        np.testing.assert_allclose(u, ref, rtol=1e-12, atol=1e-9)
        x = np.asarray(F(x, ref, np.zeros(3))).ravel()


def test_reference_kernel_equals_route_reference_and_holds() -> None:
    route = np.array([(0, 0, 0), (0, 0, 30), (60, 0, 30), (60, 80, 30), (60, 80, 0)], float)
    sp = Speeds.of_vehicle("ardrone2")
    legs = legs_of(route, sp)
    rr = RouteReference(route, sp.cruise_m_s, sp.climb_m_s, sp.descent_m_s, sp.accel_m_s2,
                        t0_s=0.0)
    starts = [5.0]
    for i, leg in enumerate(legs[:-1]):
        starts.append(starts[-1] + leg.duration + (4.0 if i == 1 else 0.0))
    plan = TimedPlan(tuple(legs), tuple(starts))
    lt0, lD, lv, la, lpo, lnp, pts, cum, dlo, dhi = _flat_plans([plan])
    p, vv, aa = np.zeros(3), np.zeros(3), np.zeros(3)
    ptr = 0
    for t in np.linspace(0.0, plan.arrival_s + 5, 3001):
        ptr = reference(t, lt0, lD, lv, la, lpo, lnp, pts, cum, 0, len(lt0), ptr, p, vv, aa)
        np.testing.assert_allclose(p, plan.position(np.array([t]))[0], atol=1e-9)
        if t < starts[1] + legs[1].duration - 1e-9:  # before the hold: RouteReference's timing
            P, Vr, Ar = rr.sample(np.array([t - 5.0]))
            np.testing.assert_allclose(p, P[0], atol=1e-9)
            np.testing.assert_allclose(vv, Vr[0], atol=1e-9)
            np.testing.assert_allclose(aa, Ar[0], atol=1e-9)


def test_one_drone_flies_as_utm_simulate(world) -> None:  # type: ignore[no-untyped-def]
    # departure 10.5 s: the spin-up starts at 10.0 s, a multiple of dt, so the global clock
    # and fly()'s own clock meet exactly
    d = Demand((FlightRequest("one", (-100.0, -100.0), (100.0, 0.0), 10.5),))
    res = plan_traffic(world, d, "none", intents=False)
    (f,) = res.accepted
    flown = fly_traffic(res, record_every_s=0.01)
    alone = fly(f.plan.waypoints(), "ardrone2")
    t, p = flown.tracks["one"]
    ts = t - 10.0
    P = np.column_stack([np.interp(ts, alone.t, alone.states[:, k]) for k in range(3)])
    assert np.abs(P - p).max() < 1e-6
    assert flown.landed_s[0] - 10.0 == pytest.approx(alone.flight_time_s, abs=0.011)
    assert flown.status == ("landed",)


def test_traffic_flies_within_its_allowance(world) -> None:  # type: ignore[no-untyped-def]
    res = plan_traffic(world, random_demand(6, 25, 120.0), "deconflict", intents=False)
    flown = fly_traffic(res)
    m = flown.metrics()
    assert m["flown_landed"] == len(res.accepted) == m["flown_flights"]
    eh, ev = res.tracking_allowance_m
    assert m["deviation_max_h_m"] < eh and m["deviation_max_v_m"] < ev
    assert 0 < m["deviation_rms_m"] < 0.5
    assert m["intent_conformance_min"] == 1.0
    assert m["flown_conflict_pairs_beyond_allowance"] == 0
    assert m["fly_drone_steps"] > 100 * 25
    for f in res.accepted:
        t, p = flown.tracks[f.request.flight_id]
        assert t[0] >= f.departure_s
        assert np.hypot(*(p[-1, :2] - np.asarray(f.request.goal))) < 0.3
