"""4D trajectories from routes: the follower's legs and timing (what `utm simulate` flies),
rows on the profile, chords within the linearisation bound, waits."""

from __future__ import annotations

import numpy as np
import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.sim.reference import RouteReference
from utm_toolkit.traffic.profile import Speeds, TimedPlan, legs_of

# take-off, a gentle bend (< 10 deg: one leg), a corner, a short hop, landing
ROUTE = np.array([(0, 0, 0), (0, 0, 55), (200, 0, 55), (400, 20, 55), (400, 300, 55),
                  (410, 305, 55), (410, 305, 0)], dtype=float)
SPEEDS = Speeds.of_vehicle("ardrone2")


def _reference() -> RouteReference:
    return RouteReference(ROUTE, SPEEDS.cruise_m_s, SPEEDS.climb_m_s, SPEEDS.descent_m_s,
                          SPEEDS.accel_m_s2, t0_s=0.0)


def test_legs_are_the_followers() -> None:
    ref = _reference()
    legs = legs_of(ROUTE, SPEEDS)
    assert len(legs) == len(ref.legs) == 5  # the < 10 deg bend does not split a leg
    for leg, rl in zip(legs, ref.legs, strict=True):
        assert leg.duration == rl.duration and leg.v == rl.v
        np.testing.assert_array_equal(leg.points, rl.points)
    assert len(legs[1].points) == 3  # the bend is inside the leg


def test_rows_sit_on_the_reference_and_chords_stay_close() -> None:
    ref = _reference()
    legs = legs_of(ROUTE, SPEEDS)
    dep = 123.25
    starts = np.concatenate([[0.0], np.cumsum([leg.duration for leg in legs[:-1]])]) + dep
    plan = TimedPlan(tuple(legs), tuple(starts.tolist()))
    assert plan.arrival_s - plan.departure_s == pytest.approx(ref.duration_s, abs=1e-9)
    for lin in (0.25, 0.05):
        t, p = plan.rows(lin)
        P, _, _ = ref.sample(t - dep)
        np.testing.assert_allclose(p, P, atol=1e-9)
        # between rows the drone moves in a straight line: within `lin` of the reference
        ts = np.linspace(t[0], t[-1], 20001)
        chord = np.column_stack([np.interp(ts, t, p[:, k]) for k in range(3)])
        Q, _, _ = ref.sample(ts - dep)
        err = np.linalg.norm(chord - Q, axis=1).max()
        assert err <= lin + 1e-9
        assert err > 0.3 * lin  # the bound is used, not wasted on needless rows
    # the bend inside a leg is a row
    t, p = plan.rows()
    assert np.any(np.all(np.isclose(p, [200, 0, 55]), axis=1))
    assert plan.length_m == pytest.approx(np.linalg.norm(np.diff(ROUTE, axis=0), axis=1).sum())


def test_waits_are_rest_between_legs() -> None:
    legs = legs_of(ROUTE, SPEEDS)
    starts = [10.0]
    for i, leg in enumerate(legs[:-1]):
        starts.append(starts[-1] + leg.duration + (7.5 if i == 1 else 0.0))
    plan = TimedPlan(tuple(legs), tuple(starts))
    assert plan.hover_s == pytest.approx(7.5)
    end1 = starts[1] + legs[1].duration
    t = np.linspace(end1, end1 + 7.5, 11)
    np.testing.assert_allclose(plan.position(t), np.repeat(legs[1].points[-1:], 11, 0))
    tr, pr = plan.rows()
    k = np.flatnonzero(np.isclose(tr, end1))[0]
    assert tr[k + 1] == pytest.approx(end1 + 7.5)
    np.testing.assert_allclose(pr[k], pr[k + 1])  # a hover piece
    with pytest.raises(InputError, match="starts before"):
        TimedPlan(tuple(legs[:2]), (0.0, 1.0))
