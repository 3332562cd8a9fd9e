"""Safety-margin profiles from the paper's regulation tables (data file ``regulations.yaml``).

A profile is a list of rules, each with the published element text, the element kinds
(tags on World buildings) it covers, an optional altitude band and either a minimum distance
(kept as published, value + unit, and in metres) or ``no_fly``: the element may not be
overflown. ``margin_for(profile, kind, altitude_m)`` is the largest distance (m) of the
rules covering ``kind`` at that altitude, 0.0 when none applies; a no-fly element has no
lateral distance of its own (``is_no_fly`` tells), so its margin is 0.0 unless another rule
gives one.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Any

from ..errors import InputError, unknown_name
from ..io.inputs import check_number, load_json, load_yaml

#: Metres per published unit.
UNITS_M = {"m": 1.0, "km": 1000.0, "ft": 0.3048, "nm": 1852.0, "mi": 1609.344}
#: Other names of element kinds (a building's kind is normalised through these).
ALIASES = {"airport": "aerodrome", "airfield": "aerodrome", "heliport": "helipad",
           "people": "person", "crowds": "crowd", "towers": "tower"}


@dataclass(frozen=True)
class Quantity:
    """A published length: ``value`` in ``unit``, and the same in metres."""

    value: float
    unit: str
    metres: float

    def __str__(self) -> str:
        return f"{self.value:g} {self.unit}"


@dataclass(frozen=True)
class Rule:
    """One table row."""

    element: str
    kinds: tuple[str, ...]
    alt_from_m: float
    alt_to_m: float
    distance: Quantity | None
    no_fly: bool
    published_band: str = ""

    @property
    def distance_m(self) -> float:
        """The rule's distance (m); 0 for a no-fly rule without one."""
        return self.distance.metres if self.distance is not None else 0.0

    def applies(self, kind: str, altitude_m: float) -> bool:
        """Whether the rule covers ``kind`` at ``altitude_m`` (m; band edges included)."""
        # Bands are closed: at a band edge (e.g. 131 ft) both rows apply, the larger wins.
        return kind in self.kinds and self.alt_from_m - 1e-9 <= altitude_m <= self.alt_to_m + 1e-9


@dataclass(frozen=True)
class Profile:
    """A named regulation profile."""

    name: str
    title: str
    region: str
    rules: tuple[Rule, ...]
    ceiling: Quantity
    source: str = ""

    @property
    def kinds(self) -> tuple[str, ...]:
        """Every element kind some rule of the profile names, sorted."""
        return tuple(sorted({k for r in self.rules for k in r.kinds}))

    def _kind(self, element_kind: str) -> str:
        k = ALIASES.get(str(element_kind).strip().lower(), str(element_kind).strip().lower())
        if k not in self.kinds and k not in known_kinds():
            raise unknown_name(f"element kind (profile {self.name!r})", str(element_kind),
                               sorted(set(self.kinds) | set(known_kinds())))
        return k

    def _alt(self, altitude_m: float) -> float:
        a = float(altitude_m)
        if not math.isfinite(a) or a < 0:
            raise InputError(f"altitude {altitude_m!r} must be a finite height >= 0 m")
        if a > self.ceiling.metres + 1e-9:
            raise InputError(f"altitude {a:g} m is above the {self.ceiling} "
                             f"({self.ceiling.metres:g} m) ceiling of profile {self.name!r}")
        return a

    def rules_for(self, element_kind: str, altitude_m: float) -> tuple[Rule, ...]:
        """The rules that apply to an element of ``element_kind`` at ``altitude_m`` (m)."""
        k, a = self._kind(element_kind), self._alt(altitude_m)
        return tuple(r for r in self.rules if r.applies(k, a))

    def margin_for(self, element_kind: str, altitude_m: float) -> float:
        """Minimum distance (m) from an element of this kind at this altitude (0.0 if none)."""
        return max((r.distance_m for r in self.rules_for(element_kind, altitude_m)), default=0.0)

    def is_no_fly(self, element_kind: str, altitude_m: float | None = None) -> bool:
        """True when the element may not be overflown (at ``altitude_m``, or at any altitude)."""
        if altitude_m is None:
            k = self._kind(element_kind)
            return any(r.no_fly and k in r.kinds for r in self.rules)
        return any(r.no_fly for r in self.rules_for(element_kind, altitude_m))

    def max_margin(self, element_kind: str, z_lo_m: float = 0.0, z_hi_m: float = math.inf) -> float:
        """Largest distance (m) for this kind over the altitudes ``[z_lo_m, z_hi_m]``."""
        k = self._kind(element_kind)
        lo, hi = max(0.0, float(z_lo_m)), min(float(z_hi_m), self.ceiling.metres)
        return max((r.distance_m for r in self.rules
                    if k in r.kinds and r.alt_from_m <= hi + 1e-9 and r.alt_to_m >= lo - 1e-9),
                   default=0.0)


def known_kinds() -> tuple[str, ...]:
    """Every element kind of the built-in profiles (plus ``building``)."""
    return tuple(sorted({k for p in _builtin().values() for k in p.kinds} | {"building"}))


def list_profiles() -> list[str]:
    """Names of the built-in profiles."""
    return sorted(_builtin())


def get_profile(profile: str | Profile) -> Profile:
    """A profile by built-in name (case-insensitive), or from a user file ``*.yaml``/``.json``
    in the same format (its first profile, or ``FILE#NAME``).

    Raises
    ------
    UnknownNameError
        For an unknown name (listing the valid ones).
    InputError
        For a malformed file, naming the file and the rule.
    """
    if isinstance(profile, Profile):
        return profile
    s = str(profile).strip()
    path, _, want = s.partition("#")
    if path.lower().endswith((".yaml", ".yml", ".json")) or os.path.sep in path:
        profs = load_regulations(path)
        if want:
            if want not in profs:
                raise unknown_name(f"regulation profile in {path}", want, list(profs))
            return profs[want]
        return next(iter(profs.values()))
    b = _builtin()
    key = s.lower().replace(" ", "_").replace("-", "_")
    if key not in b:
        raise unknown_name("regulation profile", s, list(b))
    return b[key]


def margin_for(profile: str | Profile, element_kind: str, altitude_m: float) -> float:
    """Minimum distance (m) the profile requires from ``element_kind`` at ``altitude_m`` (m).

    Examples
    --------
    The paper's Brazilian table at 50 m: 30 m from a building, 9.3 km from an aerodrome.

    >>> margin_for("brazil", "building", 50.0), margin_for("brazil", "aerodrome", 50.0)
    (30.0, 9300.0)
    """
    return get_profile(profile).margin_for(element_kind, altitude_m)


@lru_cache(maxsize=1)
def _builtin() -> dict[str, Profile]:
    ref = resources.files("utm_toolkit") / "data" / "regulations.yaml"
    with resources.as_file(ref) as p:
        return load_regulations(str(p))


def load_regulations(path: str) -> dict[str, Profile]:
    """Read a regulations file (YAML or JSON); see ``data/regulations.yaml`` for the format."""
    if not os.path.lexists(path):
        raise InputError(f"{path}: regulation file does not exist")
    if path.lower().endswith(".json"):
        doc = load_json(path, "regulation file")
    else:
        doc = load_yaml(path, "regulation file")
    return parse_regulations(doc, path)


def parse_regulations(doc: Any, path: str = "<regulations>") -> dict[str, Profile]:
    """Validate a parsed regulations document; errors name the file, profile and rule."""
    if not (isinstance(doc, dict) and isinstance(doc.get("profiles"), dict)
            and doc["profiles"]):
        raise InputError(f"{path}: expected a mapping with a non-empty 'profiles' mapping")
    ceiling = _quantity(doc.get("ceiling", {"value": 400, "unit": "ft"}), f"{path}: ceiling")
    out: dict[str, Profile] = {}
    for name, p in doc["profiles"].items():
        where = f"{path}: profile {name!r}"
        if not isinstance(p, dict) or not isinstance(p.get("rules"), list) or not p["rules"]:
            raise InputError(f"{where}: expected a mapping with a non-empty 'rules' list")
        pc = _quantity(p["ceiling"], f"{where}: ceiling") if "ceiling" in p else ceiling
        rules = tuple(_rule(r, f"{where} rule {i + 1}", pc) for i, r in enumerate(p["rules"]))
        out[str(name).lower()] = Profile(str(name).lower(), str(p.get("title", name)),
                                         str(p.get("region", "")), rules, pc, path)
    return out


#: Largest distance or altitude value a regulation may state (in its own unit).
MAX_QUANTITY = 1e6


def _quantity(q: Any, where: str) -> Quantity:
    if not isinstance(q, dict):
        raise InputError(f"{where}: expected {{value: NUMBER, unit: UNIT}}, got {q!r}")
    if "value" not in q:
        raise InputError(f"{where}: missing distance value")
    if "unit" not in q:
        raise InputError(f"{where}: missing unit (one of {', '.join(UNITS_M)})")
    unit = str(q["unit"]).strip().lower()
    if unit not in UNITS_M:
        raise InputError(f"{where}: unknown unit {q['unit']!r}; expected one of "
                         f"{', '.join(UNITS_M)}")
    if isinstance(q["value"], bool):
        raise InputError(f"{where}: value {q['value']!r} is not a number")
    v = check_number(q["value"], f"{where}: value", 0.0, MAX_QUANTITY)
    return Quantity(v, unit, v * UNITS_M[unit])


def _rule(r: Any, where: str, ceiling: Quantity) -> Rule:
    if not isinstance(r, dict):
        raise InputError(f"{where}: expected a mapping, got {r!r}")
    element = str(r.get("element", "")).strip()
    if not element:
        raise InputError(f"{where}: missing 'element' text")
    kinds = r.get("kinds")
    if not isinstance(kinds, list) or not kinds or not all(isinstance(k, str) for k in kinds):
        raise InputError(f"{where} ({element!r}): 'kinds' must be a non-empty list of tags")
    where = f"{where} ({element!r})"
    lo, hi, band = 0.0, ceiling.metres, f"0 to {ceiling}"
    if "altitude" in r:
        a = r["altitude"]
        if not isinstance(a, dict) or not {"from", "to", "unit"} <= set(a):
            raise InputError(f"{where}: altitude must be {{from, to, unit}}, got {a!r}")
        qlo = _quantity({"value": a["from"], "unit": a["unit"]}, f"{where}: altitude from")
        qhi = _quantity({"value": a["to"], "unit": a["unit"]}, f"{where}: altitude to")
        if qhi.metres <= qlo.metres:
            raise InputError(f"{where}: altitude band {a!r} is empty")
        lo, hi, band = qlo.metres, qhi.metres, f"{qlo.value:g} to {qhi.value:g} {qlo.unit}"
    no_fly = bool(r.get("no_fly", False))
    dist = None
    if "distance" in r:
        dist = _quantity(r["distance"], f"{where}: distance")
        if "distance_m" in r:
            try:
                dm = float(r["distance_m"])
            except (TypeError, ValueError):
                raise InputError(f"{where}: distance_m {r['distance_m']!r} is not a number"
                                 ) from None
            if abs(dm - dist.metres) > 1e-6 * max(1.0, dist.metres):
                raise InputError(f"{where}: distance_m {dm:g} does not equal the published "
                                 f"{dist} = {dist.metres:g} m")
    elif not no_fly:
        raise InputError(f"{where}: missing distance (give distance: {{value, unit}} or "
                         "no_fly: true)")
    return Rule(element, tuple(ALIASES.get(k.strip().lower(), k.strip().lower()) for k in kinds),
                lo, hi, dist, no_fly, band)
