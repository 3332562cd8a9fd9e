"""GeoParquet in the Overture Maps buildings schema -> a georeferenced World (:mod:`._geo`).

The file's ``geo`` metadata (GeoParquet 1.x) names the geometry column (WKB) and its CRS,
which must be WGS84 longitude/latitude (Overture's ``OGC:CRS84``; absent means that too).
A file without ``geo`` metadata is read when it has a binary ``geometry`` column (WKB).

Columns of the Overture ``buildings`` theme, renamed to the OSM keys the height rules read
(:mod:`._tags`): ``height`` -> ``height``, ``min_height`` -> ``min_height``, ``num_floors``
-> ``building:levels``, ``min_floor`` -> ``building:min_level``; ``is_underground`` rows are
skipped (counted); ``class`` (or ``subtype``) becomes the ``building`` value. Rows of the
``building_part`` type (a non-null ``building_id`` column) are ``building:part`` outlines and
replace the building that contains them, as in OpenStreetMap. ``id`` names the building.
"""

from __future__ import annotations

from typing import Any

from ...errors import WorldError
from ...io.inputs import decode_text, parse_json, shown
from ...io.limits import check_memory
from ...io.schema import Anything, Map, Obj, Opt, Str, check_shape
from . import LoadOptions, Source
from ._geo import RawFeature, build_world, check_features
from ._input import read_input
from ._tags import Counters

#: Overture column -> OSM key.
COLUMNS = {"height": "height", "min_height": "min_height", "num_floors": "building:levels",
           "min_floor": "building:min_level", "is_underground": "is_underground",
           "roof_height": "roof:height"}
_WGS84_CODES = {("OGC", "CRS84"), ("EPSG", "4326"), ("OGC", "CRS84h")}
#: The ``geo`` metadata (GeoParquet 1.x), checked before any of it is used: a column spec
#: that is a number, or a document nested 100 000 deep, is one line.
_GEO = Obj({"primary_column": Str(max_chars=200), "columns": Map()})
_COLUMN = Obj({}, optional={"encoding": Str(max_chars=100), "crs": Opt(Anything())})
#: Memory (bytes) per byte of a table's uncompressed data while it is read and turned into
#: Python values (the Arrow table, then lists of Python objects of ~4 times its size).
_READ_FACTOR = 5


class GeoParquetLoader:
    """``*.parquet`` / ``*.geoparquet`` files -> :func:`load_geoparquet`."""

    name = "geoparquet"
    summary = "a GeoParquet file of buildings in the Overture schema (.parquet)"

    def matches(self, src: str) -> bool:
        """Whether ``src`` names a ``.parquet`` file."""
        return src.lower().endswith((".parquet", ".geoparquet"))

    def load(self, src: str, options: LoadOptions) -> Source:
        """The world of the GeoParquet buildings file ``src``."""
        return Source(load_geoparquet(src, options), None, src)


def _geometry_column(table: Any, src: str) -> str:
    meta = table.schema.metadata or {}
    geo = meta.get(b"geo")
    if geo is None:
        if "geometry" in table.column_names:
            return "geometry"
        raise WorldError(f"{src}: no geometry (no GeoParquet 'geo' metadata and no 'geometry' "
                         "column); expected GeoParquet with WKB geometries")
    where = f"{src}: GeoParquet 'geo' metadata"
    doc = check_shape(parse_json(decode_text(geo, where, error=WorldError), where,
                                 error=WorldError), _GEO, where, error=WorldError)
    col = doc["primary_column"]
    if col not in doc["columns"]:
        raise WorldError(f"{where}: primary_column {shown(col)} is not in 'columns'")
    spec = doc["columns"][col]
    check_shape({"columns": {col: spec}}, Obj({"columns": Obj({col: _COLUMN})}), where,
                error=WorldError)
    if col not in table.column_names:
        raise WorldError(f"{src}: GeoParquet primary geometry column {shown(col)} is missing")
    enc = spec.get("encoding", "WKB").upper()
    if enc != "WKB":
        raise WorldError(f"{src}: geometry encoding {shown(enc)} not supported; expected WKB")
    crs = spec.get("crs")
    if crs is not None:
        ident = crs.get("id") if isinstance(crs, dict) else None
        code = (str(ident.get("authority")), str(ident.get("code"))) if isinstance(
            ident, dict) else None
        if code not in _WGS84_CODES:
            name = crs.get("name", crs) if isinstance(crs, dict) else crs
            raise WorldError(f"{src}: geometry CRS {shown(name)} is not WGS84 "
                             "longitude/latitude (OGC:CRS84)")
    return str(col)


def load_geoparquet(src: str, options: LoadOptions | None = None) -> Any:
    """The World of an Overture buildings GeoParquet file (module docstring).

    Raises
    ------
    WorldError
        Not Parquet, no geometry column, an unsupported encoding or CRS, no buildings, a
        ``--bbox`` that misses the data; the message names the file.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq
    import shapely

    options = options or LoadOptions()
    raw = read_input(src, "a GeoParquet file", "GeoParquet file")
    def unreadable(exc: BaseException) -> WorldError:
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return WorldError(f"{src}: not a readable Parquet file ({msg[:200]})")

    try:
        meta = pq.ParquetFile(pa.BufferReader(raw)).metadata
        size = sum(meta.row_group(i).total_byte_size for i in range(meta.num_row_groups))
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise unreadable(exc) from None
    # Every row is a building or a part: counted, and the table's size estimated, from the
    # file's footer before it is read.
    check_features(meta.num_rows, src, options)
    check_memory(size * _READ_FACTOR, f"{src}: reading {meta.num_rows} rows of "
                 f"{size / 1e9:.1f} GB uncompressed", hint="load a smaller file")
    try:
        table = pq.read_table(pa.BufferReader(raw))
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise unreadable(exc) from None
    col = _geometry_column(table, src)
    wkb = table.column(col).to_pylist()
    counters = Counters()
    ok = [i for i, g in enumerate(wkb) if isinstance(g, bytes | bytearray)]
    counters.bump(counters.repairs, "features_without_geometry", len(wkb) - len(ok))
    try:
        # invalid WKB becomes None (counted below), without a warning line of its own
        geoms = shapely.from_wkb([bytes(wkb[i]) for i in ok], on_invalid="ignore")
    except Exception as exc:  # GEOS parse errors
        raise WorldError(f"{src}: column {col!r} is not WKB ({exc})") from None
    cols = {c: table.column(c).to_pylist() for c in table.column_names if c != col}
    ids = cols.get("id")
    parts = cols.get("building_id")
    klass = cols.get("class") or cols.get("subtype")
    features: list[RawFeature] = []
    for k, i in enumerate(ok):
        g = geoms[k]
        if g is None or g.is_empty:
            counters.bump(counters.repairs, "unreadable_geometry")
            continue
        tags: dict[str, Any] = {key: cols[c][i] for c, key in COLUMNS.items()
                                if c in cols and cols[c][i] is not None}
        if tags.get("is_underground") is True:
            tags["is_underground"] = "true"
        else:
            tags.pop("is_underground", None)
        part = parts is not None and parts[i] is not None
        tags["building:part" if part else "building"] = (
            str(klass[i]) if klass is not None and klass[i] else "yes")
        name = f"overture/{ids[i]}" if ids is not None and ids[i] is not None else f"row/{i}"
        features.append(RawFeature(name, tags, g, part=part))
    return build_world(features, src, options, counters, what="building")
