"""The shipped Helsinki extract against an independent reading of the same file: pyosmium's
SimpleHandler and shapely directly, with the OSM height rules written out again here."""

from __future__ import annotations

import re
from collections import Counter
from typing import Any

import numpy as np
import osmium
import pytest
import shapely
from pyproj import Transformer
from shapely.geometry import Polygon

from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.loaders.osm import city_path

LEVEL, DEFAULT = 3.0, 20.0


class Everything(osmium.SimpleHandler):  # type: ignore[misc]
    """Every tagged object: tags, and for ways their node coordinates (None when missing)."""

    def __init__(self) -> None:
        super().__init__()
        self.ways: dict[int, tuple[dict[str, str], list[tuple[float, float] | None]]] = {}
        self.rels: dict[int, tuple[dict[str, str], list[tuple[str, int, str]]]] = {}
        self.nodes: dict[int, tuple[dict[str, str], tuple[float, float]]] = {}

    def node(self, n: Any) -> None:
        if len(n.tags):
            self.nodes[n.id] = (dict(n.tags), (n.location.lon, n.location.lat))

    def way(self, w: Any) -> None:
        self.ways[w.id] = (dict(w.tags), [(n.lon, n.lat) if n.location.valid() else None
                                          for n in w.nodes])

    def relation(self, r: Any) -> None:
        self.rels[r.id] = (dict(r.tags), [(m.type, m.ref, m.role) for m in r.members])


@pytest.fixture(scope="module")
def osm() -> Everything:
    h = Everything()
    h.apply_file(str(city_path("helsinki")), locations=True)
    return h


@pytest.fixture(scope="module")
def world() -> Any:
    return load_world("helsinki")


def _metres(v: str | None) -> float | None:
    if v is None:
        return None
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*(m)?\s*", v)
    return float(m.group(1)) if m else None


def _expected(tags: dict[str, str]) -> tuple[str, float, float]:
    """(height source, base, top) by the OSM rules, written independently of the loader."""
    top = _metres(tags.get("height"))
    if top is not None and top > 0:
        src = "tag"
    else:
        lv = _metres(tags.get("building:levels"))
        roof = _metres(tags.get("roof:levels")) or 0.0
        top, src = ((lv + roof) * LEVEL, "levels") if lv is not None and lv + roof > 0 else \
            (None, "default")
    base = _metres(tags.get("min_height"))
    if base is None:
        ml = _metres(tags.get("building:min_level"))
        base = 0.0 if ml is None else ml * LEVEL
    if top is None:
        top = DEFAULT if DEFAULT > base else base + LEVEL
    elif top <= base:
        base = 0.0
    return src, base, top


def _tags_of(osm: Everything, ref: str) -> dict[str, str]:
    kind, _, ident = ref.partition("/")
    ident = ident.split("/")[0]
    table = {"way": osm.ways, "relation": osm.rels, "node": osm.nodes}[kind]
    return table[int(ident)][0]  # type: ignore[index]


def test_every_building_has_the_heights_its_tags_give(world: Any, osm: Everything) -> None:
    got = Counter()
    buildings = [b for b in world.buildings if b.kind == "building"]
    assert len(buildings) == 632
    for b in buildings:
        tags = _tags_of(osm, b.name)
        assert "building" in tags or "building:part" in tags, b.name
        src, base, top = _expected(tags)
        assert b.height_source == src, (b.name, tags)
        assert b.base_m == pytest.approx(base, abs=1e-9), (b.name, tags)
        assert b.top_m == pytest.approx(top, abs=1e-9), (b.name, tags)
        got[src] += 1
    info = world.info()
    assert dict(info.height_sources) == dict(got)
    assert dict(info.height_sources) == {"tag": 42, "levels": 255, "default": 335}


def test_parts_replace_their_outlines(world: Any, osm: Everything) -> None:
    def poly(ref: str) -> Polygon | None:
        kind, _, ident = ref.partition("/")
        if kind != "way":
            return None
        tags, pts = osm.ways[int(ident)]
        if any(p is None for p in pts) or len(pts) < 4:
            return None
        p = Polygon(pts)
        return p if p.is_valid else None

    parts = {f"way/{i}": poly(f"way/{i}") for i, (t, _) in osm.ways.items()
             if "building:part" in t}
    outlines = {f"way/{i}": poly(f"way/{i}") for i, (t, _) in osm.ways.items()
                if "building" in t and "building:part" not in t}
    names = {b.name.split("/rest")[0] for b in world.buildings}
    # a building way that is also the outer ring of a building relation is that relation
    outer_of = {f"way/{ref}": f"relation/{i}" for i, (t, ms) in osm.rels.items()
                if "building" in t for typ, ref, role in ms if typ == "w" and role == "outer"}
    replaced = 0
    for o, op in outlines.items():
        if op is None:
            continue
        if o in outer_of:
            continue  # checked as its relation
        inside = [p for p, pp in parts.items()
                  if pp is not None and op.contains(pp.representative_point())]
        if inside:
            replaced += 1
            assert all(p in names for p in inside)
            # only the outline's uncovered remainders (o/restK) may stay, not the outline
            assert not any(b.name == o for b in world.buildings)
        elif o in names:
            pass
        else:
            pytest.fail(f"outline {o} without parts is missing")
    assert replaced >= 40
    assert world.report.replaced_by_parts >= replaced


def test_footprints_are_where_pyproj_puts_them(world: Any, osm: Everything) -> None:
    proj = world.info().to_json()["georef"]["proj"]
    fwd = Transformer.from_crs("EPSG:4326", proj, always_xy=True)
    checked = 0
    for b in world.buildings:
        kind, _, ident = b.name.partition("/")
        if kind != "way" or "/" in ident or b.kind != "building":
            continue
        tags, pts = osm.ways[int(ident)]
        if any(p is None for p in pts):
            continue
        ll = np.array(pts)
        x, y = fwd.transform(ll[:, 0], ll[:, 1])
        ref = Polygon(np.column_stack([x, y]))
        if not ref.is_valid:
            continue
        assert ref.symmetric_difference(b.footprint).area < 1e-6, b.name
        checked += 1
    assert checked > 400


def test_regulation_kinds_are_counted_from_the_tags(world: Any, osm: Everything) -> None:
    def located(pts: list) -> int:
        return sum(p is not None for p in pts)

    tunnel = ("tunnel", "location")
    rails = sum(1 for t, pts in osm.ways.values()
                if t.get("railway") in ("rail", "light_rail", "narrow_gauge")
                and not any(k in t for k in tunnel) and t.get("disused") != "yes"
                and located(pts) >= 2)
    residential = sum(1 for t, pts in osm.ways.values()
                      if t.get("landuse") == "residential" and located(pts) >= 3) + sum(
        1 for t, _ in osm.rels.values() if t.get("landuse") == "residential")
    military = sum(1 for t, _ in osm.ways.values() if t.get("landuse") == "military")
    towers = sum(1 for t, _ in (*osm.ways.values(), *osm.nodes.values())
                 if t.get("man_made") in ("tower", "mast", "communications_tower", "chimney"))
    info = world.info().to_json()
    kinds = info["regulation_kinds"]
    assert kinds["railway"] == rails == 138
    assert kinds["populated_area"] == residential == 25
    assert kinds["military"] == military == 1
    assert kinds["tower"] == towers == 3
    assert kinds["powerline"] == 1  # the one power=minor_line
    assert info["zone_kinds"]["populated_area"] == 25


def test_world_info_json_keeps_old_keys_and_reports_the_frame(world: Any) -> None:
    j = world.info().to_json()
    old = {"source", "buildings", "boxes", "kinds", "bounds", "levels", "height_min_m",
           "height_max_m", "height_mean_m", "footprint_area_m2", "area_m2", "built_fraction"}
    assert old <= set(j)
    g = j["georef"]
    # the origin is the centre of the data; the frame is rebuilt from the PROJ string alone
    fwd = Transformer.from_crs("EPSG:4326", g["proj"], always_xy=True)
    assert np.allclose(fwd.transform(g["origin_lon"], g["origin_lat"]), (0, 0), atol=1e-6)
    assert 60.16 < g["origin_lat"] < 60.18 and 24.93 < g["origin_lon"] < 24.96
    # the bounds hold every footprint (and the 10 m pad)
    allb = shapely.total_bounds([b.footprint for b in world.buildings])
    assert j["bounds"][0] <= allb[0] - 10 + 1e-6 and j["bounds"][3] >= allb[2] + 10 - 1e-6
    assert j["height_max_m"] == pytest.approx(70.0)  # Hotel Torni's height tag
