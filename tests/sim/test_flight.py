"""Closed-loop flights of routes: the paper's city, wind, integrators, CSV, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from utm_toolkit.dynamics.quad import hover_state, load_vehicle
from utm_toolkit.errors import InputError, SimulationError, UnknownNameError
from utm_toolkit.planners.base import PlanResult
from utm_toolkit.sim import (
    CSV_COLUMNS,
    RouteReference,
    distance_to_polyline,
    fly,
    read_trajectory_csv,
    simulate,
    write_trajectory_csv,
)

START, GOAL = (-97.5, 97.5, 0.0), (65.0, -75.0, 0.0)
#: A hand-made route over the paper's area at the 55 m level (take-off, three legs, landing).
HAND_ROUTE = np.array(
    [START, (-97.5, 97.5, 55.0), (-20.0, 60.0, 55.0), (40.0, -20.0, 55.0), (65.0, -75.0, 55.0),
     GOAL]
)
SHORT_ROUTE = np.array([(0, 0, 0), (0, 0, 2), (3, 2, 2), (5, -1, 2), (5, -1, 0)], dtype=float)


@pytest.fixture(scope="module")
def city():
    """(World of the paper's city2.world, astar3d route START -> GOAL with a 3 m margin)."""
    from importlib import resources

    from utm_toolkit.geometry.loaders.occupancy import load_grid
    from utm_toolkit.geometry.loaders.sdf import load_sdf
    from utm_toolkit.paper import paper_maps_dir
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.registry import make_planner

    world_file = resources.files("utm_toolkit").joinpath("data", "paper", "worlds", "city2.world")
    world = load_sdf(str(world_file))
    grid = load_grid(paper_maps_dir())
    route = make_planner("astar3d").plan(Problem(START, GOAL, grid=grid, margin_m=3.0))
    assert route.solved
    return world, route


@pytest.fixture(scope="module")
def city_flight(city):
    world, route = city
    return fly(route, "ardrone2", world=world)


@pytest.mark.slow  # ~3-11 s: plans the paper's city route and flies it for two minutes
def test_city_route_flown_and_landed_at_goal(city, city_flight):
    world, route = city
    f = city_flight
    assert f.status == "landed"
    assert f.landing_error_m < 0.05
    assert np.linalg.norm(f.states[-1, 0:2] - np.array(GOAL[0:2])) < 0.05
    assert f.max_cross_track_m < 0.3
    assert f.rms_cross_track_m < 0.1
    # clearance: independent bound from the triangle inequality on the certified geometry
    planned = world.route_clearance(route.path)
    assert planned >= 3.0 - 1e-6
    assert f.min_clearance_m is not None
    assert f.min_clearance_m >= planned - f.max_cross_track_m - 0.1
    assert f.min_clearance_m <= planned + 1e-6  # flying the route cannot beat its own minimum
    assert not f.margin_violated
    # a plausible flight: cruise speed respected, vertical legs at the climb/descent limits
    v = load_vehicle("ardrone2")
    assert f.max_speed_m_s < v.cruise_speed_m_s * 1.1
    assert f.max_tilt_deg < v.max_tilt_deg + 1.0
    length = route.length_m
    assert length / v.cruise_speed_m_s < f.flight_time_s < 4 * length / v.cruise_speed_m_s
    # energy: at least hover power times flight time (kM Omega_h^3 per rotor)
    p_hover = 4 * v.torque_coeff * v.hover_rotor_speed_rad_s**3
    assert p_hover * f.flight_time_s * 0.95 < f.energy_j < p_hover * f.flight_time_s * 1.5
    obj = f.to_json()
    json.dumps(obj, allow_nan=False)
    for key in ("status", "flight_time_s", "max_cross_track_m", "rms_cross_track_m",
                "landing_error_m", "min_clearance_m", "energy_j", "realtime_factor"):
        assert key in obj


@pytest.mark.slow  # ~5-6 s: three flights of the 2-minute hand route
def test_wind_degrades_tracking_but_still_lands():
    calm = fly(HAND_ROUTE, "ardrone2")
    windy = fly(HAND_ROUTE, "ardrone2", wind=(4.0, -2.0, 0.0), gust_m_s=1.0, seed=3)
    assert calm.status == windy.status == "landed"
    assert windy.rms_cross_track_m > 2 * calm.rms_cross_track_m
    assert windy.max_cross_track_m > calm.max_cross_track_m
    assert windy.max_cross_track_m < 1.5
    assert windy.landing_error_m < 0.5
    assert calm.landing_error_m < 0.05
    # seeded gusts are reproducible
    again = fly(HAND_ROUTE, "ardrone2", wind=(4.0, -2.0, 0.0), gust_m_s=1.0, seed=3)
    np.testing.assert_array_equal(again.states, windy.states)


def test_crazyflie_flies_a_short_route():
    f = fly(SHORT_ROUTE, "crazyflie")
    assert f.status == "landed"
    assert f.landing_error_m < 0.05
    assert f.max_cross_track_m < 0.25
    assert f.max_speed_m_s < load_vehicle("crazyflie").cruise_speed_m_s * 1.15


def test_rk4_and_cvodes_flights_agree():
    a = fly(SHORT_ROUTE, "crazyflie", integrator="rk4")
    b = fly(SHORT_ROUTE, "crazyflie", integrator="cvodes")
    n = min(len(a.t), len(b.t))
    assert abs(len(a.t) - len(b.t)) <= 2
    np.testing.assert_allclose(a.states[:n, 0:3], b.states[:n, 0:3], atol=1e-3)
    assert a.max_cross_track_m == pytest.approx(b.max_cross_track_m, abs=1e-3)


def test_aerial_route_gets_take_off_and_landing_columns():
    f = fly(np.array([(0, 0, 3), (4, 0, 3)], float), "ardrone2")
    np.testing.assert_allclose(f.route, [(0, 0, 0), (0, 0, 3), (4, 0, 3), (4, 0, 0)])
    assert f.status == "landed" and f.landing_error_m < 0.05
    assert f.states[:, 2].max() == pytest.approx(3.0, abs=0.1)


def test_flight_leaving_the_margin_is_reported_loudly(capsys):
    from utm_toolkit.geometry.world import World

    # a tower 1 m beside the route's middle: the route keeps 1 m, the margin asks for 2 m
    world = World.from_boxes([(4.0, 1.0, 0.0, 6.0, 3.0, 10.0)])
    route = PlanResult("hand", "solved", waypoints=((0, 0, 0), (0, 0, 2), (10, 0, 2), (10, 0, 0)),
                       margin_m=2.0)
    f = fly(route, "ardrone2", world=world)
    assert f.margin_violated
    assert f.min_clearance_m == pytest.approx(1.0, abs=0.1)
    err = capsys.readouterr().err
    assert "warning" in err and "margin" in err and len(err.strip().splitlines()) == 1
    assert f.to_json()["margin_violated"] is True
    ok = fly(route, "ardrone2", world=world, margin_m=0.5, warn=False)
    assert not ok.margin_violated


def test_trajectory_csv_round_trip(tmp_path):
    f = fly(SHORT_ROUTE, "crazyflie")
    path = write_trajectory_csv(f, tmp_path / "out" / "trajectory.csv")
    header = path.read_text().splitlines()[0]
    assert header == "t,x,y,z,vx,vy,vz,qw,qx,qy,qz,p,q,r,u1,u2,u3,u4"
    assert tuple(header.split(",")) == CSV_COLUMNS
    tr = read_trajectory_csv(path)
    np.testing.assert_allclose(tr.t, f.t, rtol=1e-8)
    np.testing.assert_allclose(tr.states, f.states[:, 0:13], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(tr.rotor_commands, f.rotor_commands, rtol=1e-7)
    np.testing.assert_allclose(tr.positions, f.states[:, 0:3], rtol=1e-7, atol=1e-9)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y\n0,1,2\n")
    with pytest.raises(InputError, match="header"):
        read_trajectory_csv(bad)
    with pytest.raises(InputError, match="missing.csv: does not exist"):
        read_trajectory_csv(tmp_path / "missing.csv")


def test_reference_stays_on_the_route_and_respects_limits():
    ref = RouteReference(HAND_ROUTE, 5.0, 2.0, 1.5, 2.0)
    t = np.arange(0, ref.duration_s + 1, 0.01)
    P, V, A = ref.sample(t)
    assert distance_to_polyline(P, HAND_ROUTE).max() < 1e-9
    assert np.linalg.norm(V[:, 0:2], axis=1).max() <= 5.0 + 1e-9
    assert V[:, 2].max() <= 2.0 + 1e-9 and V[:, 2].min() >= -1.5 - 1e-9
    np.testing.assert_allclose(P[-1], HAND_ROUTE[-1])
    # velocity is the derivative of position
    np.testing.assert_allclose(np.gradient(P, t, axis=0)[1:-1], V[1:-1], atol=0.03)
    # duration >= length / fastest allowed speed
    assert ref.duration_s > 55 / 2.0 + 55 / 1.5


# ----------------------------------------------------------------------------- bad input
def test_unknown_vehicle_lists_presets():
    with pytest.raises(UnknownNameError, match="ardrone2, crazyflie"):
        fly(SHORT_ROUTE, "mavic")


@pytest.mark.parametrize(
    "route,match",
    [
        (np.array([(0.0, 0.0, 0.0)]), "1 waypoint"),
        (np.zeros((0, 3)), "0 waypoint"),
        (np.array([(0, 0, 0), (1, np.nan, 2.0)]), "waypoint 1 .* NaN"),
        (np.array([(0, 0, 0), (1, 1, -2.0)]), "below the ground"),
        (np.array([1.0, 2.0, 3.0]), "expected \\(N, 3\\)"),
        (PlanResult("astar3d", "no_path"), "status 'no_path'"),
    ],
)
def test_bad_routes(route, match):
    with pytest.raises(InputError, match=match):
        fly(route, "ardrone2")


def test_cruise_speed_above_the_vehicle_limit_names_it():
    with pytest.raises(SimulationError, match="limit is 8 m/s"):
        fly(SHORT_ROUTE, "ardrone2", cruise_speed_m_s=20.0)
    with pytest.raises(SimulationError, match="limit is 2.3 m/s"):
        fly(SHORT_ROUTE, "crazyflie", cruise_speed_m_s=3.0)
    with pytest.raises(InputError, match=">= 0.1"):
        fly(SHORT_ROUTE, "ardrone2", cruise_speed_m_s=-1.0)


def test_time_step_too_large_names_the_bound():
    bound = load_vehicle("ardrone2").max_stable_dt_s
    with pytest.raises(SimulationError, match=f"bound is {bound:.4f} s"):
        fly(SHORT_ROUTE, "ardrone2", dt_s=0.2)
    for bad in (0.0, -0.01, float("nan")):
        with pytest.raises(InputError, match="dt_s"):
            fly(SHORT_ROUTE, "ardrone2", dt_s=bad)
    # at the bound itself the flight is still sound
    f = fly(SHORT_ROUTE, "ardrone2", dt_s=bound * 0.999)
    assert f.status == "landed" and f.max_cross_track_m < 0.5


def test_bad_wind_integrator_and_gust():
    with pytest.raises(InputError, match="wind"):
        fly(SHORT_ROUTE, "ardrone2", wind="3,x,0")
    with pytest.raises(InputError, match="wind"):
        fly(SHORT_ROUTE, "ardrone2", wind=(1.0, 2.0))
    with pytest.raises(SimulationError, match="beyond what ardrone2 can hold"):
        fly(SHORT_ROUTE, "ardrone2", wind=(12.0, 0.0, 0.0))
    with pytest.raises(UnknownNameError, match="cvodes, rk4"):
        fly(SHORT_ROUTE, "ardrone2", integrator="euler")
    with pytest.raises(InputError, match="gust"):
        fly(SHORT_ROUTE, "ardrone2", gust_m_s=-1.0)


def test_divergence_is_detected_and_stopped_never_nan():
    v = load_vehicle("ardrone2")
    P = np.tile([0.0, 0.0, 10.0], (300, 1))
    x0 = hover_state(v, (0, 0, 10))
    x0[10:13] = [250.0, 0.0, 0.0]  # a spin no rotor can correct in one step
    with pytest.raises(SimulationError, match="diverged at t = 0.01 s: body rate"):
        simulate(v, P, x0=x0, ground=False)
    x0 = hover_state(v, (0, 0, 10))
    x0[3] = math.nan
    with pytest.raises(InputError, match="finite"):
        simulate(v, P, x0=x0)
    x0 = hover_state(v, (0, 0, 10))
    x0[3:6] = [300.0, 0.0, 0.0]  # runaway speed
    with pytest.raises(SimulationError, match="diverged at t = 0.01 s: speed"):
        simulate(v, P, x0=x0, ground=False)
