"""Time-aware single routes (planners/timed.py) on a small world: waiting against detouring,
static zones, level changes, authorisations; each route checked by an exact 4D computation
written here (slab intersection of the flown legs with the box, timed on the speed profile),
independent of the constraint module's geometry."""

from __future__ import annotations

import functools
import json
import math
from typing import Any

import numpy as np
import pytest

from utm_toolkit.geometry.constraints import ConstraintSet, parse_constraints
from utm_toolkit.geometry.world import World
from utm_toolkit.planners.base import PlanResult, Problem
from utm_toolkit.planners.timed import BUFFER_M, plan_timed
from utm_toolkit.traffic.profile import Speeds, legs_of

TIMING = functools.partial(legs_of, speeds=Speeds.of_vehicle("ardrone2"))
MARGIN = 2.0
START, GOAL = (-80.0, 0.0, 0.0), (80.0, 0.0, 0.0)


def world(levels: tuple[float, ...] = (30.0, 60.0)) -> World:
    return World([], (-100, -100, 0, 100, 100, 120), levels, "empty")


def box_constraints(box: tuple[float, float, float, float, float, float],
                    times: tuple[float | None, float | None] = (None, None),
                    restriction: str = "prohibited", w: World | None = None) -> ConstraintSet:
    x0, y0, z0, x1, y1, z1 = box
    vol: dict[str, Any] = {"outline_polygon": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
                           "altitude_lower": z0, "altitude_upper": z1}
    if times[0] is not None:
        vol["time_start"] = times[0]
    if times[1] is not None:
        vol["time_end"] = times[1]
    doc = {"format": "utm-constraints/1", "constraints": [
        {"id": "wall", "restriction": restriction, "volumes": [vol]}]}
    return parse_constraints(doc, "test").place(w or world())


def flown_legs(r: PlanResult) -> list[tuple[Any, float]]:
    """The legs the follower flies for a timed route (runs split at repeated waypoints,
    each timed by the profile) with their start times, checked against ``times_s``."""
    wp, ts = r.path, np.asarray(r.times_s)
    runs, cur = [], [0]
    for i in range(1, len(wp)):
        if np.linalg.norm(wp[i] - wp[i - 1]) <= 1e-9:
            runs.append(cur)
            cur = [i]
        else:
            cur.append(i)
    runs.append(cur)
    out = []
    for run in runs:
        t = ts[run[0]]
        k = 0
        for leg in TIMING(wp[run]):
            n = len(leg.cum)
            for j in range(n):  # every waypoint at the time the profile passes it
                assert ts[run[k + j]] == pytest.approx(t + leg.time_of_arc(leg.cum[j]), abs=1e-6)
            out.append((leg, t))
            t += leg.duration
            k += n - 1
    return out


def box_times(r: PlanResult, box: tuple[float, ...]) -> list[tuple[float, float]]:
    """Exact times the flown route is inside the closed box (hovers included)."""
    lo, hi = np.asarray(box[:3]), np.asarray(box[3:])
    out = []
    legs = flown_legs(r)
    for j, (leg, t0) in enumerate(legs):
        for k in range(len(leg.cum) - 1):
            p, q = leg.points[k], leg.points[k + 1]
            d = q - p
            u0, u1 = 0.0, 1.0
            for ax in range(3):
                if abs(d[ax]) < 1e-12:
                    if not lo[ax] <= p[ax] <= hi[ax]:
                        u0, u1 = 1.0, 0.0
                else:
                    a, b = sorted(((lo[ax] - p[ax]) / d[ax], (hi[ax] - p[ax]) / d[ax]))
                    u0, u1 = max(u0, a), min(u1, b)
            if u0 <= u1:
                s0 = leg.cum[k] + u0 * (leg.cum[k + 1] - leg.cum[k])
                s1 = leg.cum[k] + u1 * (leg.cum[k + 1] - leg.cum[k])
                out.append((t0 + leg.time_of_arc(s0), t0 + leg.time_of_arc(s1)))
        if j + 1 < len(legs):  # resting at the leg's end until the next leg
            end = leg.points[-1]
            t_end, t_next = t0 + leg.duration, legs[j + 1][1]
            if t_next > t_end and np.all(end >= lo) and np.all(end <= hi):
                out.append((t_end, t_next))
    return out


def assert_never_inside_while_active(r: PlanResult, box: tuple[float, ...],
                                     t_on: float, t_off: float) -> None:
    for a, b in box_times(r, box):
        assert not (a < t_off and b >= t_on), (a, b, t_on, t_off)


WALL = (-10.0, -60.0, 0.0, 10.0, 60.0, 120.0)


def candidates(r: PlanResult) -> dict[str, dict[str, Any]]:
    return {c["mode"]: c for c in r.info["constraints"]["candidates"]}


def test_short_activity_waits_on_the_ground() -> None:
    w = world()
    cs = box_constraints(WALL, (10.0, 40.0), w=w)
    r = plan_timed(Problem(START, GOAL, world=w, margin_m=MARGIN), cs, 0.0, TIMING)
    assert r.solved and r.info["constraints"]["mode"] == "wait"
    cand = candidates(r)
    arrival = r.info["timing"]["arrival_s"]
    assert arrival == cand["wait"]["arrival_s"] < cand["detour"]["arrival_s"]
    assert r.info["timing"]["ground_wait_s"] > 0 and r.info["timing"]["hover_s"] == 0
    assert r.times_s is not None and r.times_s[0] == r.info["timing"]["takeoff_s"]
    assert r.times_s[-1] == pytest.approx(arrival)
    # the straight route, entering the wall's airspace only after it closes (+ the buffer)
    assert r.length_m == pytest.approx(220.0)
    inside = box_times(r, WALL)
    assert inside and min(a for a, _ in inside) >= 40.0
    assert_never_inside_while_active(r, WALL, 10.0, 40.0)
    assert r.info["constraints"]["intrusions"] == 0
    assert r.certification is not None and r.certification.passed


def test_long_activity_detours() -> None:
    w = world()
    cs = box_constraints(WALL, (10.0, 300.0), w=w)
    r = plan_timed(Problem(START, GOAL, world=w, margin_m=MARGIN), cs, 0.0, TIMING)
    assert r.solved and r.info["constraints"]["mode"] == "detour"
    cand = candidates(r)
    assert r.info["timing"]["arrival_s"] == cand["detour"]["arrival_s"] \
        < cand["wait"]["arrival_s"]
    assert r.info["timing"]["ground_wait_s"] == 0 and r.length_m > 220.0 + 10
    assert box_times(r, WALL) == []
    # it keeps the margin and the buffer from the wall (which spans every altitude)
    from shapely.geometry import LineString, box

    assert LineString(r.path[:, :2]).distance(box(-10, -60, 10, 60)) >= \
        MARGIN + BUFFER_M - 1e-6


def test_a_hover_waits_past_a_zone_that_closes_behind() -> None:
    w = world()
    # a zone at the start's side closes from 30 s on (all day): the ground wait cannot help;
    # the wall further on is open until 45 s: wait for it in the air
    doc = {"format": "utm-constraints/1", "constraints": [
        {"id": "behind", "restriction": "prohibited", "volumes": [
            {"outline_polygon": [[-66, -100], [-56, -100], [-56, 100], [-66, 100]],
             "altitude_upper": 120, "time_start": 30}]},
        {"id": "ahead", "restriction": "prohibited", "volumes": [
            {"outline_polygon": [[20, -100], [30, -100], [30, 100], [20, 100]],
             "altitude_upper": 120, "time_start": 0, "time_end": 45}]}]}
    cs = parse_constraints(doc, "t").place(w)
    r = plan_timed(Problem(START, GOAL, world=w, margin_m=MARGIN), cs, 0.0, TIMING)
    assert r.solved and r.info["constraints"]["mode"] == "hover", r.message
    assert r.info["timing"]["hover_s"] > 0 and r.info["timing"]["ground_wait_s"] == 0
    assert_never_inside_while_active(r, (-66, -100, 0, -56, 100, 120), 30.0, 86400.0)
    assert_never_inside_while_active(r, (20, -100, 0, 30, 100, 120), 0.0, 45.0)
    # the hover is a waypoint given twice, before the wall
    wp = r.path
    twice = [i for i in range(len(wp) - 1) if np.allclose(wp[i], wp[i + 1])]
    assert len(twice) == 1 and wp[twice[0]][0] < 20 - MARGIN - BUFFER_M
    assert r.times_s[twice[0] + 1] - r.times_s[twice[0]] == pytest.approx(  # type: ignore[index]
        r.info["timing"]["hover_s"])


def test_a_static_zone_across_the_direct_route_is_flown_around() -> None:
    w = world()
    doc = {"format": "utm-constraints/1", "constraints": [
        {"id": "zone", "restriction": "prohibited", "volumes": [
            {"outline_circle": {"center": [0, 0], "radius": 20}, "altitude_upper": 200,
             "time_end": 86400}]}]}
    cs = parse_constraints(doc, "t").place(w)
    r = plan_timed(Problem(START, GOAL, world=w, margin_m=MARGIN), cs, 0.0, TIMING)
    assert r.solved and r.info["constraints"]["avoided"] == ["zone"]
    assert r.info["constraints"]["mode"] == "direct"
    p = r.path
    a, b = p[:-1, :2], p[1:, :2]
    d = b - a
    t = np.clip(-(a * d).sum(1) / np.maximum((d * d).sum(1), 1e-12), 0, 1)
    closest = np.linalg.norm(a + t[:, None] * d, axis=1)
    assert closest.min() >= 20 + MARGIN + BUFFER_M - 1e-6
    assert r.length_m > 220.0


def test_a_low_static_zone_is_flown_over() -> None:
    w = world()
    low = (-10.0, -100.0, 0.0, 10.0, 100.0, 40.0)  # across the world, up to 40 m
    cs = box_constraints(low, (None, 86400.0), w=w)
    r = plan_timed(Problem(START, GOAL, world=w, margin_m=MARGIN), cs, 0.0, TIMING)
    assert r.solved and box_times(r, low) == []
    d = MARGIN + BUFFER_M - 1e-6
    assert box_times(r, (-10.0 - d, -100.0, 0.0, 10.0 + d, 100.0, 40.0 + d)) == []
    assert r.path[:, 2].max() == pytest.approx(60.0)  # over it, on the upper level


def test_authorised_zones_are_entered() -> None:
    w = world()
    cs = box_constraints(WALL, (None, 86400.0), restriction="authorisation", w=w)
    p = Problem(START, GOAL, world=w, margin_m=MARGIN)
    around = plan_timed(p, cs, 0.0, TIMING)
    assert around.solved and around.length_m > 230 and box_times(around, WALL) == []
    through = plan_timed(p, cs, 0.0, TIMING, authorised=["wall"])
    assert through.solved and through.length_m == pytest.approx(220.0)
    assert through.info["constraints"]["considered"] == []
    assert through.info["constraints"]["entered_advisory"] == ["wall"]


def test_unknown_constraints_do_not_count_and_untimed_routes_are_unchanged() -> None:
    w = world()
    doc = {"format": "utm-constraints/1", "constraints": [
        {"id": "late", "restriction": "prohibited", "published_s": 500,
         "volumes": [{"outline_polygon": [[-10, -60], [10, -60], [10, 60], [-10, 60]],
                      "altitude_upper": 120}]}]}
    cs = parse_constraints(doc, "t").place(w)
    p = Problem(START, GOAL, world=w, margin_m=MARGIN)
    early = plan_timed(p, cs, 0.0, TIMING, known_at=100.0)
    assert early.solved and early.length_m == pytest.approx(220.0)
    from utm_toolkit.planners.run import plan

    plain = plan(p, "astar3d")
    timed = plan_timed(p, None, 100.0, TIMING)
    assert plain.times_s is None and "times_s" not in plain.to_json()
    assert timed.times_s is not None and timed.times_s[0] == 100.0
    assert [list(x) for x in timed.waypoints] == [list(x) for x in plain.waypoints]


def test_no_route_within_the_wait_names_the_candidates() -> None:
    w = world()
    full = (-10.0, -100.0, 0.0, 10.0, 100.0, 120.0)
    cs = box_constraints(full, (5.0, 5000.0), w=w)
    r = plan_timed(Problem(START, GOAL, world=w, margin_m=MARGIN), cs, 0.0, TIMING,
                   max_wait_s=600.0)
    assert r.status == "no_path"
    assert "wait: no departure within 600 s" in r.message and "detour:" in r.message


def test_timed_result_json_round_trip() -> None:
    w = world()
    cs = box_constraints(WALL, (10.0, 40.0), w=w)
    r = plan_timed(Problem(START, GOAL, world=w, margin_m=MARGIN), cs, 0.0, TIMING)
    obj = json.loads(json.dumps(r.to_json()))
    assert list(obj)[:6] == ["planner", "status", "length_m", "time_ms", "expansions",
                             "waypoints"] and list(obj)[6] == "times_s"
    back = PlanResult.from_json(obj)
    assert back.times_s == r.times_s and back.waypoints == r.waypoints
    bad = dict(obj, times_s=obj["times_s"][::-1])
    with pytest.raises(Exception, match="non-decreasing"):
        PlanResult.from_json(bad)
    assert math.isfinite(obj["info"]["timing"]["arrival_s"])
