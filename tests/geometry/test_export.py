"""Exports: OSM -> World -> SDF -> World gives the same buildings (to 1 mm), GeoJSON footprints
load back the same, GLB holds every building y-up; synthetic worlds have no WGS84 export."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import shapely
import trimesh

from utm_toolkit.errors import InputError
from utm_toolkit.geometry.building import Building
from utm_toolkit.geometry.export import (
    route_geojson,
    world_geojson,
    write_glb,
    write_sdf,
    write_world_geojson,
)
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.world import World


@pytest.fixture(scope="module")
def helsinki() -> World:
    return load_world("helsinki")


def _same_buildings(a: list[Building], b: list[Building], tol: float) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.name == y.name and x.kinds == y.kinds
        np.testing.assert_allclose(x.bounds, y.bounds, atol=tol)
        assert abs(x.base_m - y.base_m) <= tol and abs(x.top_m - y.top_m) <= tol
        # every vertex within tol of the other footprint's boundary, both ways
        assert shapely.hausdorff_distance(x.ground_shape(), y.ground_shape()) <= tol, x.name
        assert x.height_source == y.height_source


def test_osm_world_sdf_world_round_trip_to_a_millimetre(helsinki: World, tmp_path: Path) -> None:
    p = write_sdf(tmp_path / "helsinki.world", helsinki)
    back = load_world(str(p))
    _same_buildings(helsinki.buildings, back.buildings, 1e-3)
    _same_buildings(helsinki.zones, back.zones, 1e-3)
    assert back.bounds == pytest.approx(helsinki.bounds, abs=1e-9)
    assert back.levels == helsinki.levels
    assert back.georef is not None and helsinki.georef is not None
    assert back.georef.proj == helsinki.georef.proj
    assert back.georef.origin_lat == helsinki.georef.origin_lat
    # the courtyards survive as holes
    holes = sum(len(poly.interiors) for b in back.buildings for poly in
                getattr(b.footprint, "geoms", [b.footprint]))
    assert holes == sum(len(poly.interiors) for b in helsinki.buildings for poly in
                        getattr(b.footprint, "geoms", [b.footprint])) > 10
    # and distances agree: same world for the planners
    rng = np.random.default_rng(1)
    x0, y0, _, x1, y1, _ = helsinki.bounds
    P = np.column_stack([rng.uniform(x0, x1, 500), rng.uniform(y0, y1, 500),
                         rng.uniform(0, 60, 500)])
    np.testing.assert_allclose(back.distance(P), helsinki.distance(P), atol=1e-3)


def test_sdf_is_what_gazebo_reads(helsinki: World, tmp_path: Path) -> None:
    p = write_sdf(tmp_path / "h.world", helsinki)
    root = ET.parse(p).getroot()
    assert root.tag == "sdf" and root.get("version") == "1.7"
    world = root.find("world")
    assert world is not None
    sc = world.find("spherical_coordinates")
    assert sc is not None and sc.findtext("surface_model") == "EARTH_WGS84"
    assert float(sc.findtext("latitude_deg") or 0) == pytest.approx(60.1716, abs=1e-3)
    models = world.findall("model")
    assert len(models) == len(helsinki.buildings) + len(helsinki.zones)
    assert len({m.get("name") for m in models}) == len(models)  # unique names
    first = models[0]
    geo = first.find("link/collision/geometry")
    assert geo is not None
    pl = geo.findall("polyline")
    assert pl and all(len(x.findall("point")) >= 3 and x.find("height") is not None for x in pl)
    # zones are drawn but never collided with
    zone_models = [m for m in models if m.findtext("{urn:utm-toolkit:sdf:1}zone") == "true"]
    assert len(zone_models) == len(helsinki.zones)
    assert all(m.find("link/collision") is None and m.find("link/visual") is not None
               for m in zone_models)


def test_synthetic_worlds_round_trip_through_sdf_too(tmp_path: Path) -> None:
    w = load_world("city:3")
    tower = Building.prism("l", [(0, 0), (8, 0), (8, 3), (3, 3), (3, 9), (0, 9)], 30,
                           base=2.5)
    rot = Building.box("r", (4, 2, 6), (50, 50, 3), rpy=(0, 0, 0.4))
    cyl = Building.cylinder_building("c", 2.0, 10.0, (-50, 50, 5))
    w2 = World([*w.buildings, tower, rot, cyl], w.bounds, w.levels, "mixed")
    back = load_world(str(write_sdf(tmp_path / "mixed.sdf", w2)))
    assert back.georef is None
    _same_buildings(w2.buildings, back.buildings, 1e-6)
    assert back.buildings[-2].analytic_box and back.buildings[-1].is_cylinder


def test_geojson_export_loads_back_the_same_world(helsinki: World, tmp_path: Path) -> None:
    doc = world_geojson(helsinki)
    assert len(doc["features"]) == len(helsinki.buildings) + len(helsinki.zones)
    lon, lat = doc["features"][0]["geometry"]["coordinates"][0][0]
    assert 24.9 < lon < 25.0 and 60.1 < lat < 60.2
    assert "OpenStreetMap" in doc["properties"]["attribution"]
    back = load_world(str(write_world_geojson(tmp_path / "h.geojson", helsinki)))
    assert len(back.buildings) == len(helsinki.buildings)
    assert len(back.zones) == len(helsinki.zones)
    a = {b.name: b for b in helsinki.buildings}
    for b in back.buildings:
        ref = a[b.name]
        assert b.kinds == ref.kinds
        assert b.base_m == pytest.approx(ref.base_m) and b.top_m == pytest.approx(ref.top_m)
        # a frame centred on the exported data: the same shapes up to a shift below 1 m
        assert abs(b.footprint.area - ref.footprint.area) < 1e-3 * max(1.0, ref.footprint.area)


def test_glb_holds_every_building_y_up(helsinki: World, tmp_path: Path) -> None:
    p = write_glb(tmp_path / "h.glb", helsinki)
    scene: Any = trimesh.load(str(p))
    assert len(scene.geometry) == len(helsinki.buildings)
    lo, hi = scene.bounds
    # y is up: the tallest roof is the scene's top, the ground its bottom
    assert hi[1] == pytest.approx(max(b.top_m for b in helsinki.buildings), abs=1e-3)
    assert lo[1] == pytest.approx(0.0, abs=1e-3)
    # north (+y in the world) is -z in glTF
    assert -lo[2] == pytest.approx(max(b.bounds[1][1] for b in helsinki.buildings), abs=1e-3)


def test_synthetic_worlds_have_no_wgs84_export() -> None:
    w = load_world("city:1")
    with pytest.raises(InputError, match="no georeference"):
        world_geojson(w)


def test_route_geojson_keeps_the_plan_and_seven_decimals(helsinki: World) -> None:
    plan = {"planner": "x", "status": "solved", "length_m": 10.0, "time_ms": 1.0,
            "expansions": None, "waypoints": [[0.0, 0.0, 0.0], [0.0, 0.0, 55.0],
                                              [0.01, 0.0, 55.0]],
            "margin_m": 5.0, "min_clearance_m": 7.0}
    assert helsinki.georef is not None
    doc = route_geojson(plan, helsinki.georef)
    f = doc["features"][0]
    assert f["geometry"]["type"] == "LineString"
    (lon0, lat0, z0), _, (lon2, lat2, z2) = f["geometry"]["coordinates"]
    assert (lon0, lat0) == pytest.approx((helsinki.georef.origin_lon,
                                          helsinki.georef.origin_lat), abs=1e-12)
    # a 1 cm step east is resolved: more than 7 decimals of a degree
    assert lon2 - lon0 == pytest.approx(0.01 / (111_320 * np.cos(np.radians(60.17))), rel=1e-2)
    assert z2 == 55.0
    assert {k: f["properties"][k] for k in plan} == plan
