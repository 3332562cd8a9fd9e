"""Study files: a YAML document -> a validated, typed study (one-line errors naming the key).

Two kinds share one shape: the worlds, what is compared (planners with their options, or
traffic strategies), a parameter ``grid`` whose every combination is run, seeds and
repetitions. See ``README.md`` beside this file for the format and examples.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import InputError, UTMError
from ..io.inputs import check_number, shown
from ..io.limits import (
    MAX_ALTITUDE_M,
    MAX_CONFIGS,
    MAX_COORD_M,
    MAX_DURATION_S,
    MAX_FLIGHTS,
    MAX_GRID_VALUES,
    MAX_LEVELS,
    MAX_MARGIN_M,
    MAX_PAIRS,
    MAX_PRIORITY,
    MAX_REPETITIONS,
    MAX_RESOLUTION_M,
    MAX_SIZE_M,
    MAX_STUDY_CELLS,
    MAX_STUDY_RUNS,
    MAX_SUMMED,
    MAX_TIME_BUDGET_S,
    MAX_VERTIPORTS,
    MIN_CRUISE_SPEED_M_S,
    MIN_RESOLUTION_M,
)

#: The study file's format version, recorded in the output folder's manifest.
FORMAT = "utm-study/1"
KINDS = ("planners", "traffic")

_COMMON = ("study", "kind", "description", "worlds", "grid", "runs", "seed", "batch")
TOP_KEYS = {
    "planners": _COMMON + ("planners", "pairs", "pairs_file", "time_budget_s", "smooth"),
    "traffic": _COMMON + ("strategies", "demand", "max_delay_s", "vehicle", "cruise_speed_m_s",
                          "resolution_m"),
}
GRID_KEYS = {
    "planners": ("margin_m", "airspace", "regulation"),
    "traffic": ("flights", "separation", "margin_m", "regulation", "constraints",
                "publish_shift_s"),
}
WORLD_KEYS = ("source", "name", "levels", "resolution_m", "origin", "bbox", "level_height_m",
              "default_height_m")
DEMAND_KEYS = ("window_s", "vertiports", "vertiport_spacing_m", "arrivals", "priorities")
#: Repetitions of a study (``runs``); the other bounds of a study file are those of
#: :mod:`utm_toolkit.io.limits` (cells, runs, grid values, pairs, flights, numbers).
MAX_RUNS = MAX_REPETITIONS
__all__ = ["FORMAT", "KINDS", "MAX_FLIGHTS", "MAX_GRID_VALUES", "MAX_PAIRS", "MAX_RUNS",
           "DemandSpec", "PlannerStudy", "StrategyConfig", "Study", "StudyFileError",
           "TrafficStudy", "WorldSpec", "load_study", "parse_study"]


class StudyFileError(InputError):
    """A study file that cannot be read or does not validate."""


# ----------------------------------------------------------------------------- data
@dataclass(frozen=True)
class WorldSpec:
    """One world of a study: a source for the world-loader registry and its load options."""

    source: str
    name: str
    options: tuple[tuple[str, Any], ...] = ()

    def load(self) -> Any:
        """The :class:`~utm_toolkit.geometry.loaders.Source` (world and grid)."""
        from ..geometry.loaders import load_source

        return load_source(self.source, **dict(self.options))

    def to_json(self) -> dict[str, Any]:
        """The world entry as JSON (source, name, load options)."""
        return {"source": self.source, "name": self.name, **dict(self.options)}


@dataclass(frozen=True)
class StrategyConfig:
    """A traffic strategy with its options and the label the tables use for the pair."""

    name: str
    options: Mapping[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        """``name`` or ``name[k=v,...]`` (options sorted), like planner configurations."""
        if not self.options:
            return self.name
        return f"{self.name}[{','.join(f'{k}={self.options[k]}' for k in sorted(self.options))}]"


@dataclass(frozen=True)
class DemandSpec:
    """How each traffic run's demand is generated (see
    :func:`~utm_toolkit.traffic.demand.generate_demand`): vertiports placed on free ground
    with the study's seed (the same network for every repetition), departures drawn with
    ``seed + run``."""

    window_s: float = 900.0
    vertiports: int | str = 40  # a number placed on free ground, or a CSV file name,x,y
    vertiport_spacing_m: float = 60.0
    arrivals: str = "uniform"
    priorities: tuple[tuple[int, float], ...] = ((0, 0.8), (1, 0.15), (2, 0.05))

    def to_json(self) -> dict[str, Any]:
        """The demand settings as JSON."""
        return {"window_s": self.window_s, "vertiports": self.vertiports,
                "vertiport_spacing_m": self.vertiport_spacing_m, "arrivals": self.arrivals,
                "priorities": {str(k): v for k, v in self.priorities}}


@dataclass(frozen=True)
class Study:
    """What both kinds of study have (see :class:`PlannerStudy`, :class:`TrafficStudy`)."""

    name: str
    worlds: tuple[WorldSpec, ...]
    runs: int
    seed: int
    #: Runs per task (None: chosen from the number of runs and workers, see ``plan.py``).
    batch: int | None
    description: str
    #: The study file (None when built in code).
    path: Path | None

    kind = "study"

    def spec(self) -> dict[str, Any]:
        """Everything that decides the results, as canonical JSON-able data (not ``batch``,
        which only decides how runs are grouped into tasks, nor ``description``)."""
        raise NotImplementedError

    @property
    def fingerprint(self) -> str:
        """SHA-256 of :meth:`spec`: two studies with one fingerprint make the same runs."""
        text = json.dumps(self.spec(), sort_keys=True, allow_nan=False, default=str)
        return hashlib.sha256(text.encode()).hexdigest()


@dataclass(frozen=True)
class PlannerStudy(Study):
    """Planners over random (or given) ground pairs on each world, for every combination of
    margin, airspace and regulation; ``runs`` runs per planner and pair with seed
    ``seed + run`` (as :func:`utm_toolkit.compare.compare`)."""

    planners: tuple[Any, ...] = ()  # compare.PlannerConfig
    margins_m: tuple[float, ...] = (0.0,)
    airspaces: tuple[str, ...] = ("levels",)
    regulations: tuple[str | None, ...] = (None,)
    pairs: int | None = 10
    pairs_file: str | None = None
    time_budget_s: float = 10.0
    smooth: bool = True

    kind = "planners"

    def spec(self) -> dict[str, Any]:
        return {"format": FORMAT, "kind": self.kind, "study": self.name,
                "worlds": [w.to_json() for w in self.worlds],
                "planners": [[c.name, dict(c.options)] for c in self.planners],
                "grid": {"margin_m": list(self.margins_m), "airspace": list(self.airspaces),
                         "regulation": list(self.regulations)},
                "pairs": self.pairs, "pairs_file": self.pairs_file, "runs": self.runs,
                "seed": self.seed, "time_budget_s": self.time_budget_s, "smooth": self.smooth}


@dataclass(frozen=True)
class TrafficStudy(Study):
    """Traffic strategies on generated demand, for every combination of demand level
    (flights), separation, margin and regulation; ``runs`` repetitions (demand seed ``seed +
    run``), every strategy on the same demand."""

    strategies: tuple[StrategyConfig, ...] = ()
    flights: tuple[int, ...] = ()
    separations: tuple[tuple[float, float], ...] = ((30.0, 10.0),)
    margins_m: tuple[float, ...] = (2.0,)
    regulations: tuple[str | None, ...] = (None,)
    demand: DemandSpec = field(default_factory=DemandSpec)
    max_delay_s: float = 600.0
    vehicle: str = "ardrone2"
    cruise_speed_m_s: float | None = None
    resolution_m: float = 0.0
    #: constraints files planned against (None: none), and shifts (s) of their publications
    constraints: tuple[str | None, ...] = (None,)
    publish_shifts_s: tuple[float, ...] = (0.0,)

    kind = "traffic"

    def spec(self) -> dict[str, Any]:
        return {"format": FORMAT, "kind": self.kind, "study": self.name,
                "worlds": [w.to_json() for w in self.worlds],
                "strategies": [[c.name, dict(c.options)] for c in self.strategies],
                "grid": {"flights": list(self.flights),
                         "separation": [list(s) for s in self.separations],
                         "margin_m": list(self.margins_m),
                         "regulation": list(self.regulations)},
                "demand": self.demand.to_json(), "runs": self.runs, "seed": self.seed,
                "max_delay_s": self.max_delay_s, "vehicle": self.vehicle,
                "cruise_speed_m_s": self.cruise_speed_m_s, "resolution_m": self.resolution_m,
                **self._day_spec()}

    def _day_spec(self) -> dict[str, Any]:
        # only when used: the spec of a study without them stays what it was (resume)
        if self.constraints == (None,) and self.publish_shifts_s == (0.0,):
            return {}
        return {"constraints": list(self.constraints),
                "publish_shift_s": list(self.publish_shifts_s)}


# ----------------------------------------------------------------------------- reading
class _Loader:
    """A YAML SafeLoader that refuses duplicate keys (YAML would keep the last silently)."""

    @staticmethod
    def make() -> type:
        import yaml

        class Loader(yaml.SafeLoader):
            pass

        def mapping(loader: Any, node: Any, deep: bool = False) -> dict[Any, Any]:
            out: dict[Any, Any] = {}
            for k_node, v_node in node.value:
                key = loader.construct_object(k_node, deep=deep)
                if key in out:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r}", k_node.start_mark)
                out[key] = loader.construct_object(v_node, deep=deep)
            return out

        Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, mapping)
        return Loader


def load_study(path: str | os.PathLike[str]) -> PlannerStudy | TrafficStudy:
    """Read and validate a study file.

    Raises
    ------
    StudyFileError
        A file that cannot be read, is not YAML, or has an unknown key, an empty grid, a
        value of the wrong type or out of range; the message names the file and the key.
    UnknownNameError
        A planner, strategy, option or regulation that is not registered (file and key
        named, the valid names listed).
    """
    from ..io.inputs import parse_yaml, read_text

    p = Path(path)
    # the input layer: a regular file within 1 MB, UTF-8, no alias bomb, bounded nesting
    text = read_text(p, "study file", error=StudyFileError)
    doc = parse_yaml(text, f"study file {p}", loader=_Loader.make(), error=StudyFileError)
    return parse_study(doc, p)


def parse_study(doc: Any, path: str | os.PathLike[str] | None = None
                ) -> PlannerStudy | TrafficStudy:
    """Validate a study document (the parsed YAML); relative file names in it are taken
    relative to ``path``'s folder. Errors as :func:`load_study`."""
    p = Path(path) if path is not None else None
    v = _Validator(str(p) if p is not None else "study", p.parent if p is not None else None)
    try:
        return v.study(doc, p)
    except StudyFileError:
        raise
    except UTMError as exc:  # a registry's or loader's own message, with the file in front
        raise type(exc)(f"{v.file}: {v.at}: {exc}") from None


class _Validator:
    def __init__(self, file: str, base: Path | None) -> None:
        self.file = file
        self.base = base
        self.at = "top level"

    # ---------------------------------------------------------------- primitives
    def fail(self, key: str, msg: str) -> StudyFileError:
        return StudyFileError(f"{self.file}: {key}: {msg}")

    def mapping(self, v: Any, key: str, allowed: Sequence[str]) -> dict[str, Any]:
        if not isinstance(v, dict):
            raise self.fail(key, f"expected a mapping of {', '.join(allowed)}, got "
                            f"{_kind(v)}")
        for k in v:
            if not isinstance(k, str) or k not in allowed:
                raise self.fail(key, f"unknown key {k!r}; expected one of: "
                                f"{', '.join(allowed)}")
        return v

    def integer(self, v: Any, key: str, lo: int, hi: int) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, f"expected an integer, got {shown(v)}")
        if not lo <= v <= hi:
            raise self.fail(key, f"{shown(v)} is out of range; expected {lo} to {hi}")
        return v

    def number(self, v: Any, key: str, lo: float, hi: float = MAX_SUMMED, *,
               lo_open: bool = False, unit: str = "") -> float:
        """A finite number in [lo, hi] (``(lo, hi]`` with ``lo_open``)."""
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(key, f"expected a number{unit and ' of ' + unit}, got "
                            f"{shown(v)}")
        try:
            f = float(v)
        except OverflowError:  # an integer beyond float range
            f = math.inf
        if not (math.isfinite(f) and lo <= f <= hi) or (lo_open and f == lo):
            raise self.fail(key, f"{shown(v)}: expected a finite number "
                            f"{'>' if lo_open else '>='} {lo:g} and <= {hi:g}"
                            f"{unit and ' ' + unit}")
        return f

    def text(self, v: Any, key: str) -> str:
        if not isinstance(v, str) or not v.strip():
            raise self.fail(key, f"expected a non-empty string, got {shown(v)}")
        return v.strip()

    def boolean(self, v: Any, key: str) -> bool:
        if not isinstance(v, bool):
            raise self.fail(key, f"expected true or false, got {shown(v)}")
        return v

    def cells(self, counts: Sequence[tuple[str, int]]) -> int:
        """The number of cells (the product of the axes' lengths), refused above
        :data:`~utm_toolkit.io.limits.MAX_STUDY_CELLS` before any value is checked."""
        n = math.prod(c for _, c in counts)
        if n > MAX_STUDY_CELLS:
            axes = " x ".join(f"{c} {k}" for k, c in counts)
            raise self.fail("grid", f"{axes} = {n} cells; a study may have at most "
                            f"{MAX_STUDY_CELLS}")
        return n

    def runs_total(self, n: int, what: str) -> None:
        """Refuse a study of more than :data:`~utm_toolkit.io.limits.MAX_STUDY_RUNS`
        runs before any world is loaded."""
        if n > MAX_STUDY_RUNS:
            raise self.fail("top level", f"{what} = {n} runs; a study may have at most "
                            f"{MAX_STUDY_RUNS}")

    def values(self, v: Any, key: str) -> list[Any]:
        """A grid axis: a list (or one value standing for a list of one), never empty."""
        vals = v if isinstance(v, list) else [v]
        if not vals:
            raise self.fail(key, "is empty; give at least one value")
        if len(vals) > MAX_GRID_VALUES:
            raise self.fail(key, f"{len(vals)} values; at most {MAX_GRID_VALUES}")
        return vals

    def unique(self, vals: Sequence[Any], key: str) -> None:
        seen: list[Any] = []
        for x in vals:
            if x in seen:
                raise self.fail(key, f"{shown(x)} is listed twice")
            seen.append(x)

    def file_name(self, v: Any, key: str) -> str:
        """A file named in the study, relative to the study file's folder; must exist."""
        s = self.text(v, key)
        p = Path(s).expanduser()
        if not p.is_absolute() and self.base is not None:
            p = self.base / p
        if not p.exists():
            raise self.fail(key, f"file {s!r} does not exist")
        return str(p.resolve())

    # ---------------------------------------------------------------- parts
    def world(self, v: Any, key: str) -> WorldSpec:
        if isinstance(v, str):
            v = {"source": v}
        d = self.mapping(v, key, WORLD_KEYS)
        if "source" not in d:
            raise self.fail(key, "needs 'source' (a world source, e.g. city:7:300)")
        given = self.text(d["source"], f"{key}.source")
        # A file or folder is named relative to the study file; specs (city:..., helsinki)
        # and missing paths stay as given (the loader says what it expected).
        cand = Path(given).expanduser()
        if not cand.is_absolute() and self.base is not None:
            cand = self.base / cand
        src = str(cand.resolve()) if cand.exists() else given
        name = self.text(d.get("name", given), f"{key}.name")
        opts: dict[str, Any] = {}
        for k, hi in (("resolution_m", MAX_RESOLUTION_M), ("level_height_m", MAX_ALTITUDE_M),
                      ("default_height_m", MAX_ALTITUDE_M)):
            if k in d:
                opts[k] = self.number(d[k], f"{key}.{k}", 0.0, hi, lo_open=True, unit="m")
        if "levels" in d:
            lv = d["levels"]
            if isinstance(lv, list):
                if len(lv) > MAX_LEVELS:
                    raise self.fail(f"{key}.levels", f"{len(lv)} levels; at most {MAX_LEVELS}")
                opts["levels"] = tuple(self.number(x, f"{key}.levels", 0.0, MAX_ALTITUDE_M,
                                                   unit="m") for x in lv)
            else:
                opts["levels"] = self.text(lv, f"{key}.levels")
        if "origin" in d:
            o = d["origin"]
            if not isinstance(o, list) or len(o) not in (2, 3):
                raise self.fail(f"{key}.origin", f"expected [x, y] in metres, got "
                                f"{shown(o)}")
            opts["origin"] = tuple(self.number(x, f"{key}.origin", -MAX_COORD_M, MAX_COORD_M,
                                               unit="m") for x in o)
        if "bbox" in d:
            from ..geometry.georef import parse_bbox

            b = d["bbox"]
            text = ",".join(str(x) for x in b) if isinstance(b, list) else str(b)
            self.at = f"{key}.bbox"
            opts["bbox"] = parse_bbox(text)
        return WorldSpec(src, name, tuple(sorted(opts.items())))

    def configs(self, v: Any, key: str, what: str) -> list[tuple[str, dict[str, Any]]]:
        if not isinstance(v, list) or not v:
            raise self.fail(key, f"expected a non-empty list of {what} (a name, or "
                            "{name: NAME, options: {...}})")
        if len(v) > MAX_CONFIGS:
            raise self.fail(key, f"{len(v)} {what}; at most {MAX_CONFIGS}")
        out: list[tuple[str, dict[str, Any]]] = []
        for i, item in enumerate(v):
            k = f"{key}[{i}]"
            if isinstance(item, str):
                out.append((self.text(item, k), {}))
                continue
            d = self.mapping(item, k, ("name", "options"))
            if "name" not in d:
                raise self.fail(k, "needs 'name'")
            opts = d.get("options", {}) or {}
            if not isinstance(opts, dict) or not all(isinstance(o, str) for o in opts):
                raise self.fail(f"{k}.options", f"expected a mapping of option names to "
                                f"values, got {_kind(opts)}")
            for o, val in opts.items():
                if not isinstance(val, str | int | float | bool):
                    raise self.fail(f"{k}.options.{o}", f"expected a number, string or "
                                    f"boolean, got {_kind(val)}")
            out.append((self.text(d["name"], f"{k}.name"), dict(opts)))
        return out

    # ---------------------------------------------------------------- the study
    def study(self, doc: Any, path: Path | None) -> PlannerStudy | TrafficStudy:
        if not isinstance(doc, dict):
            raise StudyFileError(f"{self.file}: expected a mapping with keys study, kind, "
                                 f"worlds, ... at the top level, got {_kind(doc)}")
        kind = doc.get("kind")
        if kind not in KINDS:
            raise self.fail("kind", f"{kind!r}: expected one of: {', '.join(KINDS)}")
        d = self.mapping(doc, "top level", TOP_KEYS[kind])
        for req in ("study", "worlds") + (("planners",) if kind == "planners" else
                                          ("strategies", "grid")):
            if req not in d:
                raise self.fail("top level", f"missing key {req!r}")
        name = self.text(d["study"], "study")
        worlds_raw = d["worlds"]
        if not isinstance(worlds_raw, list) or not worlds_raw:
            raise self.fail("worlds", "expected a non-empty list of world sources")
        worlds = [self.world(w, f"worlds[{i}]") for i, w in enumerate(worlds_raw)]
        self.unique([w.name for w in worlds], "worlds (names)")
        runs = self.integer(d.get("runs", 1), "runs", 1, MAX_REPETITIONS)
        seed = self.integer(d.get("seed", 0), "seed", 0, 2**31 - 1 - MAX_REPETITIONS)
        batch_raw = d.get("batch", "auto")
        batch = None if batch_raw == "auto" else self.integer(batch_raw, "batch", 1, 100_000)
        desc = str(d.get("description", "") or "")
        grid = self.mapping(d.get("grid", {}) or {}, "grid", GRID_KEYS[kind])
        common = dict(name=name, worlds=tuple(worlds), runs=runs, seed=seed, batch=batch,
                      description=desc, path=path)
        if kind == "planners":
            return self.planner_study(d, grid, common)
        return self.traffic_study(d, grid, common)

    def optional(self, values: list[Any], key: str, read: Callable[[Any], str]
                 ) -> list[str | None]:
        """A grid axis of names (each checked by ``read``) or None, every value once."""
        out: list[str | None] = [None if v is None else read(v) for v in values]
        self.unique(out, key)
        return out

    def constraint_files(self, values: list[Any]) -> list[str | None]:
        """``grid.constraints``: constraints files (each read now, a bad feature named in
        one line), None for none."""
        from ..geometry.constraints import read_constraints

        def read(v: Any) -> str:
            name = self.file_name(v, "grid.constraints")
            self.at = "grid.constraints"
            read_constraints(name)
            return name

        return self.optional(values, "grid.constraints", read)

    def regulations(self, values: list[Any]) -> list[str | None]:
        """``grid.regulation``: profile names or files (checked now), None for none."""
        from ..geometry.regulations import get_profile

        def read(r: Any) -> str:
            s = self.text(r, "grid.regulation")
            if s.lower().endswith((".yaml", ".yml", ".json")):
                s = self.file_name(s, "grid.regulation")
            self.at = "grid.regulation"
            get_profile(s)
            return s

        return self.optional(values, "grid.regulation", read)

    def planner_study(self, d: dict[str, Any], grid: dict[str, Any],
                      common: dict[str, Any]) -> PlannerStudy:
        from ..compare.run import normalize_planners
        from ..planners.base import Airspace

        specs = self.configs(d["planners"], "planners", "planners")
        margin_vals = self.values(grid.get("margin_m", 0.0), "grid.margin_m")
        air_vals = self.values(grid.get("airspace", "levels"), "grid.airspace")
        reg_vals = self.values(grid.get("regulation"), "grid.regulation")
        n_cells = self.cells([("worlds", len(common["worlds"])), ("margins", len(margin_vals)),
                              ("airspaces", len(air_vals)), ("regulations", len(reg_vals))])
        if "pairs" in d and "pairs_file" in d:
            raise self.fail("pairs", "give pairs or pairs_file, not both")
        if "pairs_file" not in d:
            n_pairs = self.integer(d.get("pairs", 10), "pairs", 1, MAX_PAIRS)
            self.runs_total(n_cells * n_pairs * len(specs) * common["runs"],
                            f"{n_cells} cells x {n_pairs} pairs x {len(specs)} planners x "
                            f"{common['runs']} runs")
        self.at = "planners"
        configs = normalize_planners(specs)
        margins = [self.number(m, "grid.margin_m", 0.0, MAX_MARGIN_M, unit="m")
                   for m in margin_vals]
        self.unique(margins, "grid.margin_m")
        airspaces = []
        for a in air_vals:
            self.at = "grid.airspace"
            airspaces.append(str(Airspace.parse(self.text(a, "grid.airspace"))))
        self.unique(airspaces, "grid.airspace")
        regs = self.regulations(reg_vals)
        # Every planner in every airspace of the grid, or a cell would compare problems.
        for c in configs:
            specs = c.make().specs
            for a in airspaces:
                why = specs.refuses(c.label, a, "grid.airspace")
                if why is not None:
                    raise self.fail("planners", why)
        pairs_file = None
        pairs: int | None = None
        if "pairs_file" in d:
            pairs_file = self.file_name(d["pairs_file"], "pairs_file")
            from ..compare.scenario import load_pairs_file

            self.at = "pairs_file"
            n_pairs = len(load_pairs_file(pairs_file))
            self.runs_total(n_cells * n_pairs * len(configs) * common["runs"],
                            f"{n_cells} cells x {n_pairs} pairs x {len(configs)} planners x "
                            f"{common['runs']} runs")
        else:
            pairs = n_pairs
        # the planners' own bound (a worker refuses more): checked here, before any work
        budget = self.number(d.get("time_budget_s", 10.0), "time_budget_s", 0.0,
                             MAX_TIME_BUDGET_S, lo_open=True, unit="s")
        smooth = self.boolean(d.get("smooth", True), "smooth")
        return PlannerStudy(**common, planners=tuple(configs), margins_m=tuple(margins),
                            airspaces=tuple(airspaces), regulations=tuple(regs), pairs=pairs,
                            pairs_file=pairs_file, time_budget_s=budget, smooth=smooth)

    def traffic_study(self, d: dict[str, Any], grid: dict[str, Any],
                      common: dict[str, Any]) -> TrafficStudy:
        from ..traffic.profile import Speeds
        from ..traffic.separation import check_separation
        from ..traffic.strategies import make_strategy

        specs = self.configs(d["strategies"], "strategies", "traffic strategies")
        if "flights" not in grid:
            raise self.fail("grid", "missing key 'flights' (the demand levels)")
        raw = grid.get("separation", [[30.0, 10.0]])
        if isinstance(raw, list) and len(raw) == 2 and all(
                isinstance(x, int | float) and not isinstance(x, bool) for x in raw):
            raw = [raw]  # one pair [H, V] given alone is one value, not two
        flight_vals = self.values(grid["flights"], "grid.flights")
        sep_vals = self.values(raw, "grid.separation")
        margin_vals = self.values(grid.get("margin_m", 2.0), "grid.margin_m")
        reg_vals = self.values(grid.get("regulation"), "grid.regulation")
        con_vals = self.values(grid.get("constraints"), "grid.constraints")
        shift_vals = self.values(grid.get("publish_shift_s", 0.0), "grid.publish_shift_s")
        n_cells = self.cells([("worlds", len(common["worlds"])), ("margins", len(margin_vals)),
                              ("regulations", len(reg_vals)), ("separations", len(sep_vals)),
                              ("flights", len(flight_vals))]
                             + [(what, len(vals)) for key, what, vals in (
                                 ("constraints", "constraints", con_vals),
                                 ("publish_shift_s", "publication shifts", shift_vals))
                                if key in grid])
        self.runs_total(n_cells * len(specs) * common["runs"],
                        f"{n_cells} cells x {len(specs)} strategies x {common['runs']} runs")
        strategies = []
        for i, (name, opts) in enumerate(specs):
            self.at = f"strategies[{i}]"
            make_strategy(name, **opts)
            strategies.append(StrategyConfig(name, opts))
        self.unique([s.label for s in strategies], "strategies")
        flights = [self.integer(f, "grid.flights", 1, MAX_FLIGHTS) for f in flight_vals]
        self.unique(flights, "grid.flights")
        seps = []
        for s in sep_vals:
            parts = s.split(",") if isinstance(s, str) else s
            if not isinstance(parts, list) or len(parts) != 2:
                raise self.fail("grid.separation", f"{s!r}: expected [H, V] in metres (or "
                                "'H,V'), e.g. [[30, 10], [50, 15]]")
            self.at = "grid.separation"
            h, v = check_separation(*(_float(x) for x in parts))
            seps.append((h, v))
        self.unique(seps, "grid.separation")
        margins = [self.number(m, "grid.margin_m", 0.0, MAX_MARGIN_M, unit="m")
                   for m in margin_vals]
        self.unique(margins, "grid.margin_m")
        regs = self.regulations(reg_vals)
        cons = self.constraint_files(con_vals)
        shifts = [self.number(v, "grid.publish_shift_s", -MAX_DURATION_S, MAX_DURATION_S,
                              unit="s") for v in shift_vals]
        self.unique(shifts, "grid.publish_shift_s")
        if any(shifts) and cons == [None]:
            raise self.fail("grid.publish_shift_s", "shifts publications of constraints: "
                            "give grid.constraints too")
        dem = self.mapping(d.get("demand", {}) or {}, "demand", DEMAND_KEYS)
        ports: int | str = 40
        if "vertiports" in dem:
            vp = dem["vertiports"]
            if isinstance(vp, str):
                ports = self.file_name(vp, "demand.vertiports")
                from ..traffic.demand import read_vertiports

                self.at = "demand.vertiports"
                read_vertiports(ports)
            else:
                ports = self.integer(vp, "demand.vertiports", 2, MAX_VERTIPORTS)
        arrivals = self.text(dem.get("arrivals", "uniform"), "demand.arrivals")
        if arrivals not in ("uniform", "poisson"):
            raise self.fail("demand.arrivals", f"{arrivals!r}: expected uniform or poisson")
        pri_raw = dem.get("priorities", {0: 0.8, 1: 0.15, 2: 0.05})
        if not isinstance(pri_raw, dict) or not pri_raw:
            raise self.fail("demand.priorities", "expected a mapping PRIORITY: SHARE, e.g. "
                            "{0: 0.8, 1: 0.2}")
        if len(pri_raw) > MAX_PRIORITY + 1:
            raise self.fail("demand.priorities", f"{len(pri_raw)} classes; at most "
                            f"{MAX_PRIORITY + 1}")
        pri: dict[int, float] = {}
        for k, share in pri_raw.items():
            kk = check_number(k, "priority", 0, MAX_PRIORITY, integer=True,
                              error=lambda m: self.fail("demand.priorities", m))
            if kk in pri:
                raise self.fail("demand.priorities", f"priority {kk} is listed twice")
            # shares are summed and normalised: each finite and bounded, so is their sum
            pri[kk] = self.number(share, f"demand.priorities.{kk}", 0.0, MAX_SUMMED)
        if sum(pri.values()) <= 0:
            raise self.fail("demand.priorities", "the shares are all zero")
        demand = DemandSpec(
            window_s=self.number(dem.get("window_s", 900.0), "demand.window_s", 0.0,
                                 MAX_DURATION_S, lo_open=True, unit="s"),
            vertiports=ports,
            vertiport_spacing_m=self.number(dem.get("vertiport_spacing_m", 60.0),
                                            "demand.vertiport_spacing_m", 0.0, MAX_SIZE_M,
                                            unit="m"),
            arrivals=arrivals, priorities=tuple(sorted(pri.items())))
        vehicle = self.text(d.get("vehicle", "ardrone2"), "vehicle")
        if vehicle.lower().endswith((".yaml", ".yml")):
            vehicle = self.file_name(vehicle, "vehicle")
        cruise = d.get("cruise_speed_m_s")
        cruise_f = None if cruise is None else self.number(
            cruise, "cruise_speed_m_s", MIN_CRUISE_SPEED_M_S, 100.0, unit="m/s")
        self.at = "vehicle"
        Speeds.of_vehicle(vehicle, cruise_f)
        resolution = self.number(d.get("resolution_m", 0.0), "resolution_m", 0.0,
                                 MAX_RESOLUTION_M, unit="m (0: automatic)")
        if 0 < resolution < MIN_RESOLUTION_M:
            raise self.fail("resolution_m", f"{resolution:g}: expected 0 (automatic) or a "
                            f"number of m >= {MIN_RESOLUTION_M:g}")
        return TrafficStudy(
            **common, strategies=tuple(strategies), flights=tuple(flights),
            separations=tuple(seps), margins_m=tuple(margins), regulations=tuple(regs),
            demand=demand,
            max_delay_s=self.number(d.get("max_delay_s", 600.0), "max_delay_s", 0.0,
                                    MAX_DURATION_S, unit="s"),
            vehicle=vehicle, cruise_speed_m_s=cruise_f, resolution_m=resolution,
            constraints=tuple(cons), publish_shifts_s=tuple(shifts))


def _float(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan  # check_separation names the value


def _kind(v: Any) -> str:
    if v is None:
        return "nothing"
    if isinstance(v, dict):
        return "a mapping"
    if isinstance(v, list):
        return "a list"
    if isinstance(v, str):
        return f"the string {v!r}"
    return f"{type(v).__name__} {v!r}"
