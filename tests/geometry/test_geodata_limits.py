"""Geodata metadata of the wrong type, size or nesting, and the building cap applied to
geodata as to every other source: one-line errors before any geometry is made."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import shapely

from utm_toolkit.errors import WorldError
from utm_toolkit.geometry.loaders import LoadOptions, _geo, load_world
from utm_toolkit.geometry.loaders._tags import parse_length, parse_levels
from utm_toolkit.geometry.loaders.geojson import load_geojson
from utm_toolkit.geometry.loaders.geoparquet import load_geoparquet
from utm_toolkit.geometry.loaders.osm import load_osm
from utm_toolkit.io.limits import MAX_BUILDINGS

from .osm_files import OsmXml

DEEP = "[" * 100_000 + "]" * 100_000


def _boxes(n: int, step: float = 2e-4) -> Any:
    """``n`` small boxes near (60 N, 25 E), 1000 to a row, ``step`` degrees apart."""
    k = np.arange(n)
    x0, y0 = 25.0 + (k % 1000) * step, 60.0 + (k // 1000) * step / 2
    return shapely.box(x0, y0, x0 + step / 3, y0 + step / 6)


def _one_line(exc: pytest.ExceptionInfo[BaseException], name: str) -> str:
    text = str(exc.value)
    assert "\n" not in text and len(text) < 400 and name in text, text
    return text


def _geojson(tmp_path: Path, doc: Any, name: str = "f.geojson") -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return p


FEATURE = {"type": "Feature", "properties": {"height": 12},
           "geometry": json.loads(shapely.to_geojson(_boxes(1)[0]))}


@pytest.mark.parametrize(("crs", "match"), [
    (7, "crs: expected a mapping"),
    ({"type": "name", "properties": 7}, "crs.properties: expected a mapping"),
    ({"type": "name", "properties": [1]}, "crs.properties: expected a mapping"),
    ({"type": "name", "properties": {"name": 4326}}, "crs.properties.name: expected a string"),
    ({"type": "name", "properties": {"name": "x" * 5000}},
     "crs.properties.name: expected a string"),
])
def test_a_geojson_crs_of_the_wrong_type_is_one_line(tmp_path: Path, crs: Any,
                                                     match: str) -> None:
    p = _geojson(tmp_path, {"type": "FeatureCollection", "crs": crs, "features": [FEATURE]})
    with pytest.raises(WorldError, match=match) as e:
        load_world(str(p))
    _one_line(e, "f.geojson")


def test_geojson_members_of_the_wrong_type(tmp_path: Path) -> None:
    for doc, match in (({"type": ["FeatureCollection"], "features": []}, "type: expected"),
                       ({"type": "x" * 10_000}, "type: expected a string"),
                       ({"type": "FeatureCollection", "features": 7}, "without a 'features'"),
                       ('{"type": "FeatureCollection", "crs": ' + DEEP + "}",
                        "nested deeper than 64")):
        with pytest.raises(WorldError, match=match) as e:
            load_world(str(_geojson(tmp_path, doc)))
        _one_line(e, "f.geojson")
    # features, properties and values of the wrong kind are skipped or counted, not fatal
    odd = [7, None, {"type": "Feature", "geometry": 5}, dict(FEATURE, properties=[1]),
           dict(FEATURE, properties={"height": 10 ** 400, "utm:kinds": 3, "@id": {"a": 1}}),
           FEATURE]
    w = load_world(str(_geojson(tmp_path, {"type": "FeatureCollection", "features": odd})))
    assert len(w.buildings) == 3
    assert w.report is not None and w.report.repairs["features_without_geometry"] == 3


def test_length_and_level_tags_beyond_float_range_are_not_numbers() -> None:
    assert parse_length(10 ** 400) is None and parse_levels(10 ** 400) is None
    assert parse_length(-(10 ** 400)) is None and parse_length(12) == 12.0


def _parquet(path: Path, geo: bytes | None, n: int = 1) -> Path:
    table = pa.table({"id": [f"b{i}" for i in range(n)],
                      "geometry": list(shapely.to_wkb(_boxes(n))), "height": [12.0] * n})
    if geo is not None:
        table = table.replace_schema_metadata({b"geo": geo})
    pq.write_table(table, path)
    return path


GOOD = {"version": "1.0.0", "primary_column": "geometry",
        "columns": {"geometry": {"encoding": "WKB"}}}


@pytest.mark.parametrize(("geo", "match"), [
    (json.dumps(dict(GOOD, columns={"geometry": 7})).encode(),
     "columns.geometry: expected a mapping"),
    (json.dumps(dict(GOOD, columns=[1])).encode(), "columns: expected a mapping"),
    (json.dumps(dict(GOOD, primary_column=["geometry"])).encode(),
     "primary_column: expected a string"),
    (json.dumps(dict(GOOD, primary_column="other")).encode(),
     "primary_column 'other' is not in 'columns'"),
    (json.dumps(dict(GOOD, columns={"geometry": {"encoding": 5}})).encode(),
     "encoding: expected a string"),
    (json.dumps({"columns": GOOD["columns"]}).encode(), "primary_column is missing"),
    (DEEP.encode(), "nested deeper than 64"),
    (b'{"primary_column": "geometry", "columns": {"geometry": ' + DEEP.encode() + b"}}",
     "nested deeper than 64"),
    (b"\xff\xfe{}", "UTF-16"),
    (b"{nope", "not valid JSON"),
])
def test_geoparquet_geo_metadata_of_the_wrong_shape_is_one_line(tmp_path: Path, geo: bytes,
                                                                match: str) -> None:
    p = _parquet(tmp_path / "g.parquet", geo)
    with pytest.raises(WorldError, match=match) as e:
        load_world(str(p))
    _one_line(e, "g.parquet")
    # the same file with good metadata loads
    assert len(load_world(str(_parquet(tmp_path / "ok.parquet",
                                       json.dumps(GOOD).encode()))).buildings) == 1


def test_a_geoparquet_file_of_more_buildings_than_a_world_may_have(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch
                                                                   ) -> None:
    """Counted from the file's footer, before the table is read (reading it is refused)."""
    p = _parquet(tmp_path / "many.parquet", None, MAX_BUILDINGS + 1)

    def no_read(*args: object, **kw: object) -> None:
        raise AssertionError("the table was read")

    with monkeypatch.context() as m:
        m.setattr(pq, "read_table", no_read)
        with pytest.raises(WorldError, match=f"more than {MAX_BUILDINGS} buildings and "
                                             "elements, the most a world may have") as e:
            load_geoparquet(str(p))
    _one_line(e, "many.parquet")
    # a --bbox around a few of them loads those
    w = load_geoparquet(str(p), LoadOptions(bbox="25.0,60.0,25.001,60.0001"))
    assert 0 < len(w.buildings) <= 10


def test_the_building_cap_holds_for_every_geodata_loader(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    """The cap is MAX_BUILDINGS (200 000); here it is 50, so the files stay small. Without a
    box every feature read counts (the OpenStreetMap reader stops reading), with one only
    those inside it do."""
    monkeypatch.setattr(_geo, "MAX_BUILDINGS", 50)
    gj = _geojson(tmp_path, {"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": json.loads(shapely.to_geojson(b))}
        for b in _boxes(60)]})
    xml = OsmXml()
    for i in range(5000):  # more than the reader reads between two counts
        xml.node(3.0 * (i % 100), 3.0 * (i // 100), building="yes")
    osm = xml.write(tmp_path / "many.osm")
    pqf = _parquet(tmp_path / "many.parquet", None, 60)
    for load, path in ((load_geojson, gj), (load_osm, osm), (load_geoparquet, pqf)):
        with pytest.raises(WorldError, match="more than 50 buildings and elements, the most "
                                             "a world may have; load part of it with --bbox"):
            load(str(path))
    for load, path, box in ((load_geojson, gj, "25.0,60.0,25.001,60.0001"),
                            (load_geoparquet, pqf, "25.0,60.0,25.001,60.0001"),
                            (load_osm, osm, "25.0,60.0,25.0002,60.0001")):
        assert len(load(str(path), LoadOptions(bbox=box)).buildings) <= 50
        with pytest.raises(WorldError, match="more than 50 buildings and elements inside "
                                             "--bbox"):
            load(str(path), LoadOptions(bbox="24.9,59.9,25.5,60.5"))
