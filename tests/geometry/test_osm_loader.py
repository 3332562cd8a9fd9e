"""The OpenStreetMap loader on small files made for each rule: heights and units, parts,
multipolygons with holes, repairs, regulation tags, --bbox, and every kind of bad input."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from shapely.geometry import Point

from utm_toolkit.errors import WorldError
from utm_toolkit.geometry.clearance import ClearanceModel
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.loaders._tags import parse_length, parse_levels
from utm_toolkit.geometry.loaders.osm import city_path

from .osm_files import OsmXml, rect


def _by_name(w: Any) -> dict[str, Any]:
    return {b.name: b for b in (*w.buildings, *w.zones)}


@pytest.mark.parametrize(("text", "metres"), [
    ("12", 12.0), ("12.5 m", 12.5), ("12,5", 12.5), ("7m", 7.0), ("40'", 40 * 0.3048),
    ("40 ft", 40 * 0.3048), ("12'6\"", 12 * 0.3048 + 6 * 0.0254), (" 3 metres", 3.0),
    ("tall", None), ("12;15", None), ("-3", None), ("1e9", None), ("nan", None), ("", None),
    ("5000", None)])
def test_length_values_parse_with_units(text: str, metres: float | None) -> None:
    got = parse_length(text)
    assert got == (None if metres is None else pytest.approx(metres))


def test_levels_parse() -> None:
    assert parse_levels("4") == 4 and parse_levels("2.5") == 2.5
    assert parse_levels("3;4") is None and parse_levels("-1") is None


def test_heights_from_tags_levels_and_defaults_are_counted(tmp_path: Path) -> None:
    o = OsmXml()
    o.way(rect(0, 0, 10, 10), tags={"building": "yes", "height": "12 m"})
    o.way(rect(20, 0, 30, 10), tags={"building": "yes", "height": "40'"})
    o.way(rect(40, 0, 50, 10), tags={"building": "yes", "building:levels": "4",
                                      "roof:levels": "1"})
    o.way(rect(60, 0, 70, 10), tags={"building": "yes", "height": "tall",
                                      "building:levels": "3;4"})
    o.way(rect(80, 0, 90, 10), tags={"building": "yes", "height": "30", "min_height": "12"})
    o.way(rect(100, 0, 110, 10), tags={"building": "yes", "building:min_level": "2",
                                        "building:levels": "5"})
    o.way(rect(120, 0, 130, 10), tags={"building": "yes", "height": "10", "min_height": "15"})
    w = load_world(str(o.write(tmp_path / "h.osm")), level_height_m=3.5, default_height_m=25)
    b = sorted(w.buildings, key=lambda x: x.bounds[0][0])
    tops = [x.top_m for x in b]
    bases = [x.base_m for x in b]
    assert tops == pytest.approx([12, 12.192, 17.5, 25, 30, 17.5, 10])
    assert bases == pytest.approx([0, 0, 0, 0, 12, 7, 0])
    assert [x.height_source for x in b] == ["tag", "tag", "levels", "default", "tag", "levels",
                                            "tag"]
    r = w.report
    assert r is not None and dict(r.invalid_values) == {"height": 1, "building:levels": 1}
    assert r.defaults["height"] == 1 and r.repairs["inconsistent_heights"] == 1
    assert (r.level_height_m, r.default_height_m) == (3.5, 25)
    assert dict(w.info().height_sources) == {"tag": 4, "levels": 2, "default": 1}


def test_parts_replace_the_outline_and_the_rest_keeps_its_heights(tmp_path: Path) -> None:
    o = OsmXml()
    o.way(rect(0, 0, 40, 20), tags={"building": "yes", "height": "10"})
    o.way(rect(0, 0, 20, 20), tags={"building:part": "yes", "height": "50"})
    o.way(rect(20, 0, 30, 20), tags={"building:part": "yes", "building:levels": "6",
                                      "building:min_level": "2"})
    w = load_world(str(o.write(tmp_path / "p.osm")))
    assert w.report is not None
    assert w.report.replaced_by_parts == 1 and w.report.remainders == 1
    tops = sorted((round(b.footprint.area), b.base_m, b.top_m) for b in w.buildings)
    # the two parts with their own heights, and the uncovered 10 x 20 m with the outline's
    assert [t[0] for t in tops] == pytest.approx([200, 200, 400], rel=2e-3)
    assert sorted((t[1], t[2]) for t in tops) == [(0, 10), (0, 50), (6, 18)]
    assert w.report.features == {"buildings": 1, "building_parts": 2}


def test_multipolygon_holes_and_repairs(tmp_path: Path) -> None:
    o = OsmXml()
    outer = o.way(rect(0, 0, 40, 40), closed=True)
    inner = o.way(rect(15, 15, 25, 25), closed=True)
    o.relation([(outer, "outer"), (inner, "inner")], {"type": "multipolygon",
                                                       "building": "yes", "height": "20"})
    # a bow-tie (self-intersecting) ring, an unclosed ring, a 2-node "building"
    o.way([(100, 0), (120, 20), (120, 0), (100, 20)], tags={"building": "yes"})
    o.way(rect(200, 0, 210, 10), closed=False, tags={"building": "yes"})
    o.way([(300, 0), (305, 0)], closed=False, tags={"building": "yes"})
    w = load_world(str(o.write(tmp_path / "m.osm")))
    r = w.report
    assert r is not None
    assert r.repairs["invalid_geometry"] == 1 and r.repairs["unclosed_rings"] == 1
    assert r.repairs["degenerate"] == 1
    court = next(b for b in w.buildings if b.name.startswith("relation/"))
    assert len(court.footprint.interiors) == 1
    # the courtyard is open: a point in it is 5 m from the walls, outside the prism
    c = np.asarray(court.footprint.interiors[0].centroid.coords[0])
    assert w.distance([[c[0], c[1], 10]])[0] == pytest.approx(5.0, abs=0.05)
    bowtie = [b for b in w.buildings if b.name.startswith("way/") and b.footprint.area > 150]
    assert len(bowtie) == 1 and bowtie[0].footprint.is_valid  # repaired into two triangles
    assert len(w.buildings) == 3  # court, bow-tie, closed ring; the 2-node way is counted


def test_regulation_tags_become_kinds_zones_and_obstacles(tmp_path: Path) -> None:
    o = OsmXml()
    o.way(rect(0, 0, 30, 30), tags={"building": "yes", "height": "70"})
    o.node(15, 15, aeroway="helipad")  # on a 70 m roof: elevated
    o.node(200, 200, aeroway="helipad")  # on the ground
    o.way(rect(300, 0, 400, 100), tags={"landuse": "military"})
    o.way(rect(0, 300, 100, 400), tags={"landuse": "residential"})
    o.way([(500, 0), (500, 400)], closed=False, tags={"power": "line"})
    o.way([(600, 0), (600, 400)], closed=False, tags={"railway": "rail", "highspeed": "yes"})
    o.way([(650, 0), (650, 400)], closed=False, tags={"railway": "rail", "tunnel": "yes"})
    o.node(700, 50, man_made="mast", height="45")
    o.way(rect(800, 0, 830, 20), tags={"amenity": "fuel"})
    o.way([(0, -50), (400, -50)], closed=False, tags={"highway": "primary"})
    w = load_world(str(o.write(tmp_path / "r.osm")))
    kinds = w.info().to_json()["regulation_kinds"]
    zones = {z.kind for z in w.zones}
    assert {"helipad", "helipad_elevated", "military", "populated_area", "petrol_station",
            "road"} == zones
    phys = {b.kind for b in w.buildings}
    assert phys == {"building", "powerline", "high_speed_railway", "tower"}
    assert kinds["railway"] == 1  # the tunnel is skipped (and counted)
    assert w.report is not None and w.report.repairs["underground_skipped"] == 1
    mast = next(b for b in w.buildings if b.kind == "tower")
    assert mast.top_m == 45 and mast.footprint.area == pytest.approx(np.pi, rel=0.1)
    line = next(b for b in w.buildings if b.kind == "powerline")
    assert line.top_m == 30 and set(line.kinds) >= {"powerline", "power_grid", "structure"}
    # 5 m half-width, square-capped: 10 m wide, 410 m long (about: 60 N degrees)
    assert line.footprint.area == pytest.approx(10 * 410, rel=0.02)


def test_brazil_makes_populated_areas_no_fly_and_china_keeps_1km_from_military(
        tmp_path: Path) -> None:
    o = OsmXml()
    o.way(rect(0, 0, 20, 20), tags={"building": "yes", "height": "15"})
    o.way(rect(100, 0, 200, 100), tags={"landuse": "residential"})
    o.way(rect(2000, 0, 2100, 100), tags={"landuse": "military"})
    w = load_world(str(o.write(tmp_path / "z.osm")))
    res = next(z for z in w.zones if z.kind == "populated_area")
    cx, cy = res.footprint.centroid.coords[0]
    over = [[cx, cy - 200, 60], [cx, cy + 200, 60]]  # crosses the residential area at 60 m
    # no regulation: zones are not obstacles, overflying is fine
    assert ClearanceModel.for_world(w, 5.0).keeps_margin(over)
    brazil = ClearanceModel.for_world(w, 5.0, "brazil")
    assert brazil.zones and not brazil.uniform
    assert not brazil.keeps_margin(over)
    v = brazil.certify(over).worst
    assert v is not None and v.kind == "populated_area" and v.no_fly
    # the building keeps Brazil's 30 m
    assert brazil.margins[0] == 30
    china = ClearanceModel.for_world(w, 0.0, "china")
    mil = next(z for z in w.zones if z.kind == "military")
    mx, my = mil.footprint.centroid.coords[0]
    assert china.zone_margins.max() == 1000
    # east of the military area (the building's 1 km is to the west): 50 m from its edge
    # plus 960 m is inside its 1 km, 1.1 km outside
    assert not china.keeps_margin([[mx + 50 + 960, my, 50], [mx + 50 + 960, my + 10, 50]])
    assert china.keeps_margin([[mx + 50 + 1100, my, 50], [mx + 50 + 1100, my + 10, 50]])


def test_bbox_clips_and_sets_the_frame(tmp_path: Path) -> None:
    o = OsmXml()
    o.way(rect(0, 0, 20, 20), tags={"building": "yes"})
    o.way(rect(100, 0, 140, 20), tags={"building": "yes"})
    o.way(rect(400, 0, 420, 20), tags={"building": "yes"})
    p = o.write(tmp_path / "b.osm")
    lon0, lat0 = OsmXml.lonlat(-10, -10)
    lon1, lat1 = OsmXml.lonlat(120, 30)
    w = load_world(str(p), bbox=(lon0, lat0, lon1, lat1))
    assert w.report is not None
    assert w.report.repairs["clipped_to_bbox"] == 1 and w.report.repairs["outside_bbox"] == 1
    assert len(w.buildings) == 2
    g = w.georef
    assert g is not None
    assert g.origin_lat == pytest.approx((lat0 + lat1) / 2)
    assert g.origin_lon == pytest.approx((lon0 + lon1) / 2)
    # the cut building ends at the box's east edge; the world's bounds are the box
    x1, _ = g.to_local(lon1, (lat0 + lat1) / 2)
    cut = max(w.buildings, key=lambda b: b.bounds[1][0])
    assert cut.bounds[1][0] == pytest.approx(float(x1), abs=0.01)
    assert w.bounds[3] == pytest.approx(float(x1), abs=0.5)
    with pytest.raises(WorldError, match=r"--bbox .* does not overlap the data"):
        load_world(str(p), bbox=(10.0, 10.0, 10.1, 10.1))
    # inside the data's extent, between the buildings: nothing to load
    gap0, gap1 = OsmXml.lonlat(200, 0), OsmXml.lonlat(300, 20)
    with pytest.raises(WorldError, match="no feature tagged building or building:part inside"):
        load_world(str(p), bbox=(*gap0, *gap1))


def test_bad_input_gives_one_line_errors(tmp_path: Path) -> None:
    pbf = city_path("helsinki").read_bytes()
    cases = {
        "corrupt.osm.pbf": b"\x00\x00\x00\x0dnot a pbf at all" * 50,
        "truncated.osm.pbf": pbf[: len(pbf) // 2],
        "empty.osm.pbf": b"",
        "broken.osm": b"<osm><node id='1' lat='1' lon=",
    }
    for name, data in cases.items():
        p = tmp_path / name
        p.write_bytes(data)
        with pytest.raises(WorldError) as e:
            load_world(str(p))
        msg = str(e.value)
        assert "\n" not in msg and name in msg, msg
    o = OsmXml()
    o.way([(0, 0), (100, 0)], closed=False, tags={"highway": "primary"})
    with pytest.raises(WorldError, match="no feature tagged building"):
        load_world(str(o.write(tmp_path / "roads.osm")))
    with pytest.raises(WorldError, match="no such file"):
        load_world(str(tmp_path / "missing.osm.pbf"))


def test_the_shipped_city_loads_by_name_and_path() -> None:
    a = load_world("helsinki")
    b = load_world(str(city_path("Helsinki")))
    assert len(a.buildings) == len(b.buildings) > 700
    assert (city_path("helsinki").parent / "ATTRIBUTION.md").read_text().count("ODbL") >= 2
    assert a.georef is not None
    # the railway station's clock tower (a building:part, man_made=tower, height 48.5 m)
    x, y = a.georef.to_local(24.94239, 60.17105)
    near = [b for b in a.buildings if b.footprint.distance(Point(float(x), float(y))) < 5]
    tower = max(near, key=lambda b: b.top_m)
    assert tower.top_m == pytest.approx(48.5) and tower.kinds == ("building", "tower",
                                                                  "structure")
