"""OpenStreetMap tags -> heights and regulation kinds, for every geodata loader (OSM, GeoJSON,
Overture GeoParquet after its columns are renamed to the OSM keys).

Heights (OSM meanings; the "World sources" contract)
-------------------------------------------------
- top: ``height`` (the top above ground, roof included), else ``building:levels`` (plus
  ``roof:levels``) times the level height, else the default height;
- base: ``min_height``, else ``building:min_level`` times the level height, else 0.
- Values parse with units: ``"12"``, ``"12.5 m"``, ``"12,5"`` (decimal comma), ``"40'"``,
  ``"40 ft"``, ``"12'6\\""`` (feet and inches). Anything else, a negative, zero (for a top)
  or a value above :data:`MAX_HEIGHT_M` is nonsense: it is counted in
  ``invalid_values[tag]`` and the next rule applies.
- A top at or below the base: when both came from tags the base is dropped (counted as
  ``inconsistent_heights``); a default top becomes ``base + level height``.

Documented values: :data:`LEVEL_HEIGHT_M` = 3 m (the usual storey height of OSM 3D
renderers), :data:`DEFAULT_HEIGHT_M` = 20 m (a conservative guess for a European city
centre: the tagged buildings of the shipped Helsinki extract have a median of 18 m and a
75th percentile of 21 m; an under-estimated height would let a route cut through a roof, so
the default errs high). Both are load options (``--level-height``, ``--default-height``).

Regulation elements
-------------------
:data:`RULES` maps tags to the kinds of ``data/regulations.yaml``. A rule is *physical*
(towers, masts, power lines and pylons, wind turbines, railways: obstacles in
``world.buildings``) or a *zone* (aerodromes, helipads, military, populated, congested,
industrial and crowd areas, petrol stations, prisons, power facilities, roads: regulation
areas in ``world.zones`` that only act through a profile). Areas keep their polygon; lines
are buffered by the rule's half-width; points become circles of the rule's radius. A building
that also matches a rule keeps the building kind and carries the rule's kinds too.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field

#: Storey height (m) for ``building:levels`` / ``building:min_level``.
LEVEL_HEIGHT_M = 3.0
#: Height (m) of a building without a usable ``height`` or ``building:levels``.
DEFAULT_HEIGHT_M = 20.0
#: Heights above this (m) are nonsense (the tallest building is 828 m).
MAX_HEIGHT_M = 1000.0
#: More levels than this are nonsense.
MAX_LEVELS = 200.0
#: Height (m) of a zone's slab (its ground area) when it has no height tag.
ZONE_HEIGHT_M = 1.0

_NUM = r"(\d+(?:[.,]\d+)?|\.\d+)"
_METRES = re.compile(rf"^\+?{_NUM}\s*(m|meters?|metres?)?$")
_FEET = re.compile(rf"^\+?{_NUM}\s*(ft|feet|foot|')$")
_FEET_INCHES = re.compile(r"^(\d+)\s*'\s*(\d+(?:\.\d+)?)\s*(\"|in|'')$")
_LEVELS = re.compile(r"^\+?(\d+(?:\.\d+)?)$")


def _as_float(v: float) -> float:
    """``v`` as a float; inf for an integer beyond float range (a JSON value of 400 digits)."""
    try:
        return float(v)
    except OverflowError:
        return math.inf


def parse_length(text: object) -> float | None:
    """A length tag value in metres, or None when it is not one (see the module docstring)."""
    if isinstance(text, bool) or text is None:
        return None
    if isinstance(text, int | float):
        v = _as_float(text)
    else:
        s = str(text).strip().lower()
        m = _METRES.match(s)
        if m:
            v = float(m.group(1).replace(",", "."))
        elif (m := _FEET.match(s)) is not None:
            v = float(m.group(1).replace(",", ".")) * 0.3048
        elif (m := _FEET_INCHES.match(s)) is not None:
            v = float(m.group(1)) * 0.3048 + float(m.group(2)) * 0.0254
        else:
            return None
    if not math.isfinite(v) or v < 0 or v > MAX_HEIGHT_M:
        return None
    return v


def parse_levels(text: object) -> float | None:
    """A ``building:levels``-like count (>= 0), or None when it is not one."""
    if isinstance(text, bool) or text is None:
        return None
    if isinstance(text, int | float):
        v = _as_float(text)
    else:
        m = _LEVELS.match(str(text).strip())
        if not m:
            return None
        v = float(m.group(1))
    if not math.isfinite(v) or v < 0 or v > MAX_LEVELS:
        return None
    return v


@dataclass
class Counters:
    """What a load counts (mutable while loading; frozen into a LoadReport at the end)."""

    features: dict[str, int] = field(default_factory=dict)
    repairs: dict[str, int] = field(default_factory=dict)
    invalid_values: dict[str, int] = field(default_factory=dict)
    defaults: dict[str, int] = field(default_factory=dict)

    @staticmethod
    def bump(d: dict[str, int], key: str, n: int = 1) -> None:
        if n:
            d[key] = d.get(key, 0) + n


@dataclass(frozen=True)
class Heights:
    """A resolved base and top (m) and where the top came from."""

    base_m: float
    top_m: float
    source: str  # "tag", "levels", "default"


def resolve_heights(tags: Mapping[str, object], level_m: float, default_m: float,
                    counters: Counters) -> Heights:
    """Base and top of a building or part from its tags (module docstring rules)."""
    bad = counters.invalid_values

    def length(key: str, positive: bool) -> float | None:
        if key not in tags:
            return None
        v = parse_length(tags[key])
        if v is None or (positive and v <= 0):
            Counters.bump(bad, key)
            return None
        return v

    def levels(key: str) -> float | None:
        if key not in tags:
            return None
        v = parse_levels(tags[key])
        if v is None:
            Counters.bump(bad, key)
        return v

    top = length("height", True)
    source = "tag"
    if top is None:
        lv = levels("building:levels")
        roof = levels("roof:levels") if "roof:levels" in tags else None
        if lv is not None and lv + (roof or 0.0) > 0:
            top, source = (lv + (roof or 0.0)) * level_m, "levels"
        elif lv is not None:
            Counters.bump(bad, "building:levels")  # zero levels: no height
    base = length("min_height", False)
    if base is None:
        ml = levels("building:min_level")
        base = 0.0 if ml is None else ml * level_m
    if top is None:
        source = "default"
        Counters.bump(counters.defaults, "height")
        top = default_m if default_m > base else base + level_m
    elif top <= base:
        Counters.bump(counters.repairs, "inconsistent_heights")
        base = 0.0
    return Heights(float(base), float(top), source)


# ============================================================================ elements
@dataclass(frozen=True)
class Rule:
    """Tags -> regulation kinds of an element."""

    key: str
    values: tuple[str, ...] | None  # None: any value but "no"
    kinds: tuple[str, ...]
    zone: bool  # a regulation area (world.zones), not an obstacle by itself
    height_m: float  # default top (m) without a height tag
    radius_m: float  # points: circle radius; lines: half-width (m)
    lines: bool = False  # the element is linear (buffered); else an area or a point

    def matches(self, tags: Mapping[str, object]) -> bool:
        v = tags.get(self.key)
        if v is None:
            return False
        s = str(v).strip().lower()
        if self.values is None:
            return s not in ("no", "false", "0", "")
        return s in self.values


_ROADS = ("motorway", "trunk", "primary", "secondary", "tertiary", "unclassified",
          "residential", "service", "living_street", "motorway_link", "trunk_link",
          "primary_link", "secondary_link", "tertiary_link")
_GRID = ("powerline", "power_grid", "structure")

#: The tag rules, in priority order (the first matching physical rule names the main kind).
RULES: tuple[Rule, ...] = (
    Rule("aeroway", ("aerodrome", "airport", "airstrip"), ("aerodrome",), True, ZONE_HEIGHT_M,
         10.0),
    Rule("aeroway", ("heliport", "helipad"), ("helipad",), True, ZONE_HEIGHT_M, 10.0),
    Rule("landuse", ("military",), ("military",), True, ZONE_HEIGHT_M, 10.0),
    Rule("military", None, ("military",), True, ZONE_HEIGHT_M, 10.0),
    Rule("landuse", ("residential",), ("populated_area", "congested_area"), True,
         ZONE_HEIGHT_M, 10.0),
    Rule("landuse", ("commercial", "retail"), ("congested_area",), True, ZONE_HEIGHT_M, 10.0),
    Rule("landuse", ("industrial",), ("industrial_area", "congested_area"), True,
         ZONE_HEIGHT_M, 10.0),
    Rule("leisure", ("stadium",), ("crowd", "event_site"), True, ZONE_HEIGHT_M, 10.0),
    Rule("amenity", ("marketplace",), ("crowd",), True, ZONE_HEIGHT_M, 10.0),
    Rule("amenity", ("fuel",), ("petrol_station",), True, ZONE_HEIGHT_M, 10.0),
    Rule("amenity", ("prison",), ("prison",), True, ZONE_HEIGHT_M, 10.0),
    Rule("power", ("substation",), ("power_facility",), True, ZONE_HEIGHT_M, 10.0),
    Rule("power", ("plant",), ("power_station", "power_facility"), True, ZONE_HEIGHT_M, 10.0),
    Rule("highway", _ROADS, ("road",), True, ZONE_HEIGHT_M, 4.0, lines=True),
    Rule("power", ("line",), _GRID, False, 30.0, 5.0, lines=True),
    Rule("power", ("minor_line",), _GRID, False, 10.0, 1.5, lines=True),
    Rule("power", ("tower",), _GRID, False, 30.0, 3.0),
    Rule("power", ("pole",), _GRID, False, 10.0, 0.5),
    Rule("generator:source", ("wind",), ("wind_power", "tower", "structure"), False, 100.0,
         40.0),
    Rule("man_made", ("tower", "communications_tower", "chimney"), ("tower", "structure"),
         False, 30.0, 3.0),
    Rule("man_made", ("mast",), ("tower", "structure"), False, 30.0, 1.0),
    Rule("railway", ("rail", "light_rail", "narrow_gauge"), ("railway",), False, 6.0, 2.5,
         lines=True),
)

#: Keys a reader must keep for :data:`RULES` (plus the building and height keys).
KEYS = tuple(sorted({r.key for r in RULES} | {"building", "building:part"}))
#: Keys that matter whatever their value (a reader's key filter).
ANY_VALUE_KEYS = tuple(sorted({r.key for r in RULES if r.values is None}
                              | {"building", "building:part", "generator:source"}))
#: The (key, value) pairs the other rules name (a reader's tag filter).
TAG_PAIRS = tuple(sorted({(r.key, v) for r in RULES if r.values is not None
                          for v in r.values}))
#: Helipads higher than this (m) are ``helipad_elevated`` (Brazil's table).
ELEVATED_HELIPAD_M = 60.0


_UNDERGROUND_KEYS = frozenset(("tunnel", "location", "building", "is_underground", "disused",
                               "abandoned", "power"))


def underground(tags: Mapping[str, object]) -> bool:
    """Tunnels, underground buildings and cables, disused lines: neither obstacles nor
    zones (a drone cannot hit them and no table names them)."""
    if _UNDERGROUND_KEYS.isdisjoint(tags):
        return False

    def val(k: str) -> str:
        return str(tags.get(k, "")).strip().lower()

    if val("tunnel") not in ("", "no") or val("location") in ("underground", "underwater"):
        return True
    if val("building") == "underground" or val("is_underground") in ("true", "yes", "1"):
        return True
    return val("disused") == "yes" or val("abandoned") == "yes" or (
        val("power") == "cable" and val("location") != "overhead")


@dataclass(frozen=True)
class Match:
    """What the rules make of one feature's tags."""

    kinds: tuple[str, ...]  # every kind, main first
    zone: bool
    height_m: float
    radius_m: float
    lines: bool


_BY_KEY: dict[str, list[Rule]] = {}
for _r in RULES:
    _BY_KEY.setdefault(_r.key, []).append(_r)


def _hits(tags: Mapping[str, object]) -> list[Rule]:
    """The rules the tags match, in :data:`RULES` order."""
    hits = [r for k in _BY_KEY.keys() & tags.keys() for r in _BY_KEY[k] if r.matches(tags)]
    if len(hits) > 1:
        hits.sort(key=RULES.index)
    return hits


def match_element(tags: Mapping[str, object]) -> Match | None:
    """The element a non-building feature is, or None when no rule matches."""
    hits = _hits(tags)
    if not hits:
        return None
    physical = [r for r in hits if not r.zone]
    main = physical or hits
    kinds: list[str] = []
    for r in (*main, *hits):
        for k in r.kinds:
            if k not in kinds:
                kinds.append(k)
    if any(r.key == "railway" for r in main) and str(tags.get("highspeed", "")).lower() == "yes":
        kinds.insert(0, "high_speed_railway")
    return Match(tuple(kinds), not physical, max(r.height_m for r in main),
                 max(r.radius_m for r in main), any(r.lines for r in main))


def building_kinds(tags: Mapping[str, object]) -> tuple[str, ...]:
    """Kinds of a building or part: ``building`` plus those of every area rule its tags
    match (a building that is also a tower, a petrol station, ...)."""
    out = ["building"]
    for r in _hits(tags):
        if not r.lines:
            out.extend(k for k in r.kinds if k not in out)
    return tuple(out)
