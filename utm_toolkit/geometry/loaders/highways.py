"""The streets of an OpenStreetMap source: its ``highway`` ways, for the air-route network.

Read with pyosmium, like the buildings (:mod:`.osm`): the ways tagged ``highway`` with one
of :data:`STREETS` (the roads a city's traffic uses, pedestrian streets included; footways,
paths, steps and cycleways are not streets), node locations cached in C++, the tag filter
run there too. Tunnels and other underground ways are skipped (a drone cannot follow
them), so are areas (``area=yes``: a square mapped as a closed way is not a street). A way
clipped by the extract keeps the runs of nodes the extract has, each run a way of its own.
The count of ways and nodes is bounded before anything is built.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ResourceError, WorldError
from ...io.limits import MAX_GEODATA_FEATURES
from ._input import read_input
from ._tags import underground

#: ``highway`` values read as streets.
STREETS = ("motorway", "trunk", "primary", "secondary", "tertiary", "unclassified",
           "residential", "living_street", "pedestrian", "service", "road",
           "motorway_link", "trunk_link", "primary_link", "secondary_link", "tertiary_link")
#: At most this many street nodes are read (a street map this large needs a --bbox).
MAX_STREET_NODES = 4 * MAX_GEODATA_FEATURES


@dataclass(frozen=True, eq=False)
class StreetWay:
    """One street polyline as read: ``ref`` (``way/123``), its ``highway`` value, the OSM
    node ids (n,) and their WGS84 ``lon``/``lat`` (n,) degrees, n >= 2."""

    ref: str
    highway: str
    node_ids: np.ndarray
    lon: np.ndarray
    lat: np.ndarray


def osm_path(src: str) -> str | None:
    """The OpenStreetMap file behind a world source (a shipped city's name or a
    ``.osm.pbf``/``.osm`` path), or None for any other source."""
    from .osm import CITIES, _format, city_path

    s = str(src).strip()
    if s.lower() in CITIES:
        return str(city_path(s))
    return s if _format(s) is not None else None


def read_streets(src: str, types: tuple[str, ...] = STREETS) -> list[StreetWay]:
    """The street ways of an OpenStreetMap file or shipped city.

    Raises
    ------
    WorldError
        A source that is not OpenStreetMap data, an unreadable or corrupt file, one with no
        street (the message names the file and the ``highway`` values looked for).
    ResourceError
        More than :data:`MAX_STREET_NODES` street nodes.
    """
    path = osm_path(src)
    if path is None:
        raise WorldError(f"{src}: no streets to read (streets come from OpenStreetMap data: "
                         "an .osm.pbf/.osm file or a shipped city)")
    from .osm import _format

    fmt = _format(path) or "pbf"
    data = read_input(path, "an OpenStreetMap .osm.pbf/.osm file", "OpenStreetMap file")
    try:
        ways = _read(data, fmt, frozenset(types), src)
    except (WorldError, ResourceError):
        raise
    except Exception as exc:  # libosmium reports corrupt data as RuntimeError & co
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise WorldError(f"{src}: not a readable OpenStreetMap {fmt} file ({msg})") from None
    if not ways:
        raise WorldError(f"{src}: no street (no way tagged highway="
                         f"{'|'.join(types[:6])}|...)")
    return ways


def _read(data: bytes, fmt: str, types: frozenset[str], src: str) -> list[StreetWay]:
    import osmium

    out: list[StreetWay] = []
    n_nodes = 0
    proc = (osmium.FileProcessor(osmium.io.FileBuffer(data, fmt),
                                 osmium.osm.NODE | osmium.osm.WAY)
            .with_locations().with_filter(osmium.filter.KeyFilter("highway")))
    for item in proc:
        o: Any = item  # pyosmium's object union: only ways get past the next line
        if not o.is_way():
            continue
        tags = {t.k: t.v for t in o.tags}
        hw = str(tags.get("highway", "")).strip().lower()
        if hw not in types or str(tags.get("area", "")).lower() == "yes" or underground(tags):
            continue
        ids, lon, lat, ok = [], [], [], []
        for nd in o.nodes:
            loc = nd.location
            valid = loc.valid()
            ids.append(nd.ref)
            lon.append(loc.lon if valid else 0.0)
            lat.append(loc.lat if valid else 0.0)
            ok.append(valid)
        n_nodes += len(ids)
        if n_nodes > MAX_STREET_NODES:
            raise ResourceError(f"{src}: more than {MAX_STREET_NODES} street nodes; cut the "
                                "extract to the area first (osmium extract --bbox)")
        good = np.asarray(ok, bool)
        ref = f"way/{o.id}"
        # a way clipped by the extract: each run of located nodes is a street of its own
        edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2], strict=True):
            if b - a >= 2:
                out.append(StreetWay(ref, hw, np.asarray(ids[a:b], np.int64),
                                     np.asarray(lon[a:b], float), np.asarray(lat[a:b], float)))
    return out
