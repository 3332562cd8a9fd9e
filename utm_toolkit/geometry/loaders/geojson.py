"""GeoJSON footprints -> a georeferenced World (:mod:`._geo`).

RFC 7946 GeoJSON: a FeatureCollection, a Feature or a bare geometry, coordinates WGS84
``[lon, lat]``. Properties are read as OSM tags (what osmtogeojson and Overpass exports
write: ``building``, ``height``, ``building:levels``, ``aeroway``, ...); Overture's property
names (``num_floors``, ``min_floor``) are renamed to the OSM keys. A (Multi)Polygon feature
that no regulation rule names is a building, even without a ``building`` property (most
footprint datasets have none). Points and lines count only where a rule names them (a
power line, a helipad). ``utm:kinds`` / ``utm:zone`` properties (written by ``utm world
export --geojson``) give an element's kinds directly (its polygon is then taken as it is), so
an exported world loads back the same.
"""

from __future__ import annotations

from typing import Any

from ...errors import WorldError
from ...io.inputs import decode_text, parse_json, shown
from ...io.schema import Obj, Opt, Str, check_shape
from . import LoadOptions, Source
from ._geo import RawFeature, build_world, check_features
from ._input import read_input
from ._tags import Counters, match_element

#: Property names of other schemas -> OSM keys.
RENAME = {"num_floors": "building:levels", "min_floor": "building:min_level",
          "levels": "building:levels"}
_WGS84 = ("urn:ogc:def:crs:OGC:1.3:CRS84", "urn:ogc:def:crs:OGC::CRS84", "EPSG:4326",
          "urn:ogc:def:crs:EPSG::4326", "OGC:CRS84")
#: The members of the document read before its features: checked before any is used (a
#: ``crs`` whose ``properties`` is a number is one line, not an AttributeError).
_DOCUMENT = Obj({"type": Str(max_chars=100)}, optional={
    "crs": Opt(Obj({}, optional={"properties": Opt(Obj({}, optional={
        "name": Str(max_chars=1000)}))}))})
_POLYGONAL = ("Polygon", "MultiPolygon")


class GeoJsonLoader:
    """``*.geojson`` / ``*.geo.json`` files -> :func:`load_geojson`."""

    name = "geojson"
    summary = "a GeoJSON file of building footprints (.geojson)"

    def matches(self, src: str) -> bool:
        """Whether ``src`` names a ``.geojson`` file."""
        return src.lower().endswith((".geojson", ".geo.json"))

    def load(self, src: str, options: LoadOptions) -> Source:
        """The world of the GeoJSON footprints file ``src``."""
        return Source(load_geojson(src, options), None, src)


def load_geojson(src: str, options: LoadOptions | None = None) -> Any:
    """The World of a GeoJSON file (module docstring).

    Raises
    ------
    WorldError
        Unreadable or malformed JSON, not GeoJSON, a non-WGS84 ``crs``, no polygon
        features, a ``--bbox`` that misses the data; the message names the file.
    """
    raw = read_input(src, "a GeoJSON file", "GeoJSON file")
    # GeoJSON is UTF-8 (RFC 7946); nesting is bounded (a polygon's coordinates are 4 deep).
    doc = parse_json(decode_text(raw, src, error=WorldError), src, error=WorldError)
    options = options or LoadOptions()
    counters = Counters()
    features = _features(doc, src, counters, options)
    if not any(f.geom.geom_type in ("Polygon", "MultiPolygon") for f in features):
        raise WorldError(f"{src}: no Polygon or MultiPolygon features (building footprints "
                         "were expected)")
    return build_world(features, src, options, counters, what="building footprint")


def _features(doc: Any, src: str, counters: Counters, options: LoadOptions
              ) -> list[RawFeature]:
    import numpy as np
    import shapely
    import shapely.geometry

    if not isinstance(doc, dict) or "type" not in doc:
        raise WorldError(f"{src}: not GeoJSON (expected an object with a 'type')")
    check_shape({k: doc[k] for k in ("type", "crs") if k in doc}, _DOCUMENT, src,
                error=WorldError)
    crs = doc.get("crs")
    if crs is not None:
        name = (crs.get("properties") or {}).get("name", "")
        if name and name not in _WGS84:
            raise WorldError(f"{src}: crs {shown(name)} is not WGS84 longitude/latitude "
                             "(RFC 7946 GeoJSON is EPSG:4326)")
    t = doc["type"]
    if t == "FeatureCollection":
        items = doc.get("features")
        if not isinstance(items, list):
            raise WorldError(f"{src}: FeatureCollection without a 'features' list")
    elif t == "Feature":
        items = [doc]
    elif t in ("Polygon", "MultiPolygon", "Point", "LineString", "MultiLineString",
               "GeometryCollection", "MultiPoint"):
        items = [{"type": "Feature", "geometry": doc, "properties": {}}]
    else:
        raise WorldError(f"{src}: GeoJSON type {shown(t)}; expected FeatureCollection, "
                         "Feature or a geometry")
    # Counted before any geometry is made: each polygon is a building (or an element).
    check_features(len(items) if options.bbox is not None else sum(
        1 for it in items if isinstance(it, dict) and isinstance(it.get("geometry"), dict)
        and it["geometry"].get("type") in _POLYGONAL), src, options)
    out: list[RawFeature] = []
    for k, item in enumerate(items):
        if not isinstance(item, dict) or not isinstance(item.get("geometry"), dict):
            counters.bump(counters.repairs, "features_without_geometry")
            continue
        try:
            geom = shapely.geometry.shape(item["geometry"])
            finite = bool(np.isfinite(shapely.get_coordinates(geom)).all())
        except Exception:  # shapely raises several types for malformed coordinates
            finite = False
        if not finite:
            counters.bump(counters.repairs, "unreadable_geometry")
            continue
        props = item.get("properties") or {}
        if not isinstance(props, dict):
            props = {}
        tags = {RENAME.get(str(key), str(key)): v for key, v in props.items()
                if v is not None and not isinstance(v, dict | list)}
        ident = props.get("@id", item.get("id", props.get("id", k)))
        ref = str(ident) if "/" in str(ident) else f"feature/{ident}"
        kinds = props.get("utm:kinds")
        given = (tuple(kinds) if isinstance(kinds, list) and kinds
                 and all(isinstance(x, str) for x in kinds) else None)
        for part in _split(geom):
            gt = part.geom_type
            if given is None and gt in ("Polygon", "MultiPolygon") and \
                    match_element(tags) is None and "building" not in tags \
                    and "building:part" not in tags:
                tags = {**tags, "building": "yes"}
            out.append(RawFeature(ref, tags, part, kinds=given,
                                  zone=bool(props.get("utm:zone", False))))
    return out


def _split(geom: Any) -> list[Any]:
    """Features of a geometry: collections are split, multi-points too."""
    gt = geom.geom_type
    if gt == "GeometryCollection":
        return [p for g in geom.geoms for p in _split(g)]
    if gt == "MultiPoint":
        return list(geom.geoms)
    if gt == "MultiLineString":
        return list(geom.geoms)
    return [] if geom.is_empty else [geom]

