"""The planner contract's termination conditions and endpoint statuses (OMPL's
PlannerTerminationCondition and INVALID_START / INVALID_GOAL), for grid and OMPL planners."""

from __future__ import annotations

import threading
import time

import pytest

from utm_toolkit.geometry.world import World
from utm_toolkit.planners.base import Problem, Status, Termination
from utm_toolkit.planners.registry import make_planner
from utm_toolkit.planners.run import plan


def _world() -> World:
    return World.from_boxes([(40, 10, 0, 60, 90, 80)], bounds=(0, 0, 0, 100, 100, 120),
                            levels=(55.0, 65.0))


def test_termination_combines_deadline_work_and_stop() -> None:
    t = Termination.timed(60.0, max_work=10)
    assert not t() and t.time_left() > 59
    assert not t.count(9) and t.count(1) and t.why == "work budget"
    ev = threading.Event()
    t = Termination(stop=ev)
    assert not t() and t.time_left() == float("inf")
    ev.set()
    assert t() and t.why == "stop"
    t = Termination(time.perf_counter() - 1.0)
    assert t() and t.why == "time budget" and t.time_left() == 0.0


@pytest.mark.parametrize("name", ["astar3d", "astar2d", "rrtconnect"])
def test_a_set_stop_event_ends_the_query_as_a_timeout(name: str) -> None:
    pytest.importorskip("ompl") if name == "rrtconnect" else None
    p = Problem((10, 50, 0), (90, 50, 0), world=_world(), margin_m=2.0, time_budget_s=60)
    ev = threading.Event()
    ev.set()
    r = plan(p, name, termination=Termination.timed(60.0, stop=ev))
    assert r.status == Status.TIMEOUT and not r.waypoints
    assert "stop" in r.message
    ok = plan(p, name, termination=Termination.timed(60.0))  # the same query, not stopped
    assert ok.solved and ok.min_clearance_m is not None and ok.min_clearance_m >= 2.0 - 1e-9


def test_ompl_honours_the_terminations_work_budget() -> None:
    pytest.importorskip("ompl")
    p = Problem((10, 50, 0), (90, 50, 0), world=_world(), margin_m=2.0, time_budget_s=60,
                airspace="band:20,110")
    term = Termination.timed(60.0, max_work=50)
    r = plan(p, make_planner("rrtstar", max_checks=0, resolution_m=0.5), termination=term)
    assert r.info["stopped_by"] == "work budget"
    # OMPL polls the condition between iterations (RRT* checks its neighbours in one)
    assert 50 <= r.info["validity_checks"] < 500
    assert term.work == r.info["validity_checks"]


@pytest.mark.parametrize("name", ["astar3d", "astar2d", "rrtconnect", "dijkstragrid"])
def test_endpoints_that_cannot_be_planned_are_statuses_not_exceptions(name: str) -> None:
    if name == "rrtconnect":
        pytest.importorskip("ompl")
    if name == "dijkstragrid":
        from utm_toolkit.planners._template import DijkstraGrid

        planner = DijkstraGrid()
    else:
        planner = make_planner(name)
    w = _world()
    inside = plan(Problem((50, 50, 0), (90, 50, 0), world=w, margin_m=2.0), planner)
    assert inside.status == Status.INVALID_START and not inside.waypoints
    assert inside.message.startswith("start (50, 50, 0)")
    near = plan(Problem((10, 50, 0), (61, 50, 0), world=w, margin_m=2.0), planner)
    assert near.status == Status.INVALID_GOAL and "goal (61, 50, 0)" in near.message
    assert "\n" not in near.message
