"""GeoJSON and Overture GeoParquet footprints, the georeference, and their bad inputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import shapely
from pyproj import Geod

from utm_toolkit.errors import InputError, WorldError
from utm_toolkit.geometry.georef import Georef, parse_bbox
from utm_toolkit.geometry.loaders import load_world

from .osm_files import OsmXml, rect


def _ring(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    pts = [OsmXml.lonlat(x, y) for x, y in rect(x0, y0, x1, y1)]
    return [list(p) for p in [*pts, pts[0]]]


def test_georef_round_trip_and_true_distances() -> None:
    g = Georef.centred(60.1716, 24.9443)
    assert np.allclose(g.to_local(24.9443, 60.1716), (0, 0), atol=1e-9)
    rng = np.random.default_rng(0)
    lon = 24.9443 + rng.uniform(-0.02, 0.02, 200)
    lat = 60.1716 + rng.uniform(-0.01, 0.01, 200)
    x, y = g.to_local(lon, lat)
    lon2, lat2 = g.to_wgs84(x, y)
    assert np.abs(lon2 - lon).max() < 1e-11 and np.abs(lat2 - lat).max() < 1e-11
    # planar distances in the frame are true (geodesic) distances to 1e-5 within ~1.5 km
    geod = Geod(ellps="WGS84")
    _, _, d = geod.inv(np.full(200, 24.9443), np.full(200, 60.1716), lon, lat)
    assert np.allclose(np.hypot(x, y), d, rtol=1e-5)
    # north is +y, east is +x
    assert g.to_local(24.9443, 60.18)[1] > 0 and g.to_local(24.95, 60.1716)[0] > 0
    with pytest.raises(InputError, match="LON_MIN,LAT_MIN,LON_MAX,LAT_MAX"):
        parse_bbox("24.9,60.1,24.8")
    with pytest.raises(InputError, match="LON_MIN < LON_MAX"):
        parse_bbox("24.9,60.1,24.8,60.2")


def test_geojson_footprints_heights_and_kinds(tmp_path: Path) -> None:
    doc = {"type": "FeatureCollection", "features": [
        {"type": "Feature", "id": 1, "properties": {"height": 18.5},
         "geometry": {"type": "Polygon", "coordinates": [_ring(0, 0, 20, 10)]}},
        {"type": "Feature", "properties": {"building": "yes", "num_floors": 4, "min_floor": 1},
         "geometry": {"type": "MultiPolygon", "coordinates": [[_ring(30, 0, 40, 10)],
                                                              [_ring(50, 0, 60, 10)]]}},
        {"type": "Feature", "properties": {"power": "line"},
         "geometry": {"type": "LineString",
                      "coordinates": [list(OsmXml.lonlat(0, 50)), list(OsmXml.lonlat(60, 50))]}},
        {"type": "Feature", "properties": {"aeroway": "helipad"},
         "geometry": {"type": "Point", "coordinates": list(OsmXml.lonlat(100, 100))}},
        {"type": "Feature", "properties": {"name": "a bench"},
         "geometry": {"type": "Point", "coordinates": list(OsmXml.lonlat(5, 5))}},
    ]}
    p = tmp_path / "city.geojson"
    p.write_text(json.dumps(doc))
    w = load_world(str(p))
    blds = sorted((b for b in w.buildings if b.kind == "building"), key=lambda b: b.bounds[0][0])
    assert [b.top_m for b in blds] == [18.5, 12.0]
    assert blds[1].base_m == 3.0 and len(blds[1].footprint.geoms) == 2
    assert blds[0].footprint.area == pytest.approx(200, rel=1e-4)
    assert {b.kind for b in w.buildings} == {"building", "powerline"}
    assert [z.kind for z in w.zones] == ["helipad"]
    assert w.report is not None and w.report.features["ignored"] == 1
    assert dict(w.info().height_sources) == {"tag": 1, "levels": 1, "default": 0}


@pytest.mark.parametrize(("text", "match"), [
    ("{not json", "not valid JSON"),
    ('{"type": "FeatureCollection", "features": []}', "no Polygon or MultiPolygon"),
    ('{"type": "Feature", "properties": {}, "geometry": {"type": "Point", "coordinates": '
     "[25, 60]}}", "no Polygon or MultiPolygon"),
    ('{"type": "Topology"}', "GeoJSON type 'Topology'"),
    ('[1, 2]', "not GeoJSON"),
    ('{"type": "FeatureCollection", "crs": {"type": "name", "properties": {"name": '
     '"EPSG:3067"}}, "features": []}', "not WGS84"),
    ('{"type": "Polygon", "coordinates": [[[385000, 6672000], [385100, 6672000], '
     "[385100, 6672100], [385000, 6672000]]]}", "expected WGS84 longitude/latitude"),
    ('{"type": "Polygon", "coordinates": [[[NaN, 60], [25, 60], [25, 60.1], [NaN, 60]]]}',
     "no Polygon or MultiPolygon"),
])
def test_bad_geojson_is_one_line(tmp_path: Path, text: str, match: str) -> None:
    p = tmp_path / "bad.geojson"
    p.write_text(text)
    with pytest.raises(WorldError, match=match) as e:
        load_world(str(p))
    assert "\n" not in str(e.value) and "bad.geojson" in str(e.value)


def _overture(path: Path, rows: list[dict], geo: bool = True, geometry: bool = True) -> Path:
    cols: dict[str, list] = {k: [r.get(k) for r in rows] for k in
                             {k for r in rows for k in r if k != "geom"}}
    if geometry:
        cols["geometry"] = [shapely.to_wkb(r["geom"]) for r in rows]
    table = pa.table(cols)
    if geo and geometry:
        meta = {"version": "1.1.0", "primary_column": "geometry", "columns": {
            "geometry": {"encoding": "WKB", "geometry_types": ["Polygon", "MultiPolygon"],
                         "crs": {"id": {"authority": "OGC", "code": "CRS84"}}}}}
        table = table.replace_schema_metadata({b"geo": json.dumps(meta).encode()})
    pq.write_table(table, path)
    return path


def _poly(x0: float, y0: float, x1: float, y1: float) -> shapely.Polygon:
    return shapely.Polygon(_ring(x0, y0, x1, y1))


def test_overture_geoparquet_buildings_parts_and_underground(tmp_path: Path) -> None:
    rows = [
        {"id": "b1", "geom": _poly(0, 0, 30, 20), "height": 25.0, "class": "office"},
        {"id": "b2", "geom": _poly(40, 0, 50, 10), "num_floors": 3},
        {"id": "b3", "geom": _poly(60, 0, 70, 10), "is_underground": True},
        {"id": "p1", "geom": _poly(0, 0, 15, 20), "height": 60.0, "building_id": "b1"},
    ]
    w = load_world(str(_overture(tmp_path / "o.parquet", rows)))
    names = {b.name: b for b in w.buildings}
    assert set(names) == {"overture/p1", "overture/b1/rest0", "overture/b2"}
    assert names["overture/p1"].top_m == 60 and names["overture/b1/rest0"].top_m == 25
    assert names["overture/b2"].top_m == 9 and names["overture/b2"].height_source == "levels"
    assert w.report is not None and w.report.repairs["underground_skipped"] == 1
    assert w.report.replaced_by_parts == 1
    # without 'geo' metadata, a WKB 'geometry' column is read the same
    w2 = load_world(str(_overture(tmp_path / "plain.parquet", rows, geo=False)))
    assert len(w2.buildings) == 3


def test_bad_geoparquet_is_one_line(tmp_path: Path) -> None:
    rows = [{"id": "b1", "geom": _poly(0, 0, 30, 20), "height": 25.0}]
    nogeom = _overture(tmp_path / "nogeom.parquet", rows, geometry=False)
    with pytest.raises(WorldError, match="no geometry"):
        load_world(str(nogeom))
    junk = tmp_path / "junk.parquet"
    junk.write_bytes(b"PAR1 not really")
    with pytest.raises(WorldError, match="not a readable Parquet file"):
        load_world(str(junk))
    t = pq.read_table(_overture(tmp_path / "ok.parquet", rows))
    meta = json.loads(t.schema.metadata[b"geo"])
    meta["columns"]["geometry"]["crs"] = {"id": {"authority": "EPSG", "code": 3067},
                                          "name": "ETRS89 / TM35FIN(E,N)"}
    pq.write_table(t.replace_schema_metadata({b"geo": json.dumps(meta).encode()}),
                   tmp_path / "tm35.parquet")
    with pytest.raises(WorldError, match="not WGS84"):
        load_world(str(tmp_path / "tm35.parquet"))
    meta["columns"]["geometry"] = {"encoding": "point"}
    pq.write_table(t.replace_schema_metadata({b"geo": json.dumps(meta).encode()}),
                   tmp_path / "arrow.parquet")
    with pytest.raises(WorldError, match="encoding 'POINT' not supported"):
        load_world(str(tmp_path / "arrow.parquet"))
