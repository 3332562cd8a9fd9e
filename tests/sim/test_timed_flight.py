"""Flying a timed route: stops (a waypoint given twice) hold the reference at rest there for
the time between their two times; the flight's clock is the route's."""

from __future__ import annotations

import numpy as np
import pytest

from utm_toolkit.planners.base import PlanResult
from utm_toolkit.sim import fly
from utm_toolkit.sim.flight import route_holds
from utm_toolkit.sim.reference import RouteReference


def test_reference_holds_at_a_stop_on_a_straight_run() -> None:
    pts = np.array([[0.0, 0, 0], [0, 0, 10], [10, 0, 10], [20, 0, 10], [20, 0, 0]])
    plain = RouteReference(pts, 5.0, 2.0, 1.5, 2.0, t0_s=0.0)
    held = RouteReference(pts, 5.0, 2.0, 1.5, 2.0, t0_s=0.0, holds={2: 7.0})
    # the straight run 0,10 -> 20,10 is one leg; the stop splits it in two, rest to rest
    assert len(plain.legs) == 3 and len(held.legs) == 4
    split = held.legs[1].duration + held.legs[2].duration
    assert split > plain.legs[1].duration
    assert held.duration_s == pytest.approx(plain.duration_s - plain.legs[1].duration + split
                                            + 7.0)
    t_arrive = held.legs[1].t0 + held.legs[1].duration
    assert held.legs[2].t0 == pytest.approx(t_arrive + 7.0)
    P, V, _ = held.sample(np.linspace(t_arrive, t_arrive + 7.0, 8)[:-1])
    assert np.allclose(P, [10, 0, 10]) and np.allclose(V, 0.0)


def test_holds_of_a_timed_route_and_a_flight_that_keeps_them() -> None:
    wps = ((0.0, 0, 0), (0, 0, 5), (0, 0, 5), (6, 0, 5), (6, 0, 0))
    route = PlanResult("test", "solved", wps, times_s=(100.0, 106.0, 110.0, 115.0, 120.0))
    assert route_holds(route) == {1: 4.0}
    assert route_holds(PlanResult("test", "solved", wps)) == {}
    flight = fly(route, "ardrone2", dt_s=0.01)
    assert flight.landed and flight.start_s == pytest.approx(99.5)
    assert flight.to_json()["start_s"] == pytest.approx(99.5)
    ref = RouteReference(np.array(wps), 5.0, 2.0, 1.5, 2.0, holds={1: 4.0})
    t_top = ref.legs[0].t0 + ref.legs[0].duration
    during = (flight.t > t_top + 1.0) & (flight.t < t_top + 4.0)
    # hovering at the top of the climb for the hold, not moving on
    pos = flight.states[during, 0:3]
    assert np.abs(pos[:, 0]).max() < 0.05 and np.abs(pos[:, 2] - 5.0).max() < 0.2
    untimed = fly(PlanResult("test", "solved", wps), "ardrone2", dt_s=0.01)
    assert untimed.start_s is None and "start_s" not in untimed.to_json()
    assert flight.flight_time_s > untimed.flight_time_s + 3.0
