"""`utm` over the shipped real city: world info, export, a planned route whose GeoJSON lands on
the streets (checked against the OSM footprints read independently), and a flight."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import osmium
import pytest
import shapely
from pyproj import Transformer
from shapely.geometry import LineString, Point, Polygon

from utm_toolkit.cli import main
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.loaders.osm import city_path

#: Rautatientori (the railway station square) and Senaatintori (the Senate square).
START_LL, GOAL_LL = (24.94420, 60.17085), (24.95210, 60.16950)
MARGIN = 5.0


@pytest.fixture(scope="module")
def frame() -> tuple[str, str]:
    g = load_world("helsinki").georef
    assert g is not None
    pts = []
    for lon, lat in (START_LL, GOAL_LL):
        x, y = g.to_local(lon, lat)
        pts.append(f"{float(x):.2f},{float(y):.2f},0")
    return pts[0], pts[1]


@pytest.fixture(scope="module")
def planned(tmp_path_factory: pytest.TempPathFactory, frame: tuple[str, str]
            ) -> tuple[dict[str, Any], dict[str, Any]]:
    out = tmp_path_factory.mktemp("plan") / "route.geojson"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        status = main(["plan", "--world", "helsinki", "--start", frame[0], "--goal", frame[1],
                       "--planner", "astar3d", "--margin", str(MARGIN), "--json",
                       "--geojson", str(out)])
    assert status == 0
    return json.loads(buf.getvalue()), json.loads(out.read_text())


def _footprints() -> list[tuple[str, Polygon]]:
    """Every complete building/part way of the file, in lon/lat, read with pyosmium."""
    out = []
    for o in osmium.FileProcessor(str(city_path("helsinki")),
                                  osmium.osm.NODE | osmium.osm.WAY).with_locations():
        if (o.is_way() and ("building" in o.tags or "building:part" in o.tags)
                and all(n.location.valid() for n in o.nodes) and len(o.nodes) >= 4):
            p = Polygon([(n.lon, n.lat) for n in o.nodes])
            if p.is_valid:
                out.append((f"way/{o.id}", p))
    return out


def test_world_info_reports_sources_kinds_and_frame(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["world", "info", "helsinki", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["height_sources"] == {"tag": 42, "levels": 255, "default": 335}
    assert j["regulation_kinds"]["populated_area"] == 25 and j["georef"]["proj"]
    assert j["repairs"]["invalid_geometry"] > 0 and j["defaults"]["height"] == 335
    assert j["load_s"] > 0
    assert main(["world", "info", "helsinki"]) == 0
    text = capsys.readouterr().out
    for word in ("height by  tag 42, levels 255, default 335", "origin     lat 60.17",
                 "frame      +proj=tmerc", "zones", "repairs", "populated_area 25",
                 "loaded in  "):
        assert word in text, word


@pytest.mark.parametrize(("argv", "match"), [
    (["world", "info", "helsinki", "--bbox", "24.9,60.1"], "--bbox '24.9,60.1': expected 4"),
    (["world", "info", "helsinki", "--bbox", "10,10,10.1,10.1"], "does not overlap the data"),
    (["world", "info", "helsinki", "--default-height", "-3"], "--default-height -3.0"),
    (["world", "export", "helsinki"], "give --sdf FILE"),
    (["world", "export", "city:1", "--geojson", "x.geojson"], "no georeference"),
    (["plan", "--world", "city:1", "--start", "0,0,0", "--goal", "1,1,0", "--geojson",
      "x.geojson"], "no georeference"),
])
def test_bad_city_options_exit_2_with_one_line(argv: list[str], match: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    cap = capsys.readouterr()
    assert match in cap.err and cap.err.count("\n") == 1 and cap.out == ""


def test_world_export_writes_all_three(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                       ) -> None:
    sdf, gj, glb = tmp_path / "h.world", tmp_path / "h.geojson", tmp_path / "h.glb"
    lon0, lat0, lon1, lat1 = 24.940, 60.168, 24.946, 60.172
    assert main(["world", "export", "helsinki", "--bbox", f"{lon0},{lat0},{lon1},{lat1}",
                 "--sdf", str(sdf), "--geojson", str(gj), "--glb", str(glb)]) == 0
    assert sdf.stat().st_size > 0 and glb.stat().st_size > 0
    doc = json.loads(gj.read_text())
    b = shapely.total_bounds([shapely.geometry.shape(f["geometry"]) for f in doc["features"]])
    # clipped to the box (a metre of slack for the curved edges of the projected box)
    assert lon0 - 2e-5 <= b[0] and b[2] <= lon1 + 2e-5 and lat0 - 1e-5 <= b[1]
    assert b[3] <= lat1 + 1e-5
    back = load_world(str(sdf))
    assert 0 < len(back.buildings) < 300


def test_route_keeps_its_margin_by_exact_clearance(planned: tuple[dict, dict]) -> None:
    plan, _ = planned
    assert plan["status"] == "solved" and plan["margin_m"] == MARGIN
    w = load_world("helsinki")
    wps = np.array(plan["waypoints"])
    exact = w.route_clearance(wps)
    assert exact >= MARGIN and plan["min_clearance_m"] == pytest.approx(exact)
    # and by FCL on the extruded meshes of the buildings near the route
    near = [i for i, b in enumerate(w.buildings)
            if b.footprint.distance(LineString(wps[:, :2])) < 60]
    sub = w.subset(near)
    fcl = min(sub.segment_clearance_fcl(a, b) for a, b in zip(wps[:-1], wps[1:], strict=True))
    # (the building attaining the minimum is within 60 m of the route, so in the subset)
    assert fcl == pytest.approx(exact, abs=1e-6)


def test_route_geojson_lands_on_the_streets(planned: tuple[dict, dict]) -> None:
    plan, doc = planned
    f = doc["features"][0]
    ll = np.array(f["geometry"]["coordinates"])
    assert f["properties"]["status"] == "solved"
    assert f["properties"]["length_m"] == plan["length_m"]
    # back to metres with pyproj and nothing else: the frame's PROJ string
    fwd = Transformer.from_crs("EPSG:4326", f["properties"]["frame"]["proj"], always_xy=True)
    x, y = fwd.transform(ll[:, 0], ll[:, 1])
    np.testing.assert_allclose(np.column_stack([x, y, ll[:, 2]]), plan["waypoints"], atol=0.01)
    # take-off and landing are the two squares, in WGS84
    assert Point(ll[0][:2]).distance(Point(START_LL)) < 1e-6
    assert Point(ll[-1][:2]).distance(Point(GOAL_LL)) < 1e-6
    # on the ground at both ends, and those street points are outside every footprint by
    # more than the margin (the vertical legs rise there)
    assert ll[0][2] == 0 and ll[-1][2] == 0
    feet = _footprints()
    metres = [(n, shapely.transform(p, lambda c: np.column_stack(fwd.transform(c[:, 0],
                                                                             c[:, 1]))))
              for n, p in feet]
    tops = {b.name: b.top_m for b in load_world("helsinki").buildings}
    for end in (0, len(x) - 1):
        pt = Point(x[end], y[end])
        assert all(p.distance(pt) >= MARGIN for _, p in metres)
    # where the route is lower than a roof plus the margin, it stays beside that building
    for k in range(len(x) - 1):
        seg = LineString([(x[k], y[k]), (x[k + 1], y[k + 1])])
        zlow = min(ll[k][2], ll[k + 1][2])
        for name, p in metres:
            top = tops.get(name)
            if top is None or zlow >= top + MARGIN:
                continue
            assert np.hypot(p.distance(seg), max(0.0, zlow - top)) >= MARGIN - 1e-6, name


def test_simulate_flies_the_route(frame: tuple[str, str], tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["simulate", "--world", "helsinki", "--start", frame[0], "--goal", frame[1],
                 "--planner", "astar3d", "--margin", str(MARGIN), "--json",
                 "--out", str(tmp_path)]) == 0
    m = json.loads(capsys.readouterr().out)
    assert m["status"] == "landed" and m["min_clearance_m"] >= MARGIN
    assert m["landing_error_m"] < 0.5
