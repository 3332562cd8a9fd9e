"""The planner contract: Problem, PlanResult, Status, declared capabilities, the protocol.

Every planner, built in or from a plugin, is a class with a ``name``, a tuple of
:class:`Option` specs, declared :class:`PlannerSpecs`, and three methods (OMPL's
``setup()``/``solve()``/``clear()`` idea):

- ``prepare(problem)``: the expensive per-world work (rasterising, inflating, distance
  fields), done once and cached on the world or grid (:mod:`utm_toolkit.geometry.derived`),
  so any instance with the same settings reuses it; not counted in ``time_budget_s``;
- ``plan(problem) -> PlanResult``: one query, within ``problem.time_budget_s`` (a planner
  that runs out returns :attr:`Status.TIMEOUT`); it calls ``prepare`` itself when needed;
- ``clear()``: forget this instance's own state (workspaces); the next query starts afresh.

Instances are constructed with their options as keyword arguments, validated against the
specs by :class:`BasePlanner`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from ..errors import InputError, PlanningError
from ..geometry.freespace.budget import DEFAULT_LEVELS as _DEFAULT_LEVELS
from ..io.inputs import shown
from ..io.limits import MAX_COORD_M, MAX_TIME_BUDGET_S
from ..options import Option, configure

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.clearance import Certification, ClearanceModel
    from ..geometry.grid import OccupancyGrid
    from ..geometry.regulations import Profile
    from ..geometry.world import World

Point3 = tuple[float, float, float]


class Status(StrEnum):
    """How a planning query ended. A ``str`` enum: ``Status.SOLVED == "solved"``."""

    SOLVED = "solved"
    NO_PATH = "no_path"  # proven (grid planners) or found impossible (margin, bounds)
    TIMEOUT = "timeout"  # the time or work budget ran out first
    FAILED = "failed"  # the planner crashed or returned a route it could not repair
    INVALID_START = "invalid_start"  # the start is outside, in an obstacle or its margin
    INVALID_GOAL = "invalid_goal"  # likewise the goal

    def __repr__(self) -> str:  # messages print the value, as when statuses were strings
        return repr(self.value)

    @classmethod
    def parse(cls, value: Any, what: str = "status") -> Status:
        """A Status from its value, or an InputError listing the valid ones."""
        try:
            return cls(str(value))
        except ValueError:
            raise InputError(f"{what} {value!r} is not one of "
                             f"{', '.join(s.value for s in cls)}") from None


SOLVED, NO_PATH, TIMEOUT, FAILED = Status.SOLVED, Status.NO_PATH, Status.TIMEOUT, Status.FAILED
INVALID_START, INVALID_GOAL = Status.INVALID_START, Status.INVALID_GOAL
STATUSES = tuple(Status)


class Termination:
    """When a query must stop (OMPL's ``PlannerTerminationCondition``): at a deadline, after
    a work budget (in the planner's own unit of work: expansions, validity checks), when an
    external ``stop`` event is set, whichever comes first.

    Parameters
    ----------
    deadline
        ``time.perf_counter()`` value at which the query's time is up (inf: none).
    max_work
        Work units after which the query stops (0: no work budget).
    stop
        A ``threading.Event`` (or anything with ``is_set()``) another thread may set.
    """

    __slots__ = ("deadline", "max_work", "stop", "work")

    def __init__(self, deadline: float = math.inf, max_work: int = 0,
                 stop: Any | None = None) -> None:
        self.deadline = float(deadline)
        self.max_work = int(max_work)
        self.stop = stop
        self.work = 0

    @classmethod
    def timed(cls, seconds: float, **kw: Any) -> Termination:
        """A termination ``seconds`` from now."""
        return cls(time.perf_counter() + float(seconds), **kw)

    def __call__(self) -> bool:
        """Whether the query must stop now."""
        return (time.perf_counter() >= self.deadline
                or (self.max_work > 0 and self.work >= self.max_work)
                or (self.stop is not None and bool(self.stop.is_set())))

    def count(self, n: int = 1) -> bool:
        """Record ``n`` units of work; whether the query must stop now."""
        self.work += int(n)
        return self()

    def time_left(self) -> float:
        """Seconds (>= 0) until the deadline (inf without one)."""
        return max(self.deadline - time.perf_counter(), 0.0)

    @property
    def why(self) -> str:
        """What ended (or will end) the query: ``stop``, ``work budget`` or ``time budget``."""
        if self.stop is not None and bool(self.stop.is_set()):
            return "stop"
        if self.max_work > 0 and self.work >= self.max_work:
            return "work budget"
        return "time budget"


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
        raise InputError(f"{what} {shown(value)} has a NaN or infinite coordinate")
    if not all(abs(v) <= MAX_COORD_M for v in nums):  # FCL and OMPL get these numbers
        raise InputError(f"{what} {shown(value)} lies beyond +-{MAX_COORD_M:g} m of the origin")
    return (nums[0], nums[1], nums[2])


#: The paper's flight levels, for worlds and grids that do not declare any (m).
DEFAULT_LEVELS = _DEFAULT_LEVELS


@dataclass(frozen=True)
class Airspace:
    """Where a route may cruise (the "Airspace" contract), part of the problem, not a planner.

    - ``levels``: only on the flight levels (the world's, or the grid's), moving between
      them as the grid planners do (a level change between neighbouring cells); vertical
      take-off and landing columns connect the ground to a level;
    - ``band``: at any altitude in ``[min_m, max_m]``.

    ``str(a)`` is the CLI spelling: ``levels`` or ``band:MIN,MAX``.
    """

    kind: str = "levels"
    min_m: float = 0.0
    max_m: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("levels", "band"):
            raise InputError(f"airspace {self.kind!r}: expected levels or band:MIN,MAX (m)")
        if self.kind == "band":
            lo, hi = float(self.min_m), float(self.max_m)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo < 0 or not lo < hi:
                raise InputError(f"airspace band:{self.min_m:g},{self.max_m:g}: expected "
                                 "0 <= MIN < MAX metres")
            object.__setattr__(self, "min_m", lo)
            object.__setattr__(self, "max_m", hi)

    @staticmethod
    def parse(value: Airspace | str | None) -> Airspace:
        """``None``/``"levels"`` or ``"band:MIN,MAX"`` (m) -> Airspace; errors name the text.

        Examples
        --------
        >>> Airspace.parse("band:40,100")
        Airspace(kind='band', min_m=40.0, max_m=100.0)
        >>> Airspace.parse(None).kind
        'levels'
        """
        if value is None:
            return Airspace()
        if isinstance(value, Airspace):
            return value
        text = str(value).strip().lower()
        if text == "levels":
            return Airspace()
        kind, sep, rest = text.partition(":")
        if kind == "band" and sep:
            parts = rest.split(",")
            try:
                lo, hi = (float(v) for v in parts)
            except ValueError:
                raise InputError(f"airspace {value!r}: expected band:MIN,MAX with two "
                                 "numbers of metres, e.g. band:30,120") from None
            return Airspace("band", lo, hi)
        raise InputError(f"airspace {value!r}: expected levels or band:MIN,MAX (m)")

    def __str__(self) -> str:
        return "levels" if self.kind == "levels" else f"band:{self.min_m:g},{self.max_m:g}"

    def levels_within(self, levels: Sequence[float], what: str = "the world") -> tuple[float, ...]:
        """The flight levels of ``levels`` this airspace allows (all, for ``levels``; those
        inside the band otherwise); an InputError when none is left."""
        lv = tuple(float(h) for h in levels) or DEFAULT_LEVELS
        if self.kind == "band":
            lv = tuple(h for h in lv if self.min_m - 1e-9 <= h <= self.max_m + 1e-9)
        if not lv:
            raise InputError(f"airspace {self} contains no flight level of {what} "
                             f"({', '.join(f'{h:g}' for h in levels)} m)")
        return lv

    def check_world(self, bounds: Sequence[float], what: str = "the world") -> None:
        """A band must lie inside the world's altitudes ``[zmin, zmax]`` (its ceiling)."""
        if self.kind == "band":
            zmin, zmax = float(bounds[2]), float(bounds[5])
            if self.min_m < zmin - 1e-9 or self.max_m > zmax + 1e-9:
                raise InputError(f"airspace {self} is outside {what}'s altitudes "
                                 f"[{zmin:g}, {zmax:g}] m")


@dataclass(frozen=True)
class PlannerSpecs:
    """What a planner declares about itself (OMPL's ``PlannerSpecs`` idea).

    Parameters
    ----------
    deterministic
        The same problem and seed give the same route.
    optimal
        ``"lattice"``: optimal on its own lattice (grid A*); ``"asymptotic"``: converges
        to the optimum with time (RRT*, BIT*); ``"none"``.
    complete
        ``"resolution"``: finds a route on its lattice whenever one exists, so its
        ``no_path`` is a proof at that resolution; ``"probabilistic"``: finds one with
        probability -> 1 as time grows (may return ``timeout`` where no route exists);
        ``"none"``.
    airspaces
        The :class:`Problem` airspaces it honours (``"levels"``, ``"band"``).
    needs_world
        It needs ``problem.world`` (geometric planners); grid planners can plan on a grid.
    shortens
        Its routes may be shortened by the common exact-certified shortcuts (false for a
        planner whose route is the answer as it is, e.g. one on a fixed route network).
    """

    deterministic: bool = True
    optimal: str = "none"
    complete: str = "none"
    airspaces: frozenset[str] = frozenset({"levels"})
    needs_world: bool = False
    shortens: bool = True

    def __post_init__(self) -> None:
        if self.optimal not in ("lattice", "asymptotic", "none"):
            raise ValueError(f"optimal {self.optimal!r}: expected lattice, asymptotic or none")
        if self.complete not in ("resolution", "probabilistic", "none"):
            raise ValueError(f"complete {self.complete!r}: expected resolution, "
                             "probabilistic or none")
        object.__setattr__(self, "airspaces", frozenset(self.airspaces))

    def refuses(self, name: str, airspace: Airspace | str, where: str = "") -> str | None:
        """Why planner ``name`` with these specs cannot honour ``airspace`` (``where`` says
        whose airspace it is), or None when it can: the one airspace check of planning,
        comparisons and studies."""
        air = Airspace.parse(airspace)
        if air.kind in self.airspaces:
            return None
        of = f" of {where}" if where else ""
        return (f"planner {name!r} cannot honour airspace {air}{of} (it plans in "
                f"{' or '.join(sorted(self.airspaces))})")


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
        A regulation profile (name, file or :class:`~utm_toolkit.geometry.regulations.Profile`,
        resolved once here) giving per-building margins; needs a world.
    time_budget_s
        Wall-clock budget (s, > 0) of one query; preparation is not counted.
    seed
        Seed for any randomness.
    airspace
        Where the route may cruise: :class:`Airspace` or its spelling (``"levels"``, the
        default, or ``"band:MIN,MAX"``); checked against the world's altitudes.
    """

    start: Point3
    goal: Point3
    grid: OccupancyGrid | None = None
    world: World | None = None
    margin_m: float = 0.0
    regulation: Profile | str | None = None
    time_budget_s: float = 10.0
    seed: int = 0
    airspace: Airspace | str = "levels"

    def __post_init__(self) -> None:
        from ..geometry.clearance import check_margin, resolve_profile

        object.__setattr__(self, "start", parse_point(self.start, "start"))
        object.__setattr__(self, "goal", parse_point(self.goal, "goal"))
        object.__setattr__(self, "margin_m", check_margin(self.margin_m))
        try:
            tb = float(self.time_budget_s)
        except (TypeError, ValueError):
            raise InputError(f"time budget {self.time_budget_s!r} is not a number") from None
        if not (0 < tb <= MAX_TIME_BUDGET_S):  # OMPL's timers overflow on absurd budgets
            raise InputError(f"time budget {shown(self.time_budget_s)} must be > 0 s and at "
                             f"most {MAX_TIME_BUDGET_S:g} s")
        object.__setattr__(self, "time_budget_s", tb)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer):
            raise InputError(f"seed {self.seed!r} must be an integer")
        object.__setattr__(self, "seed", int(self.seed))
        if self.grid is None and self.world is None:
            raise InputError("a Problem needs a grid or a world to plan in")
        if self.regulation is not None:
            if self.world is None:
                raise InputError("a regulation needs a world with buildings (their kinds), "
                                 "not only an occupancy grid")
            object.__setattr__(self, "regulation", resolve_profile(self.regulation))
        air = Airspace.parse(self.airspace)
        object.__setattr__(self, "airspace", air)
        if self.world is not None:
            air.check_world(self.world.bounds)
        elif air.kind == "band" and self.grid is not None:
            # a grid-only problem can cruise only on its levels: the band must hold one
            air.levels_within(self.grid.levels, "the grid")

    @property
    def clearance(self) -> ClearanceModel | None:
        """The clearance model of the world, margin and regulation (None without a world)."""
        if self.world is None:
            return None
        from ..geometry.clearance import ClearanceModel

        return ClearanceModel.for_world(self.world, self.margin_m, self.profile)

    @property
    def max_margin_m(self) -> float:
        """The largest margin any obstacle has (``margin_m`` without a regulation)."""
        model = self.clearance
        return self.margin_m if model is None else model.max_margin_m

    @property
    def space(self) -> Airspace:
        """The problem's airspace (resolved in ``__post_init__``)."""
        return self.airspace  # type: ignore[return-value]

    @property
    def profile(self) -> Profile | None:
        """The resolved regulation profile (None without one)."""
        return self.regulation  # type: ignore[return-value]  # resolved in __post_init__


@dataclass(frozen=True)
class PlanResult:
    """What a planner returns. ``waypoints`` are world metres, ``length_m`` is the contract's
    route length (sum of Euclidean segment lengths, take-off and landing included).
    ``certification`` is set by :func:`~utm_toolkit.planners.certify.certify`."""

    planner: str
    status: Status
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
    certification: Certification | None = None
    #: A timed route's time at each waypoint (s from the epoch, non-decreasing); a waypoint
    #: given twice is a stop (a hover for the time between its two times). None: untimed.
    times_s: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "status", Status(self.status))
        except ValueError:
            raise ValueError(f"status {self.status!r} not in "
                             f"{[s.value for s in Status]}") from None
        wps = tuple((float(p[0]), float(p[1]), float(p[2])) for p in self.waypoints)
        object.__setattr__(self, "waypoints", wps)
        if self.times_s is not None:
            ts = tuple(float(t) for t in self.times_s)
            if len(ts) != len(wps) or not all(math.isfinite(t) for t in ts) or any(
                    b < a for a, b in zip(ts, ts[1:], strict=False)):
                raise InputError(f"times_s: expected {len(wps)} finite, non-decreasing times "
                                 f"(one per waypoint), got {shown(self.times_s)}")
            object.__setattr__(self, "times_s", ts)

    @property
    def solved(self) -> bool:
        """Whether the status is ``solved``."""
        return self.status is Status.SOLVED

    @property
    def path(self) -> np.ndarray:
        """Waypoints as an ``(N, 3)`` float array (m)."""
        return np.asarray(self.waypoints, dtype=float).reshape(-1, 3)

    def to_json(self) -> dict[str, Any]:
        """The ``utm plan --json`` object (its contract), plus ``options``, ``info``,
        ``certification``, and ``times_s`` after ``waypoints`` for a timed route."""

        def num(v: float | None) -> float | None:
            return None if v is None or not math.isfinite(v) else float(v)

        out = {
            "planner": self.planner,
            "status": self.status.value,
            "length_m": num(self.length_m) if self.solved else None,
            "time_ms": float(self.time_ms),
            "expansions": self.expansions,
            "waypoints": [list(p) for p in self.waypoints],
            **({} if self.times_s is None else {"times_s": list(self.times_s)}),
            "margin_m": float(self.margin_m),
            "min_clearance_m": num(self.min_clearance_m),
            "options": dict(self.options),
            "message": self.message,
            "info": dict(self.info),
        }
        if self.certification is not None:
            out["certification"] = self.certification.to_json()
        return out

    @staticmethod
    def from_json(obj: Mapping[str, Any]) -> PlanResult:
        """Inverse of :meth:`to_json` (for route files; the certification is not read back,
        certify the route again against its world)."""
        try:
            length = obj.get("length_m")
            return PlanResult(
                planner=str(obj["planner"]),
                status=Status.parse(obj["status"]),
                waypoints=tuple(tuple(p) for p in obj.get("waypoints", ())),  # type: ignore[misc]
                length_m=math.inf if length is None else float(length),
                time_ms=float(obj.get("time_ms", 0.0)),
                expansions=obj.get("expansions"),
                margin_m=float(obj.get("margin_m", 0.0)),
                min_clearance_m=obj.get("min_clearance_m"),
                options=dict(obj.get("options", {})),
                message=str(obj.get("message", "")),
                info=dict(obj.get("info", {})),
                times_s=None if obj.get("times_s") is None else tuple(obj["times_s"]),
            )
        except InputError as exc:
            raise InputError(f"route JSON is malformed: {exc}") from None
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise InputError(f"route JSON is malformed: {exc}") from None


def route_length(waypoints: np.ndarray | Sequence[Sequence[float]]) -> float:
    """Sum of Euclidean segment lengths (m) of a polyline.

    Examples
    --------
    Take-off to 10 m, 50 m across, landing:

    >>> route_length([(0, 0, 0), (0, 0, 10), (30, 40, 10), (30, 40, 0)])
    70.0
    """
    p = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@runtime_checkable
class Planner(Protocol):
    """What the registry accepts (see the module docstring)."""

    name: ClassVar[str]
    options: ClassVar[tuple[Option, ...]]
    specs: ClassVar[PlannerSpecs]
    summary: ClassVar[str]
    config: Mapping[str, Any]

    def prepare(self, problem: Problem) -> Any:
        """Per-world work for ``problem`` (cached on the world), outside the time budget."""

    def plan(self, problem: Problem, termination: Termination | None = None
             ) -> PlanResult:
        """Answer one query within ``termination`` (default: the problem's time budget)."""

    def clear(self) -> None:
        """Forget the instance's own state (workspaces)."""


class BasePlanner:
    """Convenience base: validated options, ``clear``, results.

    Subclasses set ``name``, ``options``, ``specs``, ``summary`` and implement ``plan`` (and
    ``prepare`` when they have per-world work). Validated options are in ``self.config``
    (every option, defaults filled in).
    """

    name: ClassVar[str] = ""
    options: ClassVar[tuple[Option, ...]] = ()
    specs: ClassVar[PlannerSpecs] = PlannerSpecs()
    #: One line shown by ``utm planners``.
    summary: ClassVar[str] = ""

    def __init__(self, **opts: Any) -> None:
        self.config: dict[str, Any] = configure(self.options, opts, f"planner {self.name!r}")

    # ------------------------------------------------------------------ contract
    def prepare(self, problem: Problem) -> Any:
        """Per-world preparation; the default has none."""
        return None

    def plan(self, problem: Problem, termination: Termination | None = None
             ) -> PlanResult:  # pragma: no cover - abstract
        """One query, ending when ``termination`` says (default: the problem's time
        budget from now; :meth:`termination`)."""
        raise NotImplementedError

    def clear(self) -> None:
        """Forget what this instance holds (its workspaces): the next query starts afresh.
        The free space it planned in is the World's (cached on it under the one cache policy
        and shared by every planner); :func:`utm_toolkit.geometry.derived.clear` forgets
        that."""

    # ------------------------------------------------------------------ helpers
    def check_airspace(self, problem: Problem) -> None:
        """Refuse a problem whose airspace this planner does not declare it can honour."""
        why = self.specs.refuses(self.name, problem.space)
        if why is not None:
            raise PlanningError(why)

    @staticmethod
    def termination(problem: Problem, given: Termination | None = None) -> Termination:
        """The query's termination: ``given``, or the problem's time budget from now."""
        return given if given is not None else Termination.timed(problem.time_budget_s)

    def invalid(self, problem: Problem, exc: Any, **kw: Any) -> PlanResult:
        """The ``invalid_start`` / ``invalid_goal`` result of an InvalidEndpointError."""
        status = INVALID_GOAL if getattr(exc, "which", "start") == "goal" else INVALID_START
        return self.result(problem, status, message=str(exc), **kw)

    def result(self, problem: Problem, status: Status | str, **kw: Any) -> PlanResult:
        """A PlanResult with this planner's name, options and the problem's (largest) margin."""
        kw.setdefault("margin_m", problem.max_margin_m)
        return PlanResult(planner=self.name, status=Status(status), options=dict(self.config),
                          **kw)
