"""Operational intents: volumes cover each trajectory with its buffers, 4D intersection
against a brute force, F3548-shaped export in the project frame and in WGS84."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely

from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.intents import flight_volumes

from .conftest import random_demand


@pytest.fixture(scope="module")
def result(world):  # type: ignore[no-untyped-def]
    return plan_traffic(world, random_demand(5, 25, 120.0), "none", (30.0, 10.0))


def test_volumes_cover_the_trajectory_with_its_buffers(result) -> None:  # type: ignore[no-untyped-def]
    iset = result.intents()
    assert iset.buffer_h_m == 15.0 + 2.0 and iset.buffer_v_m == 5.0 + 1.0
    vols = iset.by_flight()
    rng = np.random.default_rng(0)
    for f in result.accepted:
        vs = vols[f.request.flight_id]
        assert vs[0].time_start == f.t[0] and vs[-1].time_end == f.t[-1]
        assert all(v.time_end - v.time_start <= 15.0 + 1e-9 for v in vs)
        ts = np.sort(rng.uniform(f.t[0], f.t[-1], 200))
        P = np.column_stack([np.interp(ts, f.t, f.xyz[:, k]) for k in range(3)])
        for t, p in zip(ts, P, strict=True):
            v = next(v for v in vs if v.time_start <= t <= v.time_end)
            # the drone anywhere within the buffers of its position is inside its volume
            off = rng.normal(size=2)
            off *= 0.999 * iset.buffer_h_m * rng.uniform() / np.linalg.norm(off)
            assert v.shape().covers(shapely.Point(p[0] + off[0], p[1] + off[1]))
            assert v.altitude_lower <= max(0.0, p[2] - iset.buffer_v_m) + 1e-9
            assert v.altitude_upper >= p[2] + iset.buffer_v_m - 1e-9


def _brute_intersections(volumes):  # type: ignore[no-untyped-def]
    out = set()
    for i, a in enumerate(volumes):
        for b in volumes[i + 1:]:
            if a.flight_id == b.flight_id:
                continue
            if not (a.time_start < b.time_end and b.time_start < a.time_end):
                continue
            if not (a.altitude_lower < b.altitude_upper and b.altitude_lower < a.altitude_upper):
                continue
            if a.shape().intersection(b.shape()).area > 0:
                out.add(tuple(sorted((a.flight_id, b.flight_id))))
    return out


def test_4d_intersection_matches_a_brute_force(result) -> None:  # type: ignore[no-untyped-def]
    iset = result.intents()
    got = iset.conflicts()
    assert got == _brute_intersections(list(iset.volumes))
    assert len(got) > 0
    # every pair that loses separation also has intersecting intents
    assert set(result.conflicts.pairs) <= got
    assert result.metrics["intent_conflict_pairs"] == len(got)


def test_vertical_leg_is_a_circle() -> None:
    t = np.array([0.0, 10.0])
    p = np.array([[5.0, 6.0, 0.0], [5.0, 6.0, 20.0]])
    (v,) = flight_volumes("x", t, p, 17.0, 6.0, chunk_s=15.0)
    assert v.center == (5.0, 6.0) and v.radius == 17.0
    assert (v.altitude_lower, v.altitude_upper) == (0.0, 26.0)
    js = v.to_json()
    assert js["volume"]["outline_circle"]["radius"] == {"value": 17.0, "units": "M"}
    assert js["time_start"] == {"value": 0.0, "format": "seconds"}


def test_wgs84_export_for_a_georeferenced_world(result, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """On a georeferenced world the intents are also written in WGS84 through the world's
    own frame; checked against pyproj directly with the frame's PROJ string."""
    import pyproj

    from utm_toolkit.geometry.georef import Georef

    iset = result.intents()
    assert "wgs84" not in iset.to_json()  # synthetic worlds have no georeference
    ref = Georef.centred(45.5, -73.6)
    geo = type(iset)(iset.volumes, iset.buffer_h_m, iset.buffer_v_m,
                     iset.tracking_allowance_m, iset.separation_m, ref)
    path = geo.write(tmp_path / "intents.json")
    obj = json.loads(path.read_text())
    local, world84 = obj["intents"], obj["wgs84"]["intents"]
    assert len(local) == len(world84) == len(result.accepted)
    v_local = local[0]["volumes"][1]["volume"]["outline_polygon"]["vertices"][0]
    v_geo = world84[0]["volumes"][1]["volume"]["outline_polygon"]["vertices"][0]
    tr = pyproj.Transformer.from_crs(ref.proj, "EPSG:4326", always_xy=True)
    lon, lat = tr.transform(v_local["x"], v_local["y"])
    assert v_geo["lat"] == pytest.approx(lat, abs=1e-9)
    assert v_geo["lng"] == pytest.approx(lon, abs=1e-9)
