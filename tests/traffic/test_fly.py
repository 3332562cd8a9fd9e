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
    """One drone flown in the batch is the drone utm simulate flies, and its recorded rows
    are a polyline within 5 cm of every simulated state (flown.csv's promise)."""
    # departure 10.5 s: the spin-up starts at 10.0 s, a multiple of dt, so the global clock
    # and fly()'s own clock meet exactly
    d = Demand((FlightRequest("one", (-100.0, -100.0), (100.0, 0.0), 10.5),))
    res = plan_traffic(world, d, "none", intents=False)
    (f,) = res.accepted
    flown = fly_traffic(res)
    alone = fly(f.plan.waypoints(), "ardrone2")
    t, p = flown.tracks["one"]
    # the rows are states of the same flight
    ts = t - 10.0
    P = np.column_stack([np.interp(ts, alone.t, alone.states[:, k]) for k in range(3)])
    assert np.abs(P - p).max() < 1e-6
    # every simulated airborne state is within 5 cm of the rows' polyline at its instant
    air = (alone.t + 10.0 >= t[0]) & (alone.t + 10.0 <= t[-1])
    Q = np.column_stack([np.interp(alone.t[air] + 10.0, t, p[:, k]) for k in range(3)])
    assert np.linalg.norm(Q - alone.states[air, 0:3], axis=1).max() <= 0.05
    assert len(t) < 0.2 * air.sum()  # far fewer rows than control steps
    assert flown.landed_s[0] - 10.0 == pytest.approx(alone.flight_time_s, abs=0.011)
    assert flown.status == ("landed",)


def test_gusts_and_noise_are_seeded_inputs(world) -> None:  # type: ignore[no-untyped-def]
    d = Demand((FlightRequest("one", (-100.0, -100.0), (100.0, 0.0), 10.5),))
    res = plan_traffic(world, d, "none", intents=False)
    calm = fly_traffic(res)
    a = fly_traffic(res, wind=(3.0, 0.0, 0.0), gust_m_s=1.0, sensor_noise=(0.05, 0.05),
                    seed=4)
    b = fly_traffic(res, wind=(3.0, 0.0, 0.0), gust_m_s=1.0, sensor_noise=(0.05, 0.05),
                    seed=4)
    c = fly_traffic(res, wind=(3.0, 0.0, 0.0), gust_m_s=1.0, sensor_noise=(0.05, 0.05),
                    seed=5)
    ta, pa = a.tracks["one"]
    tb, pb = b.tracks["one"]
    assert np.array_equal(ta, tb) and np.array_equal(pa, pb)  # the same seed, the same flight
    assert not np.array_equal(pa, c.tracks["one"][1][: len(pa)])
    assert a.max_dev_h_m[0] > calm.max_dev_h_m[0]
    assert a.metrics()["fly_gust_m_s"] == 1.0 and a.metrics()["fly_sensor_noise"] == [0.05,
                                                                                       0.05]


def test_traffic_flown_in_wind_keeps_what_its_robust_plan_promised(world) -> None:  # type: ignore[no-untyped-def]
    """Planned with a measured envelope in 4 m/s wind and flown in it (gusts and noise):
    no loss of separation, the margin kept, every flight landed and conforming (F3548)."""
    from utm_toolkit.sim.envelope import measure_envelope

    env = measure_envelope("ardrone2", 4.0, runs=3, landings=6, seed=2)
    res = plan_traffic(world, random_demand(6, 25, 120.0), "deconflict", margin_m=2.0,
                       envelope=env)
    assert res.metrics["margin_m"] == pytest.approx(2.0 + np.hypot(env.horizontal_m,
                                                                   env.vertical_m))
    assert res.tracking_allowance_m == (env.horizontal_m, env.vertical_m)
    flown = fly_traffic(res, wind=(4.0, 0.0, 0.0), gust_m_s=env.gust_m_s,
                        sensor_noise=(env.noise_m, env.noise_m_s), seed=1)
    m = flown.metrics()
    assert m["flown_landed"] == len(res.accepted) == m["flown_flights"] > 10
    assert m["flown_conflict_pairs"] == 0 and m["flown_los_events"] == 0
    assert m["flown_margin_kept"] and m["flown_min_clearance_m"] >= 2.0
    assert m["flights_nonconforming"] == 0 and m["conformance_min"] >= 0.95
    # the flown separation independently: sampled closest approach of the flown rows
    from utm_toolkit.traffic.separation import detect_conflicts

    assert detect_conflicts(type(res.trajectories()).from_rows(flown.tracks), 30.0,
                            10.0).conflict_pairs == 0
    for f in res.accepted:
        t, p = flown.tracks[f.request.flight_id]
        assert t[0] >= f.departure_s
        assert np.hypot(*(p[-1, :2] - np.asarray(f.request.goal))) < 0.3


def test_conformance_counts_excursions_outside_the_intent(world) -> None:  # type: ignore[no-untyped-def]
    """A flight flown in a wind its plan did not allow for strays from its intent: the
    excursions are counted against the F3548 thresholds and the flight is non-conforming;
    the share inside is the share of samples inside its volumes."""
    import shapely

    d = Demand((FlightRequest("one", (-100.0, -100.0), (100.0, 100.0), 0.0),))
    res = plan_traffic(world, d, "none", (2.0, 1.0))  # buffers of 1 m and 0.5 m only
    flown = fly_traffic(res, wind=(-3.5, -3.5, 0.0), gust_m_s=1.0, seed=3)  # a headwind
    t, p = flown.tracks["one"]
    # the flown trajectory sampled every 0.1 s, each sample against the volumes, brute force
    ts = np.linspace(t[0], t[-1], int(np.ceil((t[-1] - t[0]) / 0.1)) + 1)
    ps = np.column_stack([np.interp(ts, t, p[:, k]) for k in range(3)])
    vols = res.intents().flights["one"]
    inside = [any(v.time_start - 1e-9 <= tt <= v.time_end + 1e-9
                  and v.altitude_lower - 0.01 <= pp[2] <= v.altitude_upper + 0.01
                  and v.shape().buffer(0.01).covers(shapely.Point(pp[0], pp[1]))
                  for v in vols) for tt, pp in zip(ts, ps, strict=True)]
    share = float(np.mean(inside))
    assert flown.conformance[0] == pytest.approx(share, abs=1e-9) and share < 0.95
    assert flown.excursions[0] >= 1 and flown.longest_excursion_s[0] > 0.5
    assert not flown.conforming()[0]
    assert flown.metrics()["flights_nonconforming"] == 1
    assert flown.excursion_spans["one"]
