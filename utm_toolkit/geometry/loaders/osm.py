"""OpenStreetMap ``.osm.pbf`` / ``.osm`` files -> a georeferenced World (:mod:`._geo`).

Read with pyosmium (``osmium`` on PyPI: the Python binding of libosmium, the C++ library
behind osmium-tool and osm2pgsql, maintained by the OSM tooling community). It reads PBF and
XML (plain, ``.gz``, ``.bz2``) with the same API, from memory, in C++; node locations are
cached in C++ and the tag filter runs there too, so only the few thousand ways and nodes that
matter ever reach Python (reading the 24 000-node Helsinki extract takes ~0.15 s of CPU, about
half of it in libosmium's three passes over the file).

What is read:

- ways and multipolygon relations tagged ``building`` or ``building:part``, and those a
  regulation rule of :mod:`._tags` names (areas, lines); nodes a rule names (towers, masts,
  helipads, ...);
- relations are assembled here with shapely (outer and inner member ways merged into rings;
  an outer ring left open by a clipped extract is closed and counted, a relation with no
  outer way left is dropped and counted), not by libosmium's area assembler, which drops
  invalid polygons silently instead of letting them be repaired and counted;
- ways whose nodes are missing from the extract (clipped at its edge) keep the nodes that
  are there (counted as ``incomplete_ways``; with fewer than 3 left they are dropped and
  counted as ``incomplete_dropped``).

Cities shipped with the package load by name (:data:`CITIES`, e.g. ``helsinki``); their data
is OpenStreetMap's, under the ODbL (``data/cities/ATTRIBUTION.md``).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ...errors import ResourceError, WorldError
from . import LoadOptions, Source
from ._geo import RawFeature, build_world, check_features
from ._input import read_input
from ._tags import KEYS, Counters

#: Real cities shipped in ``utm_toolkit/data/cities`` (name -> file).
CITIES = {"helsinki": "helsinki.osm.pbf"}
#: File endings read as OpenStreetMap data (osmium format string for each).
SUFFIXES = {".osm.pbf": "pbf", ".pbf": "pbf", ".osm": "osm", ".osm.gz": "osm.gz",
            ".osm.bz2": "osm.bz2"}


def city_path(name: str) -> Path:
    """The file of a shipped city (``"helsinki"``); an error listing them otherwise."""
    key = str(name).strip().lower()
    if key not in CITIES:
        from ...errors import unknown_name

        raise unknown_name("shipped city", name, list(CITIES))
    ref = resources.files("utm_toolkit") / "data" / "cities" / CITIES[key]
    return Path(str(ref))


def _format(src: str) -> str | None:
    low = src.lower()
    for suf in sorted(SUFFIXES, key=len, reverse=True):
        if low.endswith(suf):
            return SUFFIXES[suf]
    return None


class OsmLoader:
    """OpenStreetMap files (and shipped cities by name) -> :func:`load_osm`."""

    name = "osm"
    summary = ("an OpenStreetMap .osm.pbf/.osm file, or a shipped city: "
               + ", ".join(CITIES))

    def matches(self, src: str) -> bool:
        """Whether ``src`` is an ``.osm``/``.osm.pbf`` file or a shipped city's name."""
        return _format(src) is not None or src.strip().lower() in CITIES

    def load(self, src: str, options: LoadOptions) -> Source:
        """The world of an OpenStreetMap file or a shipped city."""
        return Source(load_osm(src, options), None, src)


def load_osm(src: str, options: LoadOptions | None = None) -> Any:
    """The World of an OpenStreetMap file or shipped city (see the module docstring).

    Raises
    ------
    WorldError
        An unreadable, corrupt or truncated file, one without buildings, a ``--bbox`` that
        misses the data; the message names the file.
    """
    options = options or LoadOptions()
    path = str(city_path(src)) if src.strip().lower() in CITIES else src
    fmt = _format(path) or "pbf"
    data = read_input(path, "an OpenStreetMap .osm.pbf/.osm file", "OpenStreetMap file")
    counters = Counters()
    try:
        features = _read(data, fmt, counters, lambda n: check_features(n, src, options))
    except (WorldError, ResourceError):  # ours: a cap or the memory budget
        raise
    except Exception as exc:  # libosmium reports corrupt data as RuntimeError & co
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise WorldError(f"{src}: not a readable OpenStreetMap {fmt} file ({msg})") from None
    return build_world(features, src, options, counters)


def _tags(o: Any) -> dict[str, str]:
    return {t.k: t.v for t in o.tags}


def _coords(w: Any) -> tuple[list[tuple[float, float]], int]:
    """A way's node coordinates (lon, lat) that the extract has, and how many are missing."""
    out = []
    missing = 0
    for n in w.nodes:
        loc = n.location
        if loc.valid():
            out.append((loc.lon, loc.lat))
        else:
            missing += 1
    return out, missing


def _read(data: bytes, fmt: str, counters: Counters, check: Callable[[int], None]
          ) -> list[RawFeature]:
    """The features of an OpenStreetMap file; ``check(n)`` is called as their count grows
    (and raises to stop reading a file of too many)."""
    import osmium

    from ._tags import ANY_VALUE_KEYS, TAG_PAIRS, building_kinds, match_element

    def buf() -> Any:
        return osmium.io.FileBuffer(data, fmt)

    def wanted(tags: dict[str, str]) -> bool:
        return "building" in tags or "building:part" in tags or \
            len(building_kinds(tags)) > 1 or match_element(tags) is not None

    # Pass 1: multipolygon relations we want, and the ids of their member ways.
    rels: list[tuple[int, dict[str, str], list[tuple[int, str]]]] = []
    members: set[int] = set()
    r: Any
    for r in osmium.FileProcessor(buf(), osmium.osm.RELATION).with_filter(
            osmium.filter.KeyFilter(*KEYS)):
        tags = _tags(r)
        # type=building relations only group parts that are tagged ways themselves
        if tags.get("type") != "multipolygon" or not wanted(tags):
            continue
        ms = [(m.ref, m.role) for m in r.members if m.type == "w"]
        rels.append((r.id, tags, ms))
        members.update(ref for ref, _ in ms)

    features: list[RawFeature] = []
    member_lines: dict[int, Any] = {}
    incomplete = [0, 0]  # kept, dropped
    seen: set[tuple[bool, int]] = set()
    # Per feature: WKB from libosmium (complete ways), or the coordinates we could find.
    pending: list[bytes | list[tuple[float, float]]] = []
    member_pending: dict[int, bytes | list[tuple[float, float]]] = {}
    wkb = osmium.geom.WKBFactory()

    def way_geom(w: Any) -> bytes | list[tuple[float, float]] | None:
        try:
            g = bytes.fromhex(wkb.create_linestring(w))
            # libosmium skips nodes without a location: fewer points than nodes means a
            # clipped way (or repeated nodes, which _coords tells apart)
            if int.from_bytes(g[5:9], "little" if g[0] == 1 else "big") == len(w.nodes):
                return g
        except Exception:  # a way with fewer than two located nodes
            pass
        c, missing = _coords(w)
        if missing:
            if len(c) >= 3 or (len(c) >= 2 and w.id in members):
                incomplete[0] += 1
            else:
                incomplete[1] += 1
                return None
        return c if len(c) >= 2 else None

    # Passes 2 and 3: tagged nodes and ways, by key (any value) and by key=value pairs; the
    # filters run in C++, so the thousands of other objects never reach Python. Member ways
    # of the relations come from wherever they are: the turned-away ways of pass 2, or a
    # tagged way of either pass.
    class Members(osmium.SimpleHandler):  # type: ignore[misc]
        # Gets the ways the first pass's filter turned away (only ways: no node callback, so
        # libosmium does not hand it nodes): the untagged member ways of the relations.
        def way(self, w: Any) -> None:
            if w.id in members:
                g = way_geom(w)
                if g is not None:
                    member_pending[w.id] = g

    pair_keys = sorted({k for k, _ in TAG_PAIRS})
    next_check = 4096
    for by_key, filters in ((True, [osmium.filter.KeyFilter(*ANY_VALUE_KEYS)]),
                            # the key filter first: it is cheaper than the tag filter and
                            # leaves it a fifth of the objects
                            (False, [osmium.filter.KeyFilter(*pair_keys),
                                     osmium.filter.TagFilter(*TAG_PAIRS)])):
        proc = (osmium.FileProcessor(buf(), osmium.osm.NODE | osmium.osm.WAY)
                .with_locations())
        for filt in filters:
            proc = proc.with_filter(filt)
        if by_key and members:
            proc = proc.handler_for_filtered(Members())
        o: Any
        for o in proc:
            if len(features) >= next_check:
                check(len(features))
                next_check = len(features) + 4096
            node = o.is_node()
            if (node, o.id) in seen:
                continue
            seen.add((node, o.id))
            tags = _tags(o)
            if by_key and not wanted(tags):  # a key=value pair always names a rule
                continue
            if node:
                if o.location.valid():
                    features.append(RawFeature(f"node/{o.id}", tags, None))
                    pending.append([(o.location.lon, o.location.lat)])
                continue
            # (a member way already read in pass 2 is not read, or counted, twice)
            g = member_pending[o.id] if o.id in member_pending else way_geom(o)
            if g is None:
                continue
            if o.id in members:
                member_pending[o.id] = g
            features.append(RawFeature(f"way/{o.id}", tags, None))
            pending.append(g)
    check(len(features) + len(rels))
    for f, geom in zip(features, _geometries(pending), strict=True):
        f.geom = geom
    member_lines = dict(zip(member_pending, _geometries(list(member_pending.values())),
                            strict=True))
    counters.bump(counters.repairs, "incomplete_ways", incomplete[0])
    counters.bump(counters.repairs, "incomplete_dropped", incomplete[1])
    for rid, tags, ms in rels:
        geom = _assemble(ms, member_lines, counters)
        if geom is None:
            counters.bump(counters.repairs, "unassembled_relations")
            continue
        features.append(RawFeature(f"relation/{rid}", tags, geom))
    # An outer way that carries the relation's own building tags is the same building twice.
    outer_ids = {ref for _, tags, ms in rels for ref, role in ms
                 if role in ("outer", "") and "building" in tags}
    out = []
    for f in features:
        if f.ref.startswith("way/") and int(f.ref[4:]) in outer_ids and "building" in f.tags:
            counters.bump(counters.repairs, "duplicate_outer_ways")
            continue
        out.append(f)
    return out


def _geometries(items: list[bytes | list[tuple[float, float]]]) -> np.ndarray:
    """Shapely geometries in bulk: WKB decoded in one call, coordinate lists as points (one
    coordinate) or line strings."""
    import shapely

    out = np.empty(len(items), dtype=object)
    is_wkb = np.array([isinstance(g, bytes) for g in items], bool)
    if is_wkb.any():
        out[is_wkb] = shapely.from_wkb(np.array([g for g in items if isinstance(g, bytes)],
                                                dtype=object))
    for i in np.flatnonzero(~is_wkb):
        c = items[i]
        out[i] = shapely.Point(c[0]) if len(c) == 1 else shapely.LineString(c)
    return out


def _assemble(ms: list[tuple[int, str]], lines_by_id: dict[int, Any], counters: Counters
              ) -> Any | None:
    """A multipolygon relation's geometry (lon, lat) from its member ways, or None."""
    import shapely

    def rings(role_outer: bool) -> list[Any]:
        lines = [lines_by_id[ref] for ref, role in ms
                 if ref in lines_by_id and (role in ("outer", "")) == role_outer]
        if not lines:
            return []
        if all(ln.is_closed for ln in lines):
            parts = lines  # the usual case: every ring is one closed way
        else:
            merged = shapely.line_merge(shapely.MultiLineString(lines))
            parts = list(getattr(merged, "geoms", [merged]))
        out = []
        for ln in parts:
            c = list(ln.coords)
            if len(c) < 3:
                continue
            if c[0] != c[-1]:
                counters.bump(counters.repairs, "unclosed_rings")
                c.append(c[0])
            poly = shapely.Polygon(c)
            if not poly.is_valid:
                counters.bump(counters.repairs, "invalid_geometry")
                poly = shapely.make_valid(poly)
            out.append(poly)
        return out

    outer = rings(True)
    if not outer:
        return None
    inner = rings(False)
    if len(outer) == 1 and outer[0].geom_type == "Polygon":
        cand = shapely.Polygon(outer[0].exterior, [p.exterior for p in inner
                                                    if p.geom_type == "Polygon"])
        if cand.is_valid and len(cand.interiors) == len(inner):
            return cand  # one outer ring with its holes: no overlay needed
    geom = shapely.union_all(outer)
    if inner:
        geom = geom.difference(shapely.union_all(inner))
    return None if geom.is_empty else geom
