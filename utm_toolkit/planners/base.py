"""The planner interface: Problem, PlanResult, option specs and the Planner protocol.

Every planner, built in or from a plugin, is a class with a ``name``, a tuple of
:class:`Option` specs and ``plan(problem) -> PlanResult``. It is constructed with its options
as keyword arguments (validated against the specs by :class:`BasePlanner`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ..errors import InputError, unknown_name

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.grid import OccupancyGrid
    from ..geometry.world import World

Point3 = tuple[float, float, float]

#: Status values of a PlanResult.
SOLVED, NO_PATH, TIMEOUT, FAILED = "solved", "no_path", "timeout", "failed"
STATUSES = (SOLVED, NO_PATH, TIMEOUT, FAILED)


def parse_point(value: Sequence[float] | str, what: str) -> Point3:
    """A finite 3D point from a sequence or an ``"X,Y,Z"`` string.

    Raises
    ------
    InputError
        Naming ``what`` when the value is not three finite numbers.
    """
    if isinstance(value, str):
        parts = [p.strip() for p in value.split(",")]
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise InputError(
                f"{what} {value!r} is not numeric; expected X,Y,Z in metres, e.g. 10,20,0"
            ) from None
    else:
        try:
            nums = [float(v) for v in value]
        except (TypeError, ValueError):
            raise InputError(f"{what} {value!r} is not numeric; expected three numbers") from None
    if len(nums) != 3:
        raise InputError(f"{what} {value!r} has {len(nums)} coordinates; expected X,Y,Z")
    if not all(math.isfinite(v) for v in nums):
        raise InputError(f"{what} {value!r} has a NaN or infinite coordinate")
    return (nums[0], nums[1], nums[2])


@dataclass(frozen=True)
class Problem:
    """A planning query.

    Parameters
    ----------
    start, goal
        World points (x, y, z) in metres; z = 0 is on the ground (vertical take-off/landing).
    grid
        Occupancy grid to plan on (grid planners). Built from ``world`` when absent.
    world
        Geometric world (buildings); used for certification and by geometric planners.
    margin_m
        Minimum clearance (m) the route must keep from every building (3D distance).
    regulation
        Name of a regulation profile giving per-building margins (geometry issue); when set
        it takes precedence over ``margin_m`` for worlds that know element kinds.
    time_budget_s
        Wall-clock budget for planning (s), > 0.
    seed
        Seed for any randomness.
    """

    start: Point3
    goal: Point3
    grid: OccupancyGrid | None = None
    world: World | None = None
    margin_m: float = 0.0
    regulation: str | None = None
    time_budget_s: float = 10.0
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", parse_point(self.start, "start"))
        object.__setattr__(self, "goal", parse_point(self.goal, "goal"))
        m = float(self.margin_m)
        if not math.isfinite(m) or m < 0:
            raise InputError(f"margin {self.margin_m!r} must be a finite number of metres >= 0")
        object.__setattr__(self, "margin_m", m)
        tb = float(self.time_budget_s)
        if not (tb > 0) or math.isnan(tb):
            raise InputError(f"time budget {self.time_budget_s!r} must be > 0 s")
        object.__setattr__(self, "time_budget_s", tb)
        if self.grid is None and self.world is None:
            raise InputError("a Problem needs a grid or a world to plan in")


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns. ``waypoints`` are world metres, ``length_m`` is the contract's
    route length (sum of Euclidean segment lengths, take-off and landing included)."""

    planner: str
    status: str
    waypoints: tuple[Point3, ...] = ()
    length_m: float = math.inf
    time_ms: float = 0.0
    expansions: int | None = None
    margin_m: float = 0.0
    min_clearance_m: float | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    message: str = ""
    #: Planner-specific extras (level chosen, states sampled, ...), JSON-serialisable.
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.status not in STATUSES:
            raise ValueError(f"status {self.status!r} not in {STATUSES}")
        wps = tuple((float(p[0]), float(p[1]), float(p[2])) for p in self.waypoints)
        object.__setattr__(self, "waypoints", wps)

    @property
    def solved(self) -> bool:
        return self.status == SOLVED

    @property
    def path(self) -> np.ndarray:
        """Waypoints as an ``(N, 3)`` float array (m)."""
        return np.asarray(self.waypoints, dtype=float).reshape(-1, 3)

    def to_json(self) -> dict[str, Any]:
        """The ``utm plan --json`` object (DESIGN.md contract), plus ``options``/``info``."""

        def num(v: float | None) -> float | None:
            return None if v is None or not math.isfinite(v) else float(v)

        return {
            "planner": self.planner,
            "status": self.status,
            "length_m": num(self.length_m) if self.solved else None,
            "time_ms": float(self.time_ms),
            "expansions": self.expansions,
            "waypoints": [list(p) for p in self.waypoints],
            "margin_m": float(self.margin_m),
            "min_clearance_m": num(self.min_clearance_m),
            "options": dict(self.options),
            "message": self.message,
            "info": dict(self.info),
        }

    @staticmethod
    def from_json(obj: Mapping[str, Any]) -> PlanResult:
        """Inverse of :meth:`to_json` (for route files)."""
        try:
            length = obj.get("length_m")
            return PlanResult(
                planner=str(obj["planner"]),
                status=str(obj["status"]),
                waypoints=tuple(tuple(p) for p in obj.get("waypoints", ())),  # type: ignore[misc]
                length_m=math.inf if length is None else float(length),
                time_ms=float(obj.get("time_ms", 0.0)),
                expansions=obj.get("expansions"),
                margin_m=float(obj.get("margin_m", 0.0)),
                min_clearance_m=obj.get("min_clearance_m"),
                options=dict(obj.get("options", {})),
                message=str(obj.get("message", "")),
                info=dict(obj.get("info", {})),
            )
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise InputError(f"route JSON is malformed: {exc}") from None


def route_length(waypoints: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Sum of Euclidean segment lengths (m) of a polyline."""
    p = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@dataclass(frozen=True)
class Option:
    """A typed planner option with its default and documentation."""

    name: str
    type: type
    default: Any
    doc: str
    choices: tuple[Any, ...] | None = None
    min: float | None = None
    max: float | None = None

    def validate(self, value: Any, planner: str) -> Any:
        """Coerce and check ``value``; raise InputError naming planner, option and range."""
        where = f"option {self.name!r} of planner {planner!r}"
        if self.type is bool:
            if isinstance(value, str):
                low = value.strip().lower()
                if low in ("1", "true", "yes", "on"):
                    value = True
                elif low in ("0", "false", "no", "off"):
                    value = False
                else:
                    raise InputError(f"{where}: {value!r} is not a boolean (true/false)")
            elif not isinstance(value, bool | np.bool_):
                raise InputError(f"{where}: {value!r} is not a boolean (true/false)")
            value = bool(value)
        elif self.type in (int, float):
            if isinstance(value, bool):
                raise InputError(f"{where}: expected {self.type.__name__}, got {value!r}")
            try:
                num = float(value)
            except (TypeError, ValueError):
                raise InputError(f"{where}: expected {self.type.__name__}, got {value!r}") from None
            if math.isnan(num):
                raise InputError(f"{where}: expected {self.type.__name__}, got NaN")
            if self.type is int:
                if num != int(num):
                    raise InputError(f"{where}: expected an integer, got {value!r}")
                value = int(num)
            else:
                value = num
            if self.min is not None and value < self.min:
                raise InputError(f"{where}: {value} is below the minimum {self.min}")
            if self.max is not None and value > self.max:
                raise InputError(f"{where}: {value} is above the maximum {self.max}")
        elif self.type is str and not isinstance(value, str):
            raise InputError(f"{where}: expected a string, got {value!r}")
        if self.choices is not None and value not in self.choices:
            raise InputError(
                f"{where}: {value!r} is not one of {', '.join(map(str, self.choices))}"
            )
        return value


@runtime_checkable
class Planner(Protocol):
    """What the registry accepts: a class with these attributes, constructed with options."""

    name: ClassVar[str]
    options: ClassVar[tuple[Option, ...]]

    def plan(self, problem: Problem) -> PlanResult: ...


class BasePlanner:
    """Convenience base: validates keyword options against ``options`` at construction.

    Subclasses set ``name``, ``options`` and implement ``plan``. Validated options are in
    ``self.config`` (a dict with every option, defaults filled in).
    """

    name: ClassVar[str] = ""
    options: ClassVar[tuple[Option, ...]] = ()
    #: One line shown by ``utm planners``.
    summary: ClassVar[str] = ""

    def __init__(self, **opts: Any) -> None:
        specs = {o.name: o for o in self.options}
        unknown = [k for k in opts if k not in specs]
        if unknown:
            valid = list(specs) or ["(none)"]
            raise unknown_name(f"option of planner {self.name!r}:", unknown[0], valid)
        cfg = {o.name: o.default for o in self.options}
        for k, v in opts.items():
            cfg[k] = specs[k].validate(v, self.name)
        self.config: dict[str, Any] = cfg

    def plan(self, problem: Problem) -> PlanResult:  # pragma: no cover - abstract
        raise NotImplementedError

    def result(self, problem: Problem, status: str, **kw: Any) -> PlanResult:
        """Build a PlanResult with this planner's name, options and the problem's margin."""
        kw.setdefault("margin_m", problem.margin_m)
        return PlanResult(planner=self.name, status=status, options=dict(self.config), **kw)
