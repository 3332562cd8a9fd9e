"""``plan_traffic``: demand in, one strategy, accepted 4D trajectories, conflicts and metrics
out; the result files of ``utm traffic --out``."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import time
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..io.inputs import read_text
from ..io.outputs import atomic_open, atomic_write, check_output_dir, jsonable
from .corridor import Corridor, build_corridor
from .demand import Demand, FlightRequest, read_demand
from .profile import LINEARISATION_M, Speeds, TimedPlan
from .separation import ConflictReport, Trajectories, check_separation, detect_conflicts

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.world import World
    from .intents import IntentSet

FLIGHT_COLUMNS = ("flight_id", "start_x", "start_y", "goal_x", "goal_y", "priority",
                  "requested_departure_s", "departure_s", "arrival_s", "delay_s", "length_m",
                  "status", "reason", "ground_delay_s", "hover_s", "extra_m", "levels_m",
                  "min_clearance_m")
TRAJECTORY_COLUMNS = ("flight_id", "t", "x", "y", "z")
#: Clearance round-off allowed when certifying a trajectory against its margin (m).
CLEARANCE_TOL_M = 1e-7
#: Robust planning holds a pad after a landing for the envelope's landing delay times this
#: plus :data:`PAD_DWELL_EXTRA_S` (its quantile comes from a few dozen landings: the tail of
#: a day's thousands is longer).
PAD_DWELL_FACTOR = 1.5
PAD_DWELL_EXTRA_S = 1.0


@dataclass(frozen=True, eq=False)
class FlightOutcome:
    """What a strategy decided for one flight.

    ``t`` (n,) s and ``xyz`` (n, 3) m are its 4D trajectory rows (empty when rejected);
    ``solo_duration_s``/``solo_length_m`` describe its solo route (NaN without one);
    ``delay_s`` is the arrival delay over flying the solo route on time.
    """

    request: FlightRequest
    status: str
    reason: str = ""
    plan: TimedPlan | None = None
    t: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    xyz: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)), repr=False)
    solo_duration_s: float = math.nan
    solo_length_m: float = math.nan
    min_clearance_m: float | None = None
    planning_ms: float = 0.0
    how: str = ""
    #: exact minimum excess (m) over the obstacles' margins (>= 0 when accepted)
    min_excess_m: float | None = None
    #: its operational intent as pieces (:mod:`.pieces`, absolute times); None until made
    pieces: np.ndarray | None = field(default=None, repr=False)

    @property
    def accepted(self) -> bool:
        """Whether the strategy accepted the flight."""
        return self.status == "accepted"

    @property
    def departure_s(self) -> float:
        """Planned take-off time (s; NaN when rejected)."""
        return self.plan.departure_s if self.plan is not None else math.nan

    @property
    def arrival_s(self) -> float:
        """Planned arrival time (s; NaN when rejected)."""
        return self.plan.arrival_s if self.plan is not None else math.nan

    @property
    def delay_s(self) -> float:
        """Arrival delay (s, >= 0) over flying the solo route on time (NaN when rejected)."""
        if self.plan is None:
            return math.nan
        return max(0.0, self.arrival_s - self.request.requested_departure_s
                   - self.solo_duration_s)

    @property
    def ground_delay_s(self) -> float:
        """Take-off time less the requested departure (s; NaN when rejected)."""
        return self.departure_s - self.request.requested_departure_s if self.plan else math.nan

    @property
    def hover_s(self) -> float:
        """Time the plan waits in the air between legs (s; NaN when rejected)."""
        return self.plan.hover_s if self.plan is not None else math.nan

    @property
    def length_m(self) -> float:
        """Length of the planned trajectory (m; NaN when rejected)."""
        return self.plan.length_m if self.plan is not None else math.nan

    @property
    def extra_m(self) -> float:
        """Planned length over the solo route's (m; NaN when rejected)."""
        return self.length_m - self.solo_length_m if self.plan is not None else math.nan

    @property
    def levels_m(self) -> tuple[float, ...]:
        """Altitudes (m) of the horizontal legs, in flight order, repeats collapsed."""
        if self.plan is None:
            return ()
        out: list[float] = []
        for leg in self.plan.legs:
            if not leg.vertical:
                z = float(leg.points[0, 2])
                if not out or out[-1] != z:
                    out.append(z)
        return tuple(out)


class TrafficContext:
    """What strategies share: the world, its clearance model and lattice, routes, speeds,
    separation, limits.

    Strategies call :meth:`solo` for a flight's corridor and solo choice, and
    :meth:`accept`/:meth:`reject` to record a decision (accept certifies the trajectory
    exactly against the clearance model, every building's own margin, no-fly elements and
    zones included, and that it stays inside the world).
    """

    def __init__(self, world: World, *, h_m: float, v_m: float, margin_m: float,
                 max_delay_s: float, speeds: Speeds, resolution_m: float = 0.0,
                 route_levels: Sequence[int] | None = None,
                 linearisation_m: float = LINEARISATION_M, regulation: Any = None,
                 cache_dir: str = "", tracking_allowance_m: tuple[float, float] = (0.0, 0.0),
                 pad_dwell_s: float = 0.0) -> None:
        from .lattice import build_lattice, traffic_model
        from .pieces import IntentShape
        from .routes import RouteFinder

        self.world = world
        self.h_m, self.v_m = h_m, v_m
        #: how far (m) a flown drone may stray from its trajectory, horizontally, vertically
        self.allowance = (float(tracking_allowance_m[0]), float(tracking_allowance_m[1]))
        #: intent buffers: half the separation plus the allowance
        self.buffer_h = h_m / 2.0 + self.allowance[0]
        self.buffer_v = v_m / 2.0 + self.allowance[1]
        #: the intents' buffers and piece sizes (:mod:`.pieces`)
        self.shape = IntentShape(self.buffer_h, self.buffer_v)
        #: what disjoint intents keep between planned trajectories at every instant (m):
        #: 2 b_h horizontally or 2 b_v vertically, so flown drones within their allowance
        #: keep (H, V)
        self.plan_h = 2.0 * self.buffer_h
        self.plan_v = 2.0 * self.buffer_v
        #: after landing a drone holds its pad this long (s) in reservations and intents
        self.pad_dwell_s = float(pad_dwell_s)
        self.model = traffic_model(world, margin_m, regulation)
        self.margin_m = self.model.margin_m
        self.max_delay_s = max_delay_s
        self.speeds = speeds
        self.linearisation_m = linearisation_m
        t0 = time.perf_counter()
        self.lattice = build_lattice(world, margin_m, resolution_m, regulation=regulation,
                                     cache_dir=cache_dir)
        self.lattice_s = time.perf_counter() - t0
        nL = self.lattice.n_levels
        if route_levels is None:
            route_levels = sorted({0, nL // 2, nL - 1})
        bad = [L for L in route_levels if not 0 <= int(L) < nL]
        if bad:
            raise InputError(f"route level {bad[0]} does not exist; the world has levels "
                             f"0..{nL - 1} ({', '.join(f'{h:g}' for h in self.lattice.levels)} m)")
        self.route_levels = tuple(int(L) for L in route_levels)
        self.finder = RouteFinder(self.lattice, self.model)
        self._corridors: dict[tuple, Corridor] = {}
        # per leg object (legs are shared by the corridors' plans): (min excess, clearance)
        self._clearance: weakref.WeakKeyDictionary[Any, tuple[float, float]] = \
            weakref.WeakKeyDictionary()
        self.route_s = 0.0
        self.certify_s = 0.0

    # ------------------------------------------------------------------ routes
    def corridor(self, req: FlightRequest) -> Corridor:
        """The corridor between the request's start and goal (built on first use, then cached)."""
        key = (round(req.start[0], 6), round(req.start[1], 6), round(req.goal[0], 6),
               round(req.goal[1], 6))
        c = self._corridors.get(key)
        if c is None:
            t0 = time.perf_counter()
            c = self._corridors[key] = build_corridor(
                self.finder, self.speeds, req.start, req.goal, self.route_levels,
                self.linearisation_m, self.pad_dwell_s, self.shape)
            self.route_s += time.perf_counter() - t0
        return c

    def solo(self, req: FlightRequest) -> tuple[Corridor, tuple[float, int, int] | None]:
        """The corridor and the solo choice ``(duration s, route, level)``: the fastest
        route flown at one level without waits (None when no route exists)."""
        corr = self.corridor(req)
        choices = corr.direct_choices()
        return corr, (choices[0] if choices else None)

    def no_route_reason(self, req: FlightRequest, corr: Corridor) -> str:
        """Why ``corr`` has no solo route: the refused take-off or landing pad, or no route on the
        searched levels."""
        from ..geometry.freespace.terminals import refusal

        lv = self.lattice.levels
        levels = list(range(self.lattice.n_levels))
        for what, p, ok in (("take-off at the start", req.start, corr.takeoff_ok),
                            ("landing at the goal", req.goal, corr.landing_ok)):
            if not ok.any():
                _, why = self.finder.pad(*p)
                return str(refusal(self.lattice, (p[0], p[1], 0.0), what, levels, why))
        return ("no route keeps the margin between start and goal on the searched levels "
                f"({', '.join(f'{lv[L]:g}' for L in self.route_levels)} m)")

    # ------------------------------------------------------------------ intents
    def pieces(self, plan: TimedPlan) -> np.ndarray:
        """The operational intent of a plan as pieces (:func:`.pieces.plan_pieces`): its
        moves, its hovers and its pad dwell after landing."""
        from .pieces import plan_pieces

        return plan_pieces(plan, self.linearisation_m, self.shape, self.pad_dwell_s)

    # ------------------------------------------------------------------ decisions
    def reject(self, req: FlightRequest, reason: str, solo: tuple[float, int, int] | None,
               t0: float, corr: Corridor | None = None) -> FlightOutcome:
        """A rejected outcome for ``req`` with ``reason``.

        Parameters
        ----------
        solo
            The solo choice ``(duration s, route, level)``, whose duration and length (m) the
            outcome records; None when there is no route.
        t0
            ``time.perf_counter()`` when planning of the flight began (for ``planning_ms``).
        corr
            The request's corridor, if already at hand.
        """
        dur = solo[0] if solo else math.nan
        length = math.nan
        if solo is not None:
            corr = corr or self.corridor(req)
            length = corr.direct_plan(solo[1], solo[2], 0.0).length_m
        return FlightOutcome(req, "rejected", reason, solo_duration_s=dur, solo_length_m=length,
                             planning_ms=(time.perf_counter() - t0) * 1e3)

    def accept(self, req: FlightRequest, corr: Corridor, plan: TimedPlan,
               solo: tuple[float, int, int], t0: float, how: str = "direct",
               pieces: np.ndarray | None = None) -> FlightOutcome:
        """Certify ``plan`` (margin by exact clearance, inside the world) and accept it
        (with its intent's ``pieces`` when the strategy made them)."""
        t, p = plan.rows(self.linearisation_m)
        clearance = self.certify(plan)
        solo_len = corr.direct_plan(solo[1], solo[2], 0.0).length_m
        ms = (time.perf_counter() - t0) * 1e3
        xmin, ymin, _, xmax, ymax, zmax = self.world.bounds
        eps = 1e-9
        inside = bool(np.all((p[:, 0] >= xmin - eps) & (p[:, 0] <= xmax + eps)
                             & (p[:, 1] >= ymin - eps) & (p[:, 1] <= ymax + eps)
                             & (p[:, 2] >= -eps) & (p[:, 2] <= zmax + eps)))
        excess = self.excess(plan)
        if excess < -CLEARANCE_TOL_M or not inside:
            why = (f"its trajectory came {-excess:.3f} m inside a building's margin "
                   f"(clearance {clearance:.3f} m)" if inside else
                   "its trajectory leaves the world's bounds")
            return FlightOutcome(req, "rejected", why, solo_duration_s=solo[0],
                                 solo_length_m=solo_len, planning_ms=ms)
        return FlightOutcome(req, "accepted", "", plan, t, p, solo[0], solo_len,
                             None if math.isinf(clearance) else clearance, ms, how,
                             None if math.isinf(excess) else excess, pieces)

    def _legs(self, plan: TimedPlan) -> list[tuple[float, float]]:
        """``(min excess, min clearance)`` (m) of each leg of ``plan``, exact against the
        clearance model and the buildings (cached per leg)."""
        t0 = time.perf_counter()
        todo = [leg for leg in plan.legs if leg not in self._clearance]
        if todo:
            a = np.concatenate([leg.points[:-1] for leg in todo])
            b = np.concatenate([leg.points[1:] for leg in todo])
            e = self.model.excess_segments(a, b)
            d = (np.asarray(self.world.segments_clearance(a, b), dtype=float)
                 if self.world.buildings else np.full(len(a), math.inf))
            k = 0
            for leg in todo:
                n = len(leg.points) - 1
                self._clearance[leg] = (float(e[k:k + n].min()), float(d[k:k + n].min()))
                k += n
        self.certify_s += time.perf_counter() - t0
        return [self._clearance[leg] for leg in plan.legs]

    def certify(self, plan: TimedPlan) -> float:
        """Exact minimum clearance (m) of every leg of ``plan`` to the buildings."""
        return min(c for _, c in self._legs(plan))

    def excess(self, plan: TimedPlan) -> float:
        """Exact minimum excess (m) of ``plan`` over its obstacles' margins (>= 0: every
        building's own margin, no-fly elements and zones kept)."""
        return min(e for e, _ in self._legs(plan))


@dataclass(frozen=True, eq=False)
class TrafficResult:
    """The outcome of :func:`plan_traffic`.

    ``flights`` in demand order; ``conflicts`` the exact loss-of-separation report of the
    accepted trajectories; ``unmanaged`` the same for every flight's solo trajectory
    departing on time (the ``none`` baseline on this demand); ``metrics`` the
    ``metrics.json`` object.
    """

    strategy: str
    h_m: float
    v_m: float
    margin_m: float
    flights: tuple[FlightOutcome, ...]
    conflicts: ConflictReport
    unmanaged: ConflictReport | None
    metrics: dict[str, Any]
    world: Any = field(repr=False, default=None)
    levels: tuple[float, ...] = ()
    tracking_allowance_m: tuple[float, float] = (0.0, 0.0)
    pad_dwell_s: float = 0.0
    epoch: Any = None  # RFC3339 text or datetime of the traffic's time 0 (None: default)
    georef: Any = field(repr=False, default=None)  # the world's, or the one given
    #: the margin flown trajectories must keep (``margin_m`` less what an envelope added)
    flown_margin_m: float = 0.0
    regulation: Any = field(repr=False, default=None)  # the clearance model's profile
    _intents: list[Any] = field(default_factory=list, repr=False)
    #: with constraints: the placed set planned against and the actions (``events.jsonl``)
    constraints: Any = field(repr=False, default=None)
    events: tuple[Any, ...] = field(repr=False, default=())

    @property
    def accepted(self) -> tuple[FlightOutcome, ...]:
        """The accepted flights, in demand order."""
        return tuple(f for f in self.flights if f.accepted)

    @property
    def rejected(self) -> tuple[FlightOutcome, ...]:
        """The rejected flights, in demand order."""
        return tuple(f for f in self.flights if not f.accepted)

    def trajectories(self) -> Trajectories:
        """The accepted flights' 4D trajectories."""
        return Trajectories.from_rows({f.request.flight_id: (f.t, f.xyz) for f in self.accepted})

    def outcome(self, flight_id: str) -> FlightOutcome:
        """The outcome of flight ``flight_id``.

        Raises
        ------
        KeyError
            When no flight has that id.
        """
        for f in self.flights:
            if f.request.flight_id == flight_id:
                return f
        raise KeyError(flight_id)

    def intents(self) -> IntentSet:
        """The accepted flights' operational intents (built once; the strategy's own volumes
        where it built them)."""
        if not self._intents:
            from .intents import build_intents

            self._intents.append(build_intents(self, self.epoch, self.georef))
        return self._intents[0]  # type: ignore[no-any-return]

    def write(self, out_dir: str | Path, flight: Any = None) -> Path:
        """Write ``flights.csv``, ``trajectories.csv``, ``intents.json``,
        ``intents_local.json`` and ``metrics.json`` into ``out_dir`` (created); with the
        ``flight`` (:class:`~.fly.TrafficFlight`) also ``flown.csv`` and its columns."""
        # each file through a temporary name: a full disk leaves no truncated file
        out = check_output_dir(out_dir, "--out")
        write_flights_csv(self, out / "flights.csv", flight)
        write_trajectories_csv(self, out / "trajectories.csv")
        self.intents().write(out)
        if self.constraints is not None:
            atomic_write(out / "events.jsonl", "".join(
                json.dumps(_jsonable(e.to_json()), allow_nan=False) + "\n"
                for e in self.events), "events.jsonl")
        if flight is not None:
            flight.write_csv(out / "flown.csv")
        atomic_write(out / "metrics.json", json.dumps(_jsonable(self.metrics), indent=1,
                                                      allow_nan=False), "metrics.json")
        return out


def _fmt(v: float | None) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    return f"{float(v):.6f}".rstrip("0").rstrip(".")


#: The columns a flown traffic adds to ``flights.csv``.
FLOWN_COLUMNS = ("flown_status", "conformance", "excursions_per_h", "longest_excursion_s",
                 "conforming", "flown_min_clearance_m", "landing_delay_s",
                 "deviation_max_h_m", "deviation_max_v_m")


def write_flights_csv(result: TrafficResult, path: str | Path, flight: Any = None) -> Path:
    """One row per flight (the contract's columns, then ``reason`` and details; with the
    ``flight``, its conformance and flown columns)."""
    p = Path(path)
    flown = set(flight.flight_ids) if flight is not None else set()
    with atomic_open(p, "flights CSV") as fh:
        w = csv.writer(fh)
        w.writerow(FLIGHT_COLUMNS + (FLOWN_COLUMNS if flight is not None else ()))
        for f in result.flights:
            r = f.request
            row = [r.flight_id, _fmt(r.start[0]), _fmt(r.start[1]), _fmt(r.goal[0]),
                   _fmt(r.goal[1]), r.priority, _fmt(r.requested_departure_s),
                   _fmt(f.departure_s), _fmt(f.arrival_s), _fmt(f.delay_s),
                   _fmt(f.length_m), f.status, f.reason, _fmt(f.ground_delay_s),
                   _fmt(f.hover_s), _fmt(f.extra_m),
                   " ".join(f"{z:g}" for z in f.levels_m), _fmt(f.min_clearance_m)]
            if flight is not None:
                if r.flight_id in flown:
                    c = flight.columns(r.flight_id)
                    row += [c["flown_status"]] + [
                        (str(c[k]).lower() if isinstance(c[k], bool) else _fmt(c[k]))
                        for k in FLOWN_COLUMNS[1:]]
                else:
                    row += [""] * len(FLOWN_COLUMNS)
            w.writerow(row)
    return p


def write_trajectories_csv(result: TrafficResult, path: str | Path) -> Path:
    """The 4D trajectory rows ``flight_id, t, x, y, z`` of the accepted flights."""
    p = Path(path)
    with atomic_open(p, "trajectories CSV") as fh:
        w = csv.writer(fh)
        w.writerow(TRAJECTORY_COLUMNS)
        for f in result.accepted:
            fid = f.request.flight_id
            for t, (x, y, z) in zip(f.t.tolist(), f.xyz.tolist(), strict=True):
                w.writerow([fid, repr(t), repr(x), repr(y), repr(z)])
    return p


def read_trajectories_csv(path: str | Path) -> Trajectories:
    """Read ``trajectories.csv`` back (rows grouped by flight in file order).

    Raises
    ------
    InputError
        On a wrong header or a non-numeric value (naming the row).
    """
    p = Path(path)
    rows = list(csv.reader(io.StringIO(read_text(p, "trajectories CSV", 1 << 30), newline="")))
    if not rows or tuple(h.strip() for h in rows[0]) != TRAJECTORY_COLUMNS:
        raise InputError(f"trajectories CSV {str(p)!r}: expected the header "
                         f"{','.join(TRAJECTORY_COLUMNS)}")
    groups: dict[str, list[list[float]]] = {}
    for k, raw in enumerate(rows[1:], start=1):
        try:
            vals = [float(v) for v in raw[1:5]]
        except ValueError:
            raise InputError(f"trajectories CSV {str(p)!r} row {k}: a value is not a "
                             "number") from None
        groups.setdefault(raw[0], []).append(vals)
    return Trajectories.from_rows({fid: (np.asarray(v)[:, 0], np.asarray(v)[:, 1:4])
                                   for fid, v in groups.items()})


_jsonable = jsonable  # the name other modules import


def _stats(values: Sequence[float]) -> dict[str, float | None]:
    a = np.asarray([v for v in values if math.isfinite(v)], dtype=float)
    if len(a) == 0:
        return {"mean": None, "p95": None, "max": None}
    return {"mean": float(a.mean()), "p95": float(np.percentile(a, 95)), "max": float(a.max())}


def _as_demand(demand: Demand | str | Path | Sequence[FlightRequest]) -> Demand:
    if isinstance(demand, Demand):
        return demand
    if isinstance(demand, str | Path):
        return read_demand(demand)
    return Demand(tuple(demand))


def plan_traffic(
    world: World | str,
    demand: Demand | str | Path | Sequence[FlightRequest],
    strategy: str = "deconflict",
    separation: tuple[float, float] = (30.0, 10.0),
    *,
    margin_m: float = 2.0,
    max_delay_s: float = 600.0,
    vehicle: Any = "ardrone2",
    cruise_speed_m_s: float | None = None,
    resolution_m: float = 0.0,
    route_levels: Sequence[int] | None = None,
    linearisation_m: float = LINEARISATION_M,
    tracking_allowance_m: tuple[float, float] = (0.0, 0.0),
    strategy_options: Mapping[str, Any] | None = None,
    baseline: bool = True,
    intents: bool = True,
    regulation: Any = None,
    cache_dir: str = "",
    envelope: Any = None,
    pad_dwell_s: float | None = None,
    epoch: Any = None,
    georef: Any = None,
    constraints: Any = None,
    notify_latency_s: float = 5.0,
) -> TrafficResult:
    """Plan many flights with one strategy.

    Parameters
    ----------
    world
        A World or a source for :func:`utm_toolkit.load_world` (e.g. ``"city:1:2000"``).
    demand
        A :class:`Demand`, a demand CSV path, or flight requests.
    strategy
        A registered strategy name (``none``, ``layers``, ``deconflict``, plugins).
    separation
        ``(H, V)`` (m): drones closer than H horizontally and V vertically at one instant
        lose separation.
    margin_m
        Clearance (m) every trajectory keeps from every building (exact, certified).
    regulation
        A regulation profile (name, file or Profile): every building keeps the larger of
        ``margin_m`` and its kinds' distances, no-fly elements and the zones the profile
        names are avoided, by the lattice, the routes and the certification (the same
        clearance model as ``utm plan --regulation``).
    max_delay_s
        The largest arrival delay (s) over the solo route on time that a flight accepts;
        beyond it, it is rejected.
    vehicle, cruise_speed_m_s
        The vehicle preset (or file) whose limits time the legs; its cruise speed unless
        given.
    resolution_m
        Lattice cell size (m); 0 = the grid planners' automatic choice.
    route_levels
        Levels (indices) on which each corridor's candidate routes are searched; default
        the lowest, middle and highest.
    linearisation_m
        How far (m) a 4D trajectory chord may stray from the follower's reference.
    tracking_allowance_m
        Horizontal and vertical tracking error (m) the operational intents allow for beyond
        half the separation; trajectories are planned that much further apart.
    envelope
        A measured tracking envelope (:class:`utm_toolkit.sim.envelope.TrackingEnvelope`,
        ``utm vehicle envelope``) of the vehicle in the wind it will fly: its horizontal and
        vertical errors are added to the allowance and their 3D sum to the building margin,
        and its landing delay holds the pads; the cruise is the envelope's unless given
        (robust planning: what is flown keeps what was promised).
    pad_dwell_s
        How long (s) a landed drone holds its pad (default: the envelope's landing delay,
        else 0).
    epoch
        RFC3339 time of the traffic's second 0 (default 2026-01-01T00:00:00Z): the intents'
        times.
    georef
        A :class:`~utm_toolkit.geometry.georef.Georef` for the intents' WGS84 volumes of a
        world without one (default the world's).
    strategy_options
        Keyword options of the strategy.
    baseline
        Also count the conflicts of the solo trajectories on time (the unmanaged baseline).
    cache_dir
        The disk cache of large lattices (``''`` = ``$UTM_CACHE_DIR`` or the default,
        ``'off'``).
    intents
        Also build the operational intents and count the flight pairs whose intents
        intersect (``intent_conflict_pairs``).
    constraints
        A :class:`~utm_toolkit.geometry.constraints.ConstraintSet` or a constraints file
        (its seconds from ``epoch``): the day changes as they are published (see
        :mod:`.dynamic`); the result has the ``events`` and the metrics add the constraints'.
    notify_latency_s
        How long (s) after its publication a constraint reaches the operators.

    Raises
    ------
    InputError
        Bad separation (<= 0), maximum delay < 0, margin < 0, unknown strategy or option,
        demand rows with starts inside buildings or outside the world (naming row and field).
    """
    from .strategies import make_strategy

    t_start = time.perf_counter()
    H, V = check_separation(*_pair(separation, "separation"))
    try:
        md_s = float(max_delay_s)
    except (TypeError, ValueError):
        raise InputError(f"maximum delay {max_delay_s!r} is not a number of seconds") from None
    if not math.isfinite(md_s) or md_s < 0:
        raise InputError(f"maximum delay {max_delay_s!r} must be a finite number of seconds "
                         ">= 0")
    m = float(margin_m)
    if not math.isfinite(m) or m < 0:
        raise InputError(f"margin {margin_m!r} must be a finite number of metres >= 0")
    lin = float(linearisation_m)
    if not math.isfinite(lin) or lin <= 0:
        raise InputError(f"linearisation {linearisation_m!r} must be a number of metres > 0")
    allow = _pair(tracking_allowance_m, "tracking allowance")
    if any(not math.isfinite(a) or a < 0 for a in allow):
        raise InputError(f"tracking allowance {tracking_allowance_m!r} must be two numbers of "
                         "metres >= 0")
    dwell = 0.0
    if envelope is not None:
        allow = (allow[0] + envelope.horizontal_m, allow[1] + envelope.vertical_m)
        m += math.hypot(envelope.horizontal_m, envelope.vertical_m)
        dwell = PAD_DWELL_FACTOR * envelope.landing_delay_s + PAD_DWELL_EXTRA_S
        if cruise_speed_m_s is None:  # the speed the envelope was measured at
            cruise_speed_m_s = envelope.cruise_speed_m_s
    if pad_dwell_s is not None:
        dwell = float(pad_dwell_s)
        if not math.isfinite(dwell) or not 0 <= dwell <= 3600:
            raise InputError(f"pad dwell {pad_dwell_s!r} must be a number of seconds in "
                             "[0, 3600]")
    from .intents import parse_epoch

    epoch_t = parse_epoch(epoch)
    latency = float(notify_latency_s)
    if not math.isfinite(latency) or not 0 <= latency <= 3600:
        raise InputError(f"notification latency {notify_latency_s!r} must be a number of "
                         "seconds in [0, 3600]")
    strat = make_strategy(strategy, **dict(strategy_options or {}))
    if isinstance(world, str):
        from ..geometry.loaders import load_world

        world = load_world(world)
    dem = _as_demand(demand)
    dem.check_world(world)
    speeds = Speeds.of_vehicle(vehicle, cruise_speed_m_s)
    ctx = TrafficContext(world, h_m=H, v_m=V, margin_m=m, max_delay_s=md_s, speeds=speeds,
                         resolution_m=resolution_m, route_levels=route_levels,
                         linearisation_m=lin, regulation=regulation, cache_dir=cache_dir,
                         tracking_allowance_m=allow, pad_dwell_s=dwell)
    t_plan = time.perf_counter()
    outcomes = strat.plan(ctx, list(dem.flights))
    plan_s = time.perf_counter() - t_plan
    order = {f.flight_id: i for i, f in enumerate(dem.flights)}
    outcomes = sorted(outcomes, key=lambda o: order[o.request.flight_id])
    if len(outcomes) != len(dem.flights):
        raise InputError(f"strategy {strategy!r} returned {len(outcomes)} outcomes for "
                         f"{len(dem.flights)} flights")
    # every accepted flight's intent, where its strategy did not make it
    outcomes = [o if not o.accepted or o.pieces is not None or o.plan is None
                else dataclasses.replace(o, pieces=ctx.pieces(o.plan)) for o in outcomes]
    day = None
    if constraints is not None:
        from .dynamic import run_day

        day = run_day(ctx, outcomes, strat, _placed_constraints(constraints, world, epoch),
                      latency, dem)
        outcomes = day.outcomes
    acc = [o for o in outcomes if o.accepted]
    t_det = time.perf_counter()
    report = detect_conflicts(Trajectories.from_rows(
        {o.request.flight_id: (o.t, o.xyz) for o in acc}), H, V)
    detect_s = time.perf_counter() - t_det
    unmanaged = None
    if baseline:
        solo_rows = {}
        for o in outcomes:
            corr, solo = ctx.solo(o.request)
            if solo is not None:
                plan = corr.direct_plan(solo[1], solo[2], o.request.requested_departure_s)
                solo_rows[o.request.flight_id] = plan.rows(lin)
        unmanaged = detect_conflicts(Trajectories.from_rows(solo_rows), H, V)
    metrics = _metrics(strategy, outcomes, report, unmanaged, ctx, plan_s, detect_s,
                       time.perf_counter() - t_start, strat, allow, world, dem, margin_m)
    if envelope is not None:
        metrics["envelope"] = envelope.to_json()
    if day is not None:
        from .dynamic import constraint_intrusions

        metrics.update(day.metrics)
        metrics["constraint_intrusions"] = len(constraint_intrusions(
            day.constraints, latency, {o.request.flight_id: (o.t, o.xyz) for o in acc}))
    result = TrafficResult(strategy, H, V, m, tuple(outcomes), report, unmanaged, metrics,
                           world, ctx.lattice.levels, (float(allow[0]), float(allow[1])),
                           dwell, epoch_t, georef if georef is not None else
                           getattr(world, "georef", None), float(margin_m),
                           ctx.model.profile, constraints=day.constraints if day else None,
                           events=tuple(day.events) if day else ())
    if intents:
        metrics.update(intent_metrics(result))
    return result


def _placed_constraints(constraints: Any, world: Any, epoch: Any) -> Any:
    """A constraint set placed in ``world`` (a file read with the traffic's ``epoch``)."""
    from ..geometry.constraints import ConstraintSet, read_constraints

    if isinstance(constraints, ConstraintSet):
        return constraints if constraints.placed else constraints.place(world)
    return read_constraints(constraints, world=world, epoch=epoch)


def intent_metrics(result: TrafficResult) -> dict[str, Any]:
    """The intents' metrics: volumes, intersecting pairs (equal and different priority),
    whether every trajectory is inside its intent, and their tightness."""
    from .intents import intent_rows

    t0 = time.perf_counter()
    iset = result.intents()
    pairs = iset.conflicts()
    inside = True
    tight: list[float] = []
    for f in result.accepted:
        fid = f.request.flight_id
        t, p = intent_rows(f, result)
        # every row and the midpoint of every piece (the trajectory is linear between rows)
        tm = np.concatenate([t, 0.5 * (t[1:] + t[:-1])])
        pm = np.vstack([p, 0.5 * (p[1:] + p[:-1])])
        inside &= bool(iset.contains(fid, tm, pm).all())
        tight.append(iset.tightness(fid, t, p))
    return {
        "intent_volumes": len(iset),
        "intent_conflict_pairs": len(pairs["equal"]) + len(pairs["different"]),
        "intersecting_intent_pairs": {"equal_priority": len(pairs["equal"]),
                                      "different_priority": len(pairs["different"])},
        "trajectories_inside_intents": inside,
        "intent_tightness_max": max(tight) if tight else None,
        "intent_tightness_mean": float(np.mean(tight)) if tight else None,
        "intent_buffers_m": [iset.buffer_h_m, iset.buffer_v_m],
        "intents_s": time.perf_counter() - t0,
    }


def _pair(v: Any, what: str) -> tuple[float, float]:
    if isinstance(v, str):
        v = v.split(",")
    try:
        a, b = (float(x) for x in v)
    except (TypeError, ValueError):
        raise InputError(f"{what} {v!r}: expected two numbers H,V in metres") from None
    return a, b


def _metrics(strategy: str, outcomes: Sequence[FlightOutcome], report: ConflictReport,
             unmanaged: ConflictReport | None, ctx: TrafficContext, plan_s: float,
             detect_s: float, total_s: float, strat: Any, allow: tuple[float, float],
             world: Any, dem: Demand, margin_requested: float) -> dict[str, Any]:
    acc = [o for o in outcomes if o.accepted]
    rej = [o for o in outcomes if not o.accepted]
    reasons: dict[str, int] = {}
    for o in rej:
        reasons[o.reason] = reasons.get(o.reason, 0) + 1
    span = (max(o.arrival_s for o in acc) - min(o.departure_s for o in acc)) if acc else 0.0
    delay = _stats([o.delay_s for o in acc])
    extra = _stats([o.extra_m for o in acc])
    out: dict[str, Any] = {
        "strategy": strategy,
        "strategy_options": dict(getattr(strat, "config", {})),
        "world": getattr(world, "source", ""),
        "flights_requested": len(outcomes),
        "flights_accepted": len(acc),
        "flights_rejected": len(rej),
        "rejected_reasons": reasons,
        "conflict_pairs": report.conflict_pairs,
        "los_events": report.los_events,
        "min_separation_m": report.min_separation_m,
        "separation_h_m": ctx.h_m,
        "separation_v_m": ctx.v_m,
        "margin_m": ctx.margin_m,
        "margin_requested_m": float(margin_requested),
        "regulation": ctx.model.regulation,
        "margin_max_m": ctx.model.max_margin_m,
        "min_excess_m": min((o.min_excess_m for o in acc
                             if o.min_excess_m is not None), default=None),
        "min_clearance_m": min((o.min_clearance_m for o in acc
                                if o.min_clearance_m is not None), default=None),
        "max_delay_s": ctx.max_delay_s,
        "delay_mean_s": delay["mean"], "delay_p95_s": delay["p95"], "delay_max_s": delay["max"],
        "ground_delay_mean_s": _stats([o.ground_delay_s for o in acc])["mean"],
        "hover_mean_s": _stats([o.hover_s for o in acc])["mean"],
        "flights_with_hover": sum(1 for o in acc if o.hover_s > 1e-6),
        "flights_searched": sum(1 for o in acc if o.how == "search"),
        "extra_distance_mean_m": extra["mean"], "extra_distance_p95_m": extra["p95"],
        "extra_distance_max_m": extra["max"],
        "planning_time_s": plan_s,
        "planning_time_per_flight_ms": plan_s * 1e3 / max(len(outcomes), 1),
        "route_search_s": ctx.route_s,
        "certification_s": ctx.certify_s,
        "lattice_s": ctx.lattice_s,
        "detection_s": detect_s,
        "total_time_s": total_s,
        "throughput_per_h": len(acc) / span * 3600.0 if span > 0 else None,
        "levels_m": list(ctx.lattice.levels),
        "cell_m": ctx.lattice.resolution,
        "linearisation_m": ctx.linearisation_m,
        "tracking_allowance_m": list(allow),
        "planning_separation_m": [ctx.plan_h, ctx.plan_v],
        "pad_dwell_s": ctx.pad_dwell_s,
        "demand": dict(dem.params) if dem.params else {"source": dem.source},
    }
    if unmanaged is not None:
        out["unmanaged_conflict_pairs"] = unmanaged.conflict_pairs
        out["unmanaged_los_events"] = unmanaged.los_events
        out["conflict_pairs_removed"] = unmanaged.conflict_pairs - report.conflict_pairs
        out["los_events_removed"] = unmanaged.los_events - report.los_events
    # a strategy's own figures (the corridors' per-edge occupancy, ...)
    out.update(dict(getattr(strat, "metrics", None) or {}))
    return out
