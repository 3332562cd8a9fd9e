"""The constraint model and its readers: ED-269 zones (a sample written from the standard's
schema), F3548 constraint details, GeoJSON with times, utm-constraints/1; schedules; the exact
geometric and 4D queries against independent analytic answers."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.geometry.constraints import (
    ConstraintSet,
    TimedPieces,
    constraint_world,
    intrusions,
    occupancy,
    parse_constraints,
    parse_epoch,
    parse_instant,
    read_constraints,
)
from utm_toolkit.geometry.georef import Georef
from utm_toolkit.geometry.world import World

SAMPLE = Path(__file__).parent / "constraint_files" / "ed269_sample.json"
EPOCH = parse_epoch(None)  # 2026-01-01T00:00:00Z, a Thursday


def at(text: str) -> float:
    return parse_instant(text, EPOCH, "time")


def sample() -> dict[str, Any]:
    return json.loads(SAMPLE.read_text())


def helsinki_world(meta: dict[str, object] | None = None) -> World:
    """An empty world georeferenced on the sample's zones."""
    return World([], (-2000, -2000, 0, 2000, 2000, 200), (30.0, 60.0), "helsinki-test",
                 dict(meta or {}), Georef.centred(60.17, 24.94))


# ---------------------------------------------------------------------------------- ED-269
def test_ed269_sample_limits_in_metres_and_references() -> None:
    cs = read_constraints(SAMPLE)
    assert cs.format == "ed269" and cs.ids == ("AIRP1", "HOSP2", "STAD3", "PARK4", "NIGHT5")
    kinds = {c.id: c.restriction.value for c in cs}
    assert kinds == {"AIRP1": "prohibited", "HOSP2": "authorisation", "STAD3": "conditional",
                     "PARK4": "none", "NIGHT5": "prohibited"}
    info = {c["id"]: c for c in cs.info()["constraints"]}
    airp = info["AIRP1"]["volumes"][0]
    assert airp["lower_m"] == 0.0 and airp["upper_m"] == pytest.approx(121.92, abs=1e-9)
    assert airp["lower_reference"] == airp["upper_reference"] == "AGL"
    # the circle's radius is in the volume's unit too: 1000 ft
    assert airp["circle"] == {"lon": 24.94, "lat": 60.17,
                              "radius_m": pytest.approx(304.8, abs=1e-9)}
    hosp = info["HOSP2"]["volumes"][0]
    assert (hosp["lower_m"], hosp["upper_m"]) == (0.0, 60.0)
    assert hosp["polygon"][0] == [24.945, 60.169] and len(hosp["polygon"]) == 4
    stad = info["STAD3"]["volumes"][0]
    assert (stad["lower_m"], stad["upper_m"]) == (30.0, 150.0)
    assert stad["lower_reference"] == "AMSL" and len(stad["holes"]) == 1
    night = info["NIGHT5"]["volumes"][0]
    assert night["lower_m"] == pytest.approx(30.48, abs=1e-9)
    assert night["upper_m"] == pytest.approx(152.4, abs=1e-9)
    assert night["upper_reference"] == "AMSL"
    assert any("ground elevation unknown" in w for w in cs.warnings)


@pytest.mark.parametrize("zone,when,active", [
    ("AIRP1", "2026-01-01T03:00:00Z", True), ("AIRP1", "2026-06-30T23:59:00Z", True),
    ("HOSP2", "2026-01-01T07:00:00Z", True),     # Thursday, the start is in
    ("HOSP2", "2026-01-01T06:59:59Z", False),
    ("HOSP2", "2026-01-05T18:59:00Z", True),     # Monday
    ("HOSP2", "2026-01-05T19:00:00Z", False),    # the end is out
    ("HOSP2", "2026-01-03T10:00:00Z", False),    # Saturday
    ("STAD3", "2026-01-03T10:00:00Z", True),     # Saturday 12:00+02:00
    ("STAD3", "2026-01-03T09:59:00Z", False),
    ("STAD3", "2026-01-04T15:59:00Z", True),     # Sunday 17:59+02:00
    ("STAD3", "2026-01-04T16:00:00Z", False),
    ("STAD3", "2026-01-01T11:00:00Z", False),    # Thursday
    ("PARK4", "2026-01-02T07:59:59Z", False), ("PARK4", "2026-01-02T08:00:00Z", True),
    ("PARK4", "2026-01-02T13:59:59Z", True), ("PARK4", "2026-01-02T14:00:00Z", False),
    ("NIGHT5", "2026-01-01T23:00:00Z", True),    # across midnight
    ("NIGHT5", "2026-01-02T05:59:00Z", True), ("NIGHT5", "2026-01-02T06:00:00Z", False),
    ("NIGHT5", "2026-01-02T12:00:00Z", False), ("NIGHT5", "2026-01-01T00:30:00Z", True),
])
def test_ed269_activity_at_given_times(zone: str, when: str, active: bool) -> None:
    cs = read_constraints(SAMPLE)
    assert cs[zone].active(at(when)) is active
    assert (zone in cs.at(at(when)).ids) is active


def test_ed269_schedule_intervals_are_exact() -> None:
    cs = read_constraints(SAMPLE)
    day = 86400.0
    # HOSP2 over the first week: Thu 1st, Fri 2nd, Mon 5th, Tue 6th, Wed 7th, 07:00-19:00Z
    got = cs["HOSP2"].active_intervals(0.0, 7 * day)
    assert got == [(d * day + 7 * 3600, d * day + 19 * 3600) for d in (0, 1, 4, 5, 6)]
    night = cs["NIGHT5"].active_intervals(0.0, 2 * day)
    assert night == [(0.0, 6 * 3600.0), (22 * 3600.0, day + 6 * 3600), (day + 22 * 3600, 2 * day)]
    # another epoch moves the weekdays: from Saturday 2026-01-03 the hospital is off
    cs2 = read_constraints(SAMPLE, epoch="2026-01-03T00:00:00Z")
    assert cs2["HOSP2"].active_intervals(0.0, 2 * day) == []


def test_amsl_limits_over_the_worlds_ground_and_the_unknown_ground() -> None:
    placed = read_constraints(SAMPLE, world=helsinki_world({"ground_amsl_m": 10.0}))
    v = placed["STAD3"].volumes[0]
    assert (v.lower_m, v.upper_m) == (20.0, 140.0)
    assert not any("ground elevation unknown" in w for w in placed.warnings)
    unknown = read_constraints(SAMPLE, world=helsinki_world())
    v = unknown["STAD3"].volumes[0]
    assert (v.lower_m, v.upper_m) == (30.0, 150.0)
    assert any("ground elevation unknown" in w for w in unknown.warnings)
    assert unknown.info()["ground"] == {"amsl_m": 0.0, "ellipsoid_m": 0.0, "known": False}


def test_wgs84_outlines_are_projected_through_the_georeference() -> None:
    w = helsinki_world()
    cs = read_constraints(SAMPLE, world=w)
    c = cs["AIRP1"].volumes[0]
    assert c.shape is not None and c.shape.center is not None
    assert np.allclose(c.shape.center, (0.0, 0.0), atol=1e-6)  # the georef's origin
    h = cs["HOSP2"].volumes[0]
    assert h.shape is not None
    x, y = w.georef.to_local([24.945], [60.169])  # type: ignore[union-attr]
    assert np.allclose(h.shape.polygon[0], (x[0], y[0]), atol=1e-9)


def test_wgs84_needs_a_georeferenced_world() -> None:
    with pytest.raises(InputError, match="need a georeferenced world"):
        read_constraints(SAMPLE, world=World([], (-10, -10, 0, 10, 10, 100), (30.0,)))


def test_a_constraint_outside_the_world_is_reported_not_dropped() -> None:
    doc = sample()
    doc["features"][3]["geometry"][0]["horizontalProjection"]["center"] = [25.5, 60.5]
    cs = parse_constraints(doc, "far.json").place(helsinki_world())
    assert "PARK4" in cs.ids and cs.outside == frozenset({"PARK4"})
    assert any("'PARK4' lies outside the world" in w for w in cs.warnings)
    entry = {c["id"]: c for c in cs.info()["constraints"]}
    assert entry["PARK4"]["outside_world"] is True and entry["AIRP1"]["outside_world"] is False


# ------------------------------------------------------------------------------ bad input
def _bad(mutate: Any) -> dict[str, Any]:
    doc = sample()
    mutate(doc["features"][1])
    return doc


BAD_CASES = {
    "unknown unit": (lambda f: f["geometry"][0].update(uomDimensions="KM"),
                     "geometry[0].uomDimensions 'KM': expected M or FT"),
    "schedule not a time": (
        lambda f: f["applicability"][0]["schedule"][0].update(startTime="at eight"),
        "applicability[0].schedule[0].startTime 'at eight': not a time"),
    "two vertices": (
        lambda f: f["geometry"][0]["horizontalProjection"].update(
            coordinates=[[[24.945, 60.169], [24.948, 60.169], [24.945, 60.169]]]),
        "2 distinct vertices; a polygon needs at least 3"),
    "1001 vertices": (
        lambda f: f["geometry"][0]["horizontalProjection"].update(coordinates=[[
            [24.945 + 0.003 * math.cos(a), 60.17 + 0.0015 * math.sin(a)]
            for a in np.linspace(0, 2 * math.pi, 1001, endpoint=False)]]),
        "1001 vertices; expected at most 1000"),
    "over 24 h": (
        lambda f: f.update(applicability=[{"permanent": "NO",
                                           "startDateTime": "2026-01-02T08:00:00Z",
                                           "endDateTime": "2026-01-03T14:00:00Z"}]),
        "a duration of 30 h; expected at most 24 h"),
}


@pytest.mark.parametrize("case", sorted(BAD_CASES))
def test_a_bad_feature_is_named_and_the_rest_kept_on_request(case: str) -> None:
    mutate, message = BAD_CASES[case]
    doc = _bad(mutate)
    with pytest.raises(InputError) as err:
        parse_constraints(doc, "zones.json")
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith("zones.json: feature 1 ('HOSP2'): ") and message in text
    kept = parse_constraints(doc, "zones.json", skip_bad=True)
    assert kept.ids == ("AIRP1", "STAD3", "PARK4", "NIGHT5")
    assert len(kept.skipped) == 1 and kept.skipped[0].startswith("feature 1 ('HOSP2'): ")


def test_1000_vertices_are_accepted() -> None:
    ring = [[24.945 + 0.003 * math.cos(a), 60.17 + 0.0015 * math.sin(a)]
            for a in np.linspace(0, 2 * math.pi, 1000, endpoint=False)]
    doc = _bad(lambda f: f["geometry"][0]["horizontalProjection"].update(
        coordinates=[[*ring, ring[0]]]))
    cs = parse_constraints(doc, "zones.json")
    assert len(cs["HOSP2"].volumes[0].outline.polygon) == 1000


def test_every_bad_feature_is_counted_in_the_one_line() -> None:
    doc = sample()
    doc["features"][1]["geometry"][0]["uomDimensions"] = "KM"
    doc["features"][4]["restriction"] = "MAYBE"
    with pytest.raises(InputError, match=r"feature 1 \('HOSP2'\).*and 1 more bad: "
                       r"feature 4 \('NIGHT5'\)"):
        parse_constraints(doc, "zones.json")


def test_the_standards_required_fields_are_checked() -> None:
    doc = sample()
    del doc["features"][2]["country"]
    with pytest.raises(InputError, match=r"feature 2 \('STAD3'\): does not follow ED-269.*"
                       "country"):
        parse_constraints(doc, "zones.json")


# ---------------------------------------------------------------------- utm-constraints/1
LOCAL = {"format": "utm-constraints/1", "constraints": [
    {"id": "fire", "name": "Fire", "restriction": "prohibited", "published_s": 600,
     "volumes": [{"outline_circle": {"center": [10, 20], "radius": 15},
                  "altitude_lower": 0, "altitude_upper": 80,
                  "time_start": 900, "time_end": 4500}]},
    {"id": "crane", "restriction": "authorisation",
     "volumes": [{"outline_polygon": [[0, 0], [10, 0], [10, 10], [0, 10]],
                  "altitude_lower": 20, "altitude_upper": 60, "time_start": 3600}]},
]}


def test_utm_constraints_file() -> None:
    cs = parse_constraints(copy.deepcopy(LOCAL), "local.json").place(None)
    assert cs.format == "utm-constraints/1" and cs.placed
    fire, crane = cs["fire"], cs["crane"]
    assert fire.published_s == 600 and fire.name == "Fire" and crane.name == "crane"
    assert fire.active_intervals(0, 86400) == [(900.0, 4500.0)]
    # a missing time_end lasts to the end of the day
    assert crane.active_intervals(0, 2 * 86400) == [(3600.0, 86400.0)]
    info = cs.info(at=1000.0)["constraints"]
    assert info[0]["active"] is True and info[1]["active"] is False
    assert info[0]["volumes"][0]["circle"] == {"x": 10.0, "y": 20.0, "radius_m": 15.0}
    assert info[1]["volumes"][0]["polygon"] == [[0, 0], [10, 0], [10, 10], [0, 10]]
    assert cs.known_at(599).ids == ("crane",) and cs.known_at(600).ids == ("fire", "crane")
    assert cs.restricting().ids == ("fire", "crane")
    assert cs.restricting(["crane"]).ids == ("fire",)


@pytest.mark.parametrize("change,message", [
    (lambda v: v.update(time_end=900 + 86401), "a duration of 24.0003 h"),
    (lambda v: v.update(time_end=800), "ends (800 s) at or before it starts"),
    (lambda v: v.update(altitude_upper=-5), "lower limit 0 m is not below the upper"),
    (lambda v: v["outline_circle"].update(radius=0), "outline_circle.radius 0"),
    (lambda v: v.update(outline_polygon=[[0, 0], [1, 1]]), "exactly one of outline_polygon"),
])
def test_utm_constraints_bad_volume(change: Any, message: str) -> None:
    doc = copy.deepcopy(LOCAL)
    change(doc["constraints"][0]["volumes"][0])
    with pytest.raises(InputError, match=r"local.json: constraint 0 \('fire'\): volumes\[0\]"):
        parse_constraints(doc, "local.json")
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        parse_constraints(doc, "local.json")


# ---------------------------------------------------------------------------------- F3548
def _volume4d(kind: str) -> dict[str, Any]:
    vol: dict[str, Any] = {"altitude_lower": {"value": 20.0, "reference": "W84", "units": "M"},
                           "altitude_upper": {"value": 140.0, "reference": "W84", "units": "M"}}
    if kind == "circle":
        vol["outline_circle"] = {"center": {"lng": 24.94, "lat": 60.17},
                                 "radius": {"value": 120.0, "units": "M"}}
    else:
        vol["outline_polygon"] = {"vertices": [{"lng": 24.945, "lat": 60.169},
                                               {"lng": 24.948, "lat": 60.169},
                                               {"lng": 24.948, "lat": 60.1705}]}
    return {"volume": vol,
            "time_start": {"value": "2026-01-01T10:00:00Z", "format": "RFC3339"},
            "time_end": {"value": "2026-01-01T12:30:00Z", "format": "RFC3339"}}


def test_f3548_constraint_details_and_constraints() -> None:
    details = {"volumes": [_volume4d("circle"), _volume4d("polygon")], "type": "fire"}
    one = parse_constraints(details, "details.json")
    assert one.format == "f3548" and one.ids == ("constraint-0",)
    c = one["constraint-0"]
    assert c.restriction.value == "prohibited" and c.name == "fire" and len(c.volumes) == 2
    assert c.active_intervals(0, 86400) == [(36000.0, 45000.0)]
    v = c.volumes[0]
    assert (v.lower.value_m, v.lower.reference, v.upper.value_m) == (20.0, "WGS84", 140.0)
    placed = one.place(helsinki_world({"ground_ellipsoid_m": 17.5}))
    assert placed["constraint-0"].volumes[0].lower_m == pytest.approx(2.5)
    info = one.info()["constraints"][0]["volumes"]
    assert info[0]["circle"] == {"lon": 24.94, "lat": 60.17, "radius_m": 120.0}
    assert info[1]["polygon"] == [[24.945, 60.169], [24.948, 60.169], [24.948, 60.1705]]
    wrapped = [{"reference": {"id": "c-77"}, "published_s": 120,
                "details": {"volumes": [_volume4d("circle")],
                            "geozone": {"identifier": "GZ", "country": "FIN", "type": "COMMON",
                                        "zone_authority": [{}], "name": "Police",
                                        "restriction": "REQ_AUTHORISATION"}}}]
    many = parse_constraints(wrapped, "list.json")
    assert many.ids == ("c-77",) and many["c-77"].restriction.value == "authorisation"
    assert many["c-77"].published_s == 120 and many["c-77"].name == "Police"


def test_f3548_bad_reference_is_named() -> None:
    v = _volume4d("circle")
    v["volume"]["altitude_lower"]["reference"] = "SFC"
    with pytest.raises(InputError, match=r"constraint 0: volumes\[0\].volume.altitude_lower"
                       r".reference 'SFC': expected W84"):
        parse_constraints({"volumes": [v]}, "d.json")


# -------------------------------------------------------------------------------- GeoJSON
def test_geojson_with_time_properties() -> None:
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {
            "id": "crane", "restriction": "prohibited", "uom": "FT", "lower": 0, "upper": 200,
            "time_start": "2026-01-01T09:00:00Z", "duration": "PT2H30M", "published": 60},
         "geometry": {"type": "Point", "coordinates": [24.94, 60.17]}},
        {"type": "Feature", "properties": {
            "id": "weekday", "restriction": "REQ_AUTHORISATION", "upper_m": 90,
            "schedule": [{"day": ["THU"], "startTime": "10:00Z", "endTime": "11:00Z"}]},
         "geometry": {"type": "MultiPolygon", "coordinates": [
             [[[24.945, 60.169], [24.948, 60.169], [24.948, 60.1705], [24.945, 60.169]]],
             [[[24.95, 60.169], [24.951, 60.169], [24.951, 60.17], [24.95, 60.169]]]]}},
    ]}
    with pytest.raises(InputError, match=r"feature 0 \('crane'\): properties.radius_m"):
        parse_constraints(copy.deepcopy(doc), "g.geojson")
    doc["features"][0]["properties"]["radius_m"] = 50
    cs = parse_constraints(doc, "g.geojson")
    assert cs.format == "geojson"
    crane = cs["crane"]
    assert crane.volumes[0].upper.value_m == pytest.approx(60.96)
    assert crane.active_intervals(0, 86400) == [(32400.0, 41400.0)]
    assert crane.published_s == 60
    wd = cs["weekday"]
    assert len(wd.volumes) == 2 and wd.volumes[0].upper.value_m == 90
    assert wd.active_intervals(0, 8 * 86400) == [(36000.0, 39600.0),
                                                 (7 * 86400 + 36000.0, 7 * 86400 + 39600.0)]


def test_geojson_world_frame_and_a_long_duration() -> None:
    doc = {"type": "FeatureCollection", "frame": "world", "features": [
        {"type": "Feature", "properties": {"id": "a", "upper_m": 50, "time_start": 0,
                                           "duration": "P1DT1H"},
         "geometry": {"type": "Polygon", "coordinates": [[[0, 0], [5, 0], [5, 5], [0, 0]]]}}]}
    with pytest.raises(InputError, match=r"feature 0 \('a'\): properties.duration 'P1DT1H': a "
                       "duration of 25 h"):
        parse_constraints(doc, "w.geojson")
    doc["features"][0]["properties"]["duration"] = "PT1H"
    cs = parse_constraints(doc, "w.geojson").place(None)
    assert cs.placed and cs["a"].volumes[0].shape.polygon == ((0, 0), (5, 0), (5, 5))  # type: ignore[union-attr]


def test_not_a_constraints_file() -> None:
    with pytest.raises(InputError, match="not a constraints file"):
        parse_constraints({"hello": 1}, "x.json")
    with pytest.raises(InputError, match="format 'utm-constraints/2'"):
        parse_constraints({"format": "utm-constraints/2"}, "x.json")


# ----------------------------------------------------------------------- exact queries
def _local(volumes: list[dict[str, Any]], restriction: str = "prohibited") -> ConstraintSet:
    return parse_constraints({"format": "utm-constraints/1", "constraints": [
        {"id": f"c{i}", "restriction": restriction, "volumes": [v]}
        for i, v in enumerate(volumes)]}, "mem").place(None)


def test_segment_spans_of_a_circle_and_a_concave_polygon() -> None:
    cs = _local([
        {"outline_circle": {"center": [0, 0], "radius": 10}, "altitude_upper": 100},
        # a U: two arms x in [0, 10] and [20, 30], joined below y = 10
        {"outline_polygon": [[0, 0], [30, 0], [30, 40], [20, 40], [20, 10], [10, 10],
                             [10, 40], [0, 40]], "altitude_lower": 10, "altitude_upper": 50},
    ])
    circle, u = cs.volume((0, 0)), cs.volume((1, 0))
    (lo, hi), = circle.spans([-20, 0, 50], [20, 0, 50])
    assert (lo, hi) == pytest.approx((0.25, 0.75), abs=1e-9)
    assert circle.spans([-20, 10.5, 50], [20, 10.5, 50]) == []
    t = circle.spans([-20, 10, 50], [20, 10, 50])  # tangent: a touch
    assert len(t) == 1 and t[0][0] == pytest.approx(0.5, abs=1e-4) and t[0][1] - t[0][0] < 1e-3
    # across both arms at y = 20, z = 30: x in [0, 10] and [20, 30] of x from -10 to 40
    spans = [v for s in u.spans([-10, 20, 30], [40, 20, 30]) for v in s]
    assert spans == pytest.approx([0.2, 0.4, 0.6, 0.8], abs=1e-12)
    # climbing through the lower limit: inside from z = 10 (u = 0.5) on
    (a, b), = u.spans([5, 20, 0], [5, 20, 20])
    assert (a, b) == pytest.approx((0.5, 1.0), abs=1e-9)
    # diagonal from below the limits into the left arm: z enters at u = 0.25
    (a, b), = u.spans([5, 20, 0], [5, 60, 40])
    assert (a, b) == pytest.approx((0.25, 0.5), abs=1e-9)
    assert bool(u.contains([[5, 20, 30]])[0]) and not bool(u.contains([[15, 20, 30]])[0])


def test_timed_intrusions_against_hand_computed_times() -> None:
    cs = _local([{"outline_polygon": [[40, -10], [60, -10], [60, 10], [40, 10]],
                  "altitude_upper": 100, "time_start": 100, "time_end": 200}])
    # 1 m/s along x: inside from x = 40 to 60
    for t0, expect in ((0.0, []), (70.0, [110.0, 130.0]), (90.0, [130.0, 150.0]),
                       (150.0, [190.0, 200.0]), (159.0, [199.0, 200.0]),
                       (40.0, [100.0, 100.0]),  # leaves the footprint as it activates
                       (160.0, []), (39.0, [])):  # the activity is half-open [100, 200)
        path = TimedPieces.from_rows(np.array([t0, t0 + 100]),
                                     np.array([[0.0, 0, 30], [100.0, 0, 30]]))
        got = [v for x in intrusions(cs, path) for v in (x.t_start, x.t_end)]
        assert got == pytest.approx(expect, abs=1e-9), t0
    # a hover inside the footprint while it activates
    hover = TimedPieces.from_rows(np.array([50.0, 150.0]), np.array([[50.0, 0, 30]] * 2))
    assert [(x.t_start, x.t_end) for x in intrusions(cs, hover)] == [(100.0, 150.0)]
    occ = occupancy(cs, hover)
    assert [(o.t_in, o.t_out) for o in occ] == [(50.0, 150.0)]


def test_near_and_containing_use_the_index() -> None:
    cs = _local([{"outline_circle": {"center": [100.0 * i, 0], "radius": 10},
                  "altitude_upper": 50} for i in range(50)])
    assert cs.near(195, -1, 205, 1) == [(2, 0)]
    assert cs.containing([300, 5, 20]) == [(3, 0)] and cs.containing([300, 5, 60]) == []


def test_volumes_become_obstacles_of_a_derived_world() -> None:
    world = World([], (-50, -50, 0, 50, 50, 120), (30.0, 60.0), "empty")
    cs = _local([{"outline_circle": {"center": [0, 0], "radius": 10}, "altitude_upper": 40},
                 {"outline_polygon": [[20, 20], [30, 20], [30, 30]], "altitude_lower": 50}])
    w = constraint_world(world, cs, cs.volume_refs(), grow_m=1.0)
    assert len(w.buildings) == 2 and w is constraint_world(world, cs, cs.volume_refs(), 1.0)
    # the cylinder grown by 1 m: radius 11, up to 41 m; the prism from 49 m to the ceiling
    d = w.distance(np.array([[20.0, 0, 20], [0, 0, 45], [25, 22, 48]]))
    assert d == pytest.approx([9.0, 4.0, 1.0], abs=1e-6)
    assert constraint_world(world, cs, ()) is world


def test_segment_spans_agree_with_dense_sampling() -> None:
    from shapely.geometry import Point, Polygon

    rng = np.random.default_rng(7)
    ring = [(50 * math.cos(a) * (0.6 + 0.4 * math.sin(3 * a)),
             50 * math.sin(a) * (0.6 + 0.4 * math.sin(3 * a)))
            for a in np.linspace(0, 2 * math.pi, 40, endpoint=False)]  # a concave star
    cs = _local([{"outline_polygon": [list(p) for p in ring], "altitude_lower": 20,
                  "altitude_upper": 70}])
    vol, poly = cs.volume((0, 0)), Polygon(ring)
    u = np.linspace(0, 1, 4001)
    for _ in range(150):
        a, b = rng.uniform([-70, -70, 0], [70, 70, 90], (2, 3))
        p = a + u[:, None] * (b - a)
        inside = np.array([poly.covers(Point(x, y)) for x, y in p[:, :2]]) \
            & (p[:, 2] >= 20) & (p[:, 2] <= 70)
        spans = vol.spans(a, b)
        exact = np.zeros(len(u), bool)
        for lo, hi in spans:
            exact |= (u >= lo) & (u <= hi)
        # they may differ only within one sample of a span's ends
        differ = np.flatnonzero(inside != exact)
        ends = np.array([e for s in spans for e in s] or [-1.0])
        assert all(np.abs(ends - u[i]).min() <= 1.0 / 4000 + 1e-12 for i in differ)
