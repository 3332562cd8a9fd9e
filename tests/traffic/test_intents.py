"""Operational intents: volumes wholly contain each trajectory with its buffers and are
tight, the 4D intersection at F3548's 1 cm against a brute force, disjoint intents under
deconfliction, and the files: F3548 Volume4D through uas_standards, the world frame."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import shapely

from utm_toolkit.errors import InputError
from utm_toolkit.geometry.georef import Georef
from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.intents import (
    contains,
    flight_volumes,
    intersecting_pairs,
    parse_epoch,
    swept_measure,
    tightness,
)

from .conftest import random_demand


@pytest.fixture(scope="module")
def unmanaged(world):  # type: ignore[no-untyped-def]
    return plan_traffic(world, random_demand(5, 25, 120.0), "none", (30.0, 10.0))


@pytest.fixture(scope="module")
def managed(world):  # type: ignore[no-untyped-def]
    return plan_traffic(world, random_demand(5, 25, 120.0), "deconflict", (30.0, 10.0))


def test_volumes_contain_the_trajectory_with_its_buffers_and_are_tight(unmanaged) -> None:  # type: ignore[no-untyped-def]
    iset = unmanaged.intents()
    assert iset.buffer_h_m == 15.0 and iset.buffer_v_m == 5.0  # no allowance by default
    rng = np.random.default_rng(0)
    for f in unmanaged.accepted:
        vs = iset.flights[f.request.flight_id]
        assert vs[0].time_start == f.t[0] and vs[-1].time_end == f.t[-1]
        ts = np.sort(rng.uniform(f.t[0], f.t[-1], 300))
        P = np.column_stack([np.interp(ts, f.t, f.xyz[:, k]) for k in range(3)])
        for t, p in zip(ts, P, strict=True):
            v = next(v for v in vs if v.time_start <= t <= v.time_end)
            # anywhere within the buffers of the drone's position is inside its volume
            off = rng.normal(size=2)
            off *= 0.999 * iset.buffer_h_m * rng.uniform() / np.linalg.norm(off)
            assert v.shape().covers(shapely.Point(p[0] + off[0], p[1] + off[1]))
            assert v.altitude_lower <= max(0.0, p[2] - iset.buffer_v_m) + 1e-9
            assert v.altitude_upper >= p[2] + iset.buffer_v_m - 1e-9
        assert contains(vs, ts, P).all()
        # as small as practical: within 3x the trajectory swept by the buffers
        k = tightness(vs, f.t, f.xyz, iset.buffer_h_m, iset.buffer_v_m)
        assert 1.0 < k <= 3.0
    m = unmanaged.metrics
    assert m["trajectories_inside_intents"] is True
    assert m["intent_tightness_max"] <= 3.0


def test_swept_measure_of_a_hover_and_a_climb() -> None:
    # at rest at 20 m for 10 s: a disc of radius 3 times 2 x 2 m, for 10 s
    t, p = np.array([0.0, 10.0]), np.array([[0.0, 0.0, 20.0], [0.0, 0.0, 20.0]])
    assert swept_measure(t, p, 3.0, 2.0) == pytest.approx(math.pi * 9 * 4 * 10)
    # a climb from the ground to 4 m in 4 s: the height min(z + 2, 4) - max(0, z - 2)
    t, p = np.array([0.0, 4.0]), np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 4.0]])
    h = np.linspace(0, 4, 400001)
    ref = np.trapezoid(np.minimum(h + 2, h + 2) - np.maximum(0, h - 2), h)
    assert swept_measure(t, p, 3.0, 2.0) == pytest.approx(math.pi * 9 * ref, rel=1e-6)


def _brute(volumes, eps=0.01):  # type: ignore[no-untyped-def]
    """Intersections by the definition, pair by pair."""
    out = set()
    for i, a in enumerate(volumes):
        for b in volumes[i + 1:]:
            if a.flight_id == b.flight_id:
                continue
            if not (a.time_start < b.time_end and b.time_start < a.time_end):
                continue
            if min(a.altitude_upper, b.altitude_upper) - max(a.altitude_lower,
                                                             b.altitude_lower) < eps:
                continue
            if a.shape().buffer(-eps / 2).intersects(b.shape().buffer(-eps / 2)):
                out.add(tuple(sorted((a.flight_id, b.flight_id))))
    return out


def test_intersection_at_1_cm_matches_a_brute_force(unmanaged) -> None:  # type: ignore[no-untyped-def]
    iset = unmanaged.intents()
    got = iset.conflicts()
    both = got["equal"] | got["different"]
    assert both == _brute(list(iset.volumes)) and len(both) > 0
    # every pair that loses separation has intersecting intents
    assert set(unmanaged.conflicts.pairs) <= both
    assert unmanaged.metrics["intent_conflict_pairs"] == len(both)
    split = unmanaged.metrics["intersecting_intent_pairs"]
    assert split == {"equal_priority": len(got["equal"]),
                     "different_priority": len(got["different"])}
    prio = unmanaged.intents().priorities
    assert all(prio[a] == prio[b] for a, b in got["equal"])
    assert all(prio[a] != prio[b] for a, b in got["different"])


def test_volumes_that_touch_or_overlap_less_than_1_cm_do_not_intersect() -> None:
    t = np.array([0.0, 10.0])
    a = flight_volumes("a", t, np.array([[0.0, 0.0, 50.0], [10.0, 0.0, 50.0]]), 5.0, 5.0)
    on = flight_volumes("b", t, np.array([[0.0, 0.0, 60.0], [10.0, 0.0, 60.0]]), 5.0, 5.0)
    into = flight_volumes("c", t, np.array([[0.0, 0.0, 59.98], [10.0, 0.0, 59.98]]), 5.0,
                          5.0)
    half = flight_volumes("d", t, np.array([[0.0, 0.0, 59.995], [10.0, 0.0, 59.995]]), 5.0,
                          5.0)
    assert intersecting_pairs(a + on)["equal"] == set()  # touching: 0 cm
    assert intersecting_pairs(a + half)["equal"] == set()  # 0.5 cm of overlap
    assert intersecting_pairs(a + into)["equal"] == {("a", "c")}  # 2 cm
    later = flight_volumes("e", t + 10.0, np.array([[0.0, 0.0, 50.0], [10.0, 0.0, 50.0]]),
                           5.0, 5.0)
    assert intersecting_pairs(a + later)["equal"] == set()  # one after the other


def test_deconflicted_intents_are_disjoint_and_contain_their_trajectories(managed) -> None:  # type: ignore[no-untyped-def]
    m = managed.metrics
    assert m["conflict_pairs"] == 0
    assert m["intersecting_intent_pairs"] == {"equal_priority": 0, "different_priority": 0}
    assert _brute(list(managed.intents().volumes)) == set()
    assert m["trajectories_inside_intents"] is True and m["intent_tightness_max"] <= 3.0
    # what disjoint intents keep between the trajectories: twice the buffers
    assert m["planning_separation_m"] == [30.0, 10.0]


def test_allowance_widens_buffers_and_planning_separation(world) -> None:  # type: ignore[no-untyped-def]
    res = plan_traffic(world, random_demand(5, 12, 120.0), "deconflict", (30.0, 10.0),
                       tracking_allowance_m=(2.0, 0.5), pad_dwell_s=3.0)
    assert res.intents().buffer_h_m == 17.0 and res.intents().buffer_v_m == 5.5
    m = res.metrics
    assert m["planning_separation_m"][1] == 11.0 and m["pad_dwell_s"] == 3.0
    assert m["intersecting_intent_pairs"]["equal_priority"] == 0
    # the trajectories are (H + 2 e_h, V + 2 e_v) apart: the exact check at those values
    from utm_toolkit.traffic.separation import detect_conflicts

    assert detect_conflicts(res.trajectories(), 34.0, 11.0).conflict_pairs == 0
    assert m["planning_separation_m"] == [34.0, 11.0]
    # the pad dwell: no take-off from a pad within 3 s of a landing on it
    ends = {}
    for f in res.accepted:
        ends.setdefault(tuple(np.round(f.xyz[-1, :2], 6)), []).append(f.t[-1])
    for f in res.accepted:
        for t_land in ends.get(tuple(np.round(f.xyz[0, :2], 6)), []):
            assert not (t_land <= f.t[0] < t_land + 3.0)


def test_vertical_leg_is_a_circle() -> None:
    t = np.array([0.0, 10.0])
    p = np.array([[5.0, 6.0, 0.0], [5.0, 6.0, 20.0]])
    vs = flight_volumes("x", t, p, 17.0, 6.0)
    assert all(v.center == (5.0, 6.0) and v.radius == 17.0 for v in vs)
    assert vs[0].altitude_lower == 0.0 and vs[-1].altitude_upper == 26.0
    assert all(v.altitude_upper - v.altitude_lower <= 6.0 + 2 * 6.0 + 1e-9 for v in vs)
    js = vs[0].to_local()
    assert js["volume"]["outline_circle"]["radius"] == {"value": 17.0, "units": "M"}
    assert js["time_start"] == {"value": 0.0, "format": "seconds"}


def test_f3548_volumes_through_uas_standards(unmanaged, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """On a georeferenced world every volume parses as uas_standards' Volume4D: WGS84
    vertices through the world's frame (checked against pyproj with its PROJ string),
    W84 metres, RFC3339 times from the epoch; the world-frame file holds the same volumes."""
    import dataclasses

    import pyproj
    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import Volume4D

    ref = Georef.centred(45.5, -73.6)
    geo = dataclasses.replace(unmanaged.intents(), georef=ref,
                              epoch=parse_epoch("2026-06-01T08:00:00Z"))
    a, b = geo.write(tmp_path)
    f3548, local = json.loads(a.read_text()), json.loads(b.read_text())
    assert len(f3548["intents"]) == len(local["intents"]) == len(unmanaged.accepted)
    tr = pyproj.Transformer.from_crs(ref.proj, "EPSG:4326", always_xy=True)
    n = 0
    for e84, eloc in zip(f3548["intents"], local["intents"], strict=True):
        assert e84["flight_id"] == eloc["flight_id"] and e84["state"] == "Accepted"
        for v84, vloc in zip(e84["volumes"], eloc["volumes"], strict=True):
            vol = ImplicitDict.parse(v84, Volume4D)  # the F3548 type itself
            assert vol.volume.altitude_lower.reference == "W84"
            assert vol.volume.altitude_lower.units == "M"
            assert vol.volume.altitude_lower.value == vloc["volume"]["altitude_lower"]["value"]
            start = vol.time_start.value.datetime
            assert start.tzinfo is not None
            secs = (start - parse_epoch("2026-06-01T08:00:00Z")).total_seconds()
            assert secs == pytest.approx(vloc["time_start"]["value"], abs=1e-6)
            if "outline_polygon" in vloc["volume"]:
                p_loc = vloc["volume"]["outline_polygon"]["vertices"][0]
                p84 = vol.volume.outline_polygon.vertices[0]
                lon, lat = tr.transform(p_loc["x"], p_loc["y"])
                assert p84.lat == pytest.approx(lat, abs=1e-9)
                assert p84.lng == pytest.approx(lon, abs=1e-9)
            n += 1
    assert n == len(unmanaged.intents().volumes)
    # a world without a georeference writes the world-frame volumes in both files
    a2, _ = unmanaged.intents().write(tmp_path / "synthetic")
    assert "x" in json.dumps(json.loads(a2.read_text())["intents"][0]["volumes"][0])


@pytest.mark.parametrize("text", ["2026-01-01", "yesterday", "2026-13-01T00:00:00Z",
                                  "2026-01-01T00:00:00", "2026-02-30T00:00:00Z"])
def test_an_epoch_that_is_not_rfc3339_is_one_line(text: str) -> None:
    with pytest.raises(InputError) as e:
        parse_epoch(text)
    assert "\n" not in str(e.value) and "RFC3339" in str(e.value)
