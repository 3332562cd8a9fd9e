"""Traffic during a changing day (`utm traffic --constraints`): constraints published while
drones fly, every affected flight handled with its event, no intrusion into an active volume
by the exact 4D check, the separation kept, and the day without constraints unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from utm_toolkit.cli import main
from utm_toolkit.geometry.constraints import TimedPieces, intrusions, parse_constraints
from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.dynamic import ACTIONS, braked, busy_constraints, effective
from utm_toolkit.traffic.profile import Speeds, single_leg

from .brute import brute_conflicts
from .conftest import random_demand, trajectories_of

H, V = 30.0, 10.0


def _doc(*constraints: dict) -> dict:
    return {"format": "utm-constraints/1", "constraints": list(constraints)}


def _circle(cid: str, centre: tuple[float, float], r: float, published: float, start: float,
            end: float, upper: float = 200.0) -> dict:
    return {"id": cid, "restriction": "prohibited", "published_s": published,
            "volumes": [{"outline_circle": {"center": list(centre), "radius": r},
                         "altitude_lower": 0.0, "altitude_upper": upper,
                         "time_start": start, "time_end": end}]}


def _square(cid: str, centre: tuple[float, float], r: float, published: float, start: float,
            end: float, lower: float = 0.0, upper: float = 200.0) -> dict:
    x, y = centre
    return {"id": cid, "restriction": "prohibited", "published_s": published,
            "volumes": [{"outline_polygon": [[x - r, y - r], [x + r, y - r], [x + r, y + r],
                                             [x - r, y + r]],
                         "altitude_lower": lower, "altitude_upper": upper,
                         "time_start": start, "time_end": end}]}


#: A day on the test town: one known before the day, three published while drones fly
#: (over the central crossing, a street and a corner pad, the last only below 45 m).
DAY = _doc(_square("before", (-100.0, 50.0), 12.0, 0.0, 0.0, 400.0),
           _circle("centre", (0.0, 0.0), 20.0, 40.0, 70.0, 300.0),
           _square("street", (50.0, -100.0), 15.0, 90.0, 120.0, 500.0),
           _square("corner", (100.0, 100.0), 12.0, 150.0, 170.0, 420.0, upper=45.0))


@pytest.fixture(scope="module")
def demand():  # type: ignore[no-untyped-def]
    return random_demand(11, 60, 240.0)


@pytest.fixture(scope="module")
def plain(world, demand):  # type: ignore[no-untyped-def]
    return plan_traffic(world, demand, separation=(H, V), max_delay_s=900.0)


@pytest.fixture(scope="module")
def day_set(world):  # type: ignore[no-untyped-def]
    return parse_constraints(DAY, "day.json").place(world)


@pytest.fixture(scope="module")
def day(world, demand, day_set):  # type: ignore[no-untyped-def]
    return plan_traffic(world, demand, separation=(H, V), max_delay_s=900.0,
                        constraints=day_set)


def _intrusions(cs, latency, result):  # type: ignore[no-untyped-def]
    eff = effective(cs, latency)
    return {fid: x for fid, (t, p) in trajectories_of(result).items()
            if (x := intrusions(eff, TimedPieces.from_rows(t, p)))}


def test_without_constraints_the_day_is_unchanged(world, demand, plain) -> None:  # type: ignore[no-untyped-def]
    empty = parse_constraints(_doc(), "empty.json").place(world)
    again = plan_traffic(world, demand, separation=(H, V), max_delay_s=900.0,
                         constraints=empty)
    assert [f.status for f in again.flights] == [f.status for f in plain.flights]
    for a, b in zip(again.flights, plain.flights, strict=True):
        assert np.array_equal(a.t, b.t) and np.array_equal(a.xyz, b.xyz)
    for k, v in plain.metrics.items():
        if not k.endswith("_s") and not k.endswith("_ms") and k != "intents_s":
            assert again.metrics[k] == v, k
    assert again.metrics["flights_affected"] == 0 and again.metrics["publications"] == []
    assert [e.action for e in again.events] == ["planned" if f.accepted else "rejected"
                                                for f in again.flights]
    assert plain.constraints is None and plain.events == ()
    assert "flights_affected" not in plain.metrics


def test_every_affected_flight_is_handled_and_nothing_intrudes(plain, day, day_set) -> None:  # type: ignore[no-untyped-def]
    m = day.metrics
    # without handling, the day's plans fly into the volumes while they are active
    before = _intrusions(day_set, 5.0, plain)
    assert len(before) >= 5
    assert _intrusions(day_set, 5.0, day) == {}
    assert m["constraint_intrusions"] == 0 and m["flights_unresolved"] == 0
    handled = {e.flight_id for e in day.events if e.constraint_id is not None}
    assert set(before) <= handled
    assert m["flights_affected"] == len(handled)
    counted = sum(m[f"flights_{a}"] for a in ("replanned", "rerouted", "held", "diverted",
                                              "landed", "kept", "rejected_by_constraint",
                                              "unresolved"))
    assert counted == sum(1 for e in day.events if e.constraint_id is not None)
    assert {e.action for e in day.events} <= set(ACTIONS)
    assert len(m["publications"]) == 4
    assert [p["constraints"] for p in m["publications"]] == [["before"], ["centre"],
                                                             ["street"], ["corner"]]
    for p in m["publications"][1:]:
        assert p["t_s"] in (45.0, 95.0, 155.0)
    # airborne flights were handled in the air, and some flights on the ground replanned
    assert m["flights_replanned"] >= 3
    assert m["flights_rerouted"] + m["flights_held"] + m["flights_diverted"] \
        + m["flights_landed"] >= 1
    for e in day.events:
        if e.action == "rejected" and e.constraint_id is not None:
            assert not day.outcome(e.flight_id).accepted


def test_replanned_flights_keep_the_separation(day) -> None:  # type: ignore[no-untyped-def]
    assert day.metrics["conflict_pairs"] == 0 and day.metrics["los_events"] == 0
    assert brute_conflicts(trajectories_of(day), H, V) == {}
    assert day.metrics["intent_conflict_pairs"] == 0
    assert day.metrics["trajectories_inside_intents"]


def test_airborne_flights_keep_their_past(plain, day) -> None:  # type: ignore[no-untyped-def]
    air = [e for e in day.events if e.action in ("rerouted", "held", "diverted", "landed")]
    assert air
    for e in air:
        old, new = plain.outcome(e.flight_id), day.outcome(e.flight_id)
        if any(x.flight_id == e.flight_id and x.constraint_id is not None and x.t < e.t
               for x in day.events):
            continue  # replanned before: its past is that plan's
        ts = np.linspace(old.departure_s, e.t, 50)
        assert np.allclose(old.plan.position(ts), new.plan.position(ts), atol=1e-6)
        assert new.departure_s == old.departure_s


def test_ground_flights_do_not_depart_before_they_learn(day) -> None:  # type: ignore[no-untyped-def]
    for e in day.events:
        if e.action == "replanned":
            f = day.outcome(e.flight_id)
            assert f.departure_s >= min(e.t, f.request.requested_departure_s) - 1e-9
            assert f.departure_s >= f.request.requested_departure_s - 1e-9


def test_braking_keeps_the_motion_until_the_notice() -> None:
    sp = Speeds(5.0, 2.0, 1.5, 2.0)
    leg = single_leg(np.array([[0.0, 0.0, 30.0], [200.0, 0.0, 30.0]]), sp)
    for tau in (1.0, 10.0, 30.0):  # accelerating, cruising, cruising
        cut = braked(leg, tau)
        assert cut is not None and cut.length < leg.length
        ts = np.linspace(0.0, tau, 20)
        assert np.allclose(cut.position(ts), leg.position(ts), atol=1e-9)
        # at rest at its end: the last instants barely move
        end = cut.position(np.array([cut.duration - 1e-3, cut.duration]))
        assert np.linalg.norm(end[1] - end[0]) < 1e-5
    assert braked(leg, leg.duration - 0.5) is None  # already stopping


def test_busy_constraints_sit_where_the_flights_go(demand) -> None:  # type: ignore[no-untyped-def]
    doc = busy_constraints(demand, 3, radius_m=20.0, cell_m=60.0)
    cs = parse_constraints(doc, "busy.json")
    assert len(cs) == 3 and all(c.restriction.value == "prohibited" for c in cs)
    pubs = [c.published_s for c in cs]
    assert pubs == sorted(pubs) and 0 < pubs[0] and pubs[-1] < 240.0
    for c in cs:
        (s, e), = c.active_intervals(0.0, 1e5)
        assert s == pytest.approx(c.published_s + 60.0) and e - s == pytest.approx(600.0)


def test_cli_writes_events(tmp_path, capsys, demand) -> None:  # type: ignore[no-untyped-def]
    cfile = tmp_path / "c.json"
    dfile = tmp_path / "d.csv"
    base = ["traffic", "--world", "city:1:400", "--vertiports", "8", "--flights", "30",
            "--window", "200"]
    assert main(base + ["--write-demand", str(dfile), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    from utm_toolkit.traffic.demand import read_demand

    cfile.write_text(json.dumps(busy_constraints(read_demand(dfile), 2, radius_m=25.0,
                                                 cell_m=80.0)))
    out = tmp_path / "run"
    assert main(["traffic", "--world", "city:1:400", "--demand", str(dfile), "--constraints",
                 str(cfile), "--notify-latency", "3", "--out", str(out), "--json"]) == 0
    m = json.loads(capsys.readouterr().out)
    for key in ("constraint_intrusions", "flights_affected", "flights_replanned",
                "flights_diverted", "flights_rejected_by_constraint", "publications",
                "constraint_added_delay_s", "constraint_added_distance_m",
                "replanning_time_max_s"):
        assert key in m, key
    assert m["constraint_intrusions"] == 0 and m["conflict_pairs"] == 0
    assert m["notify_latency_s"] == 3.0 and m["flights_requested"] == first["flights_requested"]
    lines = [json.loads(x) for x in (out / "events.jsonl").read_text().splitlines()]
    assert len(lines) >= m["flights_requested"]
    assert all({"t", "flight_id", "constraint_id", "action"} <= set(x) for x in lines)
    assert sum(1 for x in lines if x["constraint_id"] is not None) >= m["flights_affected"]
    assert json.loads((out / "metrics.json").read_text())["flights_affected"] == \
        m["flights_affected"]


@pytest.mark.parametrize("args, needle", [
    (["--notify-latency", "-1"], "--notify-latency"),
    (["--constraints", "MISSING.json"], "MISSING.json"),
])
def test_bad_input_is_one_line(tmp_path, capsys, args, needle) -> None:  # type: ignore[no-untyped-def]
    rc = main(["traffic", "--world", "city:1:400", "--flights", "4"] + args)
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and needle in err


def test_bad_constraints_file_is_one_line(tmp_path, capsys) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(_doc({"id": "x", "restriction": "prohibited", "volumes": [
        {"outline_polygon": [[0, 0], [1, 1]], "altitude_lower": 0, "altitude_upper": 50}]})))
    rc = main(["traffic", "--world", "city:1:400", "--flights", "4", "--constraints",
               str(bad)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "bad.json" in err


def test_the_animation_shows_each_volume_from_its_publication_while_active(day) -> None:  # type: ignore[no-untyped-def]
    from utm_toolkit.traffic.view import traffic_scene

    from .test_view import _animation

    scene = traffic_scene(day, speedup=10.0)
    paths = [p for p in scene.paths if p.startswith("/traffic/constraints/")]
    assert len(paths) == 4
    a = next(a for a in _animation(scene) if a["path"].endswith("constraints/street/0"))
    scale = next(tr for tr in a["clip"]["tracks"] if tr["name"] == ".scale")
    shown = [k["time"] for k in scale["keys"] if k["value"][0] == 1.0]
    assert min(shown) == pytest.approx(120.0) and max(shown) == pytest.approx(500.0)
    assert all(k["value"][0] == 0.0 for k in scale["keys"] if k["time"] < 119.99)


@pytest.mark.slow
def test_flown_trajectories_stay_out_of_active_volumes(day, day_set) -> None:  # type: ignore[no-untyped-def]
    from utm_toolkit.traffic.dynamic import constraint_intrusions
    from utm_toolkit.traffic.fly import fly_traffic

    flight = fly_traffic(day, "ardrone2")
    assert len(flight.tracks) == len(day.accepted)
    # planned 2 R from the volumes, flown within centimetres of the plans
    assert constraint_intrusions(day_set, 5.0, dict(flight.tracks)) == []
