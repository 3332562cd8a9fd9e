"""Demand: vertiports, flight requests, the seeded generator and the demand CSV.

A demand file (``--demand CSV``) has exactly the columns
``flight_id, start_x, start_y, goal_x, goal_y, requested_departure_s, priority`` (x, y in
the world frame, m; starts and goals on the ground; departure in s from the scenario start;
a higher ``priority`` is more important). A vertiport file has ``name, x, y`` and an
optional ``weight`` (relative share of origins and destinations). Both are read through
the input layer and held to :mod:`utm_toolkit.io.limits` before any flight is made:
``MAX_FLIGHTS`` rows and ``MAX_VERTIPORTS`` vertiports, fields of at most
``MAX_FIELD_CHARS`` characters, coordinates within ``MAX_COORD_M``, departures within
``MAX_DURATION_S``, priorities in ``[0, MAX_PRIORITY]``, weights in ``[MIN_WEIGHT,
MAX_SUMMED]`` (so that their sum, which normalises them, stays finite).

The generator places vertiports on free ground (cells whose take-off column to the highest
flight level keeps the margin, at least ``min_spacing_m`` apart), draws departures over a
window (``uniform``: exactly ``n_flights`` uniform times, i.e. a Poisson process conditioned
on its count; ``poisson``: a Poisson process of rate ``n_flights / window``, so the count
varies), origins and destinations by vertiport weight (never the same vertiport), and a
priority class per flight from given probabilities. Same seed, same demand.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..io.inputs import check_number, read_csv, shown
from ..io.limits import (
    MAX_COORD_M,
    MAX_DURATION_S,
    MAX_FLIGHTS,
    MAX_PRIORITY,
    MAX_SIZE_M,
    MAX_SUMMED,
    MAX_VERTIPORTS,
    MIN_WEIGHT,
)
from ..io.outputs import atomic_open, check_output_file

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.world import World
    from .lattice import Lattice

DEMAND_COLUMNS = ("flight_id", "start_x", "start_y", "goal_x", "goal_y",
                  "requested_departure_s", "priority")
VERTIPORT_COLUMNS = ("name", "x", "y")
ARRIVALS = ("uniform", "poisson")
DEFAULT_PRIORITIES: Mapping[int, float] = {0: 0.8, 1: 0.15, 2: 0.05}


@dataclass(frozen=True)
class FlightRequest:
    """One requested flight: ground points ``start``/``goal`` (x, y, m), the requested
    departure (s) and its priority (higher = more important). ``row`` is its 1-based row in
    the demand (for messages)."""

    flight_id: str
    start: tuple[float, float]
    goal: tuple[float, float]
    requested_departure_s: float
    priority: int = 0
    row: int = 0

    def where(self) -> str:
        """Where the flight comes from, for messages: its demand row and id (or only its id)."""
        return f"demand row {self.row} (flight {shown(self.flight_id)})" if self.row else \
            f"flight {shown(self.flight_id)}"


@dataclass(frozen=True)
class Vertiport:
    """A take-off and landing pad on the ground at (x, y) (m)."""

    name: str
    x: float
    y: float
    weight: float = 1.0


@dataclass(frozen=True)
class Demand:
    """Flight requests (and the vertiports they were drawn from, when generated)."""

    flights: tuple[FlightRequest, ...]
    vertiports: tuple[Vertiport, ...] = ()
    source: str = ""
    params: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        seen: dict[str, int] = {}
        for k, f in enumerate(self.flights):
            row = f.row or k + 1
            if f.flight_id in seen:
                raise InputError(f"{_src(self.source)}row {row}: flight_id "
                                 f"{shown(f.flight_id)} duplicates row {seen[f.flight_id]}")
            seen[f.flight_id] = row
            _check_request(f, self.source, row)

    def __len__(self) -> int:
        return len(self.flights)

    def check_world(self, world: World) -> None:
        """Every vertiport, start and goal inside the world's ground bounds and outside
        buildings.

        Raises
        ------
        InputError
            Naming the vertiport, or the row and the field, and the building or the bounds.
        """
        def port(k: int) -> str:
            return f"vertiport {shown(self.vertiports[k].name)}"

        def end(k: int) -> str:
            f = self.flights[k // 2]
            where = f"{_src(self.source)}row {f.row} (flight {shown(f.flight_id)})" if \
                _src(self.source) and f.row else f.where()
            return f"{where}: {'start' if k % 2 == 0 else 'goal'}"

        _check_on_ground(world, [(v.x, v.y) for v in self.vertiports], port, "vertiports")
        _check_on_ground(world, [xy for f in self.flights for xy in (f.start, f.goal)], end,
                         "starts and goals")

    def to_csv(self, path: str | Path) -> Path:
        """Write the demand CSV (its contract's columns)."""
        out = check_output_file(path, "demand CSV", create_parent=True)
        with atomic_open(out, "demand CSV") as fh:  # a temporary file, renamed when complete
            w = csv.writer(fh)
            w.writerow(DEMAND_COLUMNS)
            for f in self.flights:
                w.writerow([f.flight_id, _num(f.start[0]), _num(f.start[1]), _num(f.goal[0]),
                            _num(f.goal[1]), _num(f.requested_departure_s), f.priority])
        return out


def _num(v: float) -> str:
    return f"{float(v):.6f}".rstrip("0").rstrip(".")


def _src(source: str) -> str:
    """The demand file of a message (nothing for a demand not read from a file)."""
    return "" if source in ("", "generated") else f"{_file('demand', source)} "


def _check_on_ground(world: World, points: list[tuple[float, float]],
                     label: Callable[[int], str], what: str) -> None:
    """Each point inside the world's ground bounds and outside buildings; else an error
    naming ``label(k)`` of the first that is not."""
    xmin, ymin, _, xmax, ymax, _ = world.bounds
    for k, (x, y) in enumerate(points):
        if not (xmin <= x <= xmax and ymin <= y <= ymax):
            raise InputError(f"{label(k)} ({x:g}, {y:g}) is outside the world, which covers "
                             f"x in [{xmin:g}, {xmax:g}] and y in [{ymin:g}, {ymax:g}] m")
    if not world.buildings or not points:
        return
    pts = np.column_stack([np.asarray(points, dtype=float), np.full(len(points), 0.05)])
    bad = np.flatnonzero(np.asarray(world.distance(pts), dtype=float) < 0)
    if len(bad):
        k = int(bad[0])
        x, y = points[k]
        _, b = world.nearest((x, y, 0.05))
        raise InputError(f"{label(k)} ({x:g}, {y:g}) is inside building "
                         f"{shown(world.buildings[b].name)}; {what} must be on free ground")


def _file(kind: str, src: str) -> str:
    """``"demand file PATH"``, as the input layer names the file in its messages."""
    return f"{kind} file {shown(src) if len(src) > 200 else src}"


def _finite(v: object, lo: float, hi: float) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) \
        and lo <= v <= hi


def _check_request(f: FlightRequest, source: str, row: int) -> None:
    where = f"{_src(source)}row {row} (flight {shown(f.flight_id)})"
    if not isinstance(f.flight_id, str) or not f.flight_id:
        raise InputError(f"{_src(source)}row {row}: flight_id is empty")
    for name, v in (("start_x", f.start[0]), ("start_y", f.start[1]), ("goal_x", f.goal[0]),
                    ("goal_y", f.goal[1])):
        if not _finite(v, -MAX_COORD_M, MAX_COORD_M):
            raise InputError(f"{where}: {name} = {shown(v)} must be a finite number of "
                             f"metres from {-MAX_COORD_M:g} to {MAX_COORD_M:g}")
    t = f.requested_departure_s
    if not _finite(t, 0.0, MAX_DURATION_S):
        raise InputError(f"{where}: requested_departure_s = {shown(t)} must be a finite "
                         f"number of seconds from 0 to {MAX_DURATION_S:g}")
    if isinstance(f.priority, bool) or not isinstance(f.priority, int | np.integer) or \
            not 0 <= f.priority <= MAX_PRIORITY:
        raise InputError(f"{where}: priority = {shown(f.priority)} must be an integer from 0 "
                         f"to {MAX_PRIORITY}")
    if math.hypot(f.goal[0] - f.start[0], f.goal[1] - f.start[1]) < 1e-6:
        raise InputError(f"{where}: goal ({f.goal[0]:g}, {f.goal[1]:g}) is the start; a "
                         "flight must go somewhere")


def read_demand(path: str | Path) -> Demand:
    """Read a demand CSV through the input layer (:func:`utm_toolkit.io.inputs.read_csv`):
    a regular file within its cap, at most :data:`~utm_toolkit.io.limits.MAX_FLIGHTS` rows
    of fields of at most :data:`~utm_toolkit.io.limits.MAX_FIELD_CHARS` characters.

    Raises
    ------
    InputError
        Missing file, unknown or missing columns, or a row whose field is not a number,
        a coordinate beyond the world limits, a departure outside ``[0, MAX_DURATION_S]``,
        a priority that is not an integer in ``[0, MAX_PRIORITY]``, a duplicate flight id
        (each naming the row and the field).
    """
    p = Path(path)
    src = str(p)
    rows = read_csv(p, "demand file", DEMAND_COLUMNS, max_rows=MAX_FLIGHTS)
    flights = []
    for r, raw in rows:
        fid = raw["flight_id"]
        where = f"{_file('demand', src)} row {r} (flight {shown(fid)})"

        def num(name: str, raw: dict[str, str] = raw, where: str = where) -> float:
            text = raw[name]
            try:
                return float(text)
            except ValueError:
                raise InputError(f"{where}: {name} = {shown(text)} is not a number") from None

        def bad_priority(_m: str, where: str = where, text: str = raw["priority"]
                         ) -> InputError:
            return InputError(f"{where}: priority = {shown(text)} must be an integer from 0 "
                              f"to {MAX_PRIORITY} (higher is more important)")

        prio = check_number(raw["priority"], "", 0, MAX_PRIORITY, integer=True,
                            error=bad_priority)
        flights.append(FlightRequest(
            fid, (num("start_x"), num("start_y")), (num("goal_x"), num("goal_y")),
            num("requested_departure_s"), prio, r))
    return Demand(tuple(flights), (), src)


def read_vertiports(path: str | Path) -> tuple[Vertiport, ...]:
    """Read a vertiport CSV (``name, x, y`` and optionally ``weight``) through the input
    layer: at most :data:`~utm_toolkit.io.limits.MAX_VERTIPORTS` rows.

    Raises
    ------
    InputError
        Missing file or columns, unknown columns, rows of another width, non-numeric
        values, coordinates beyond the world limits, weights outside
        ``[MIN_WEIGHT, MAX_SUMMED]``, duplicate names.
    """
    p = Path(path)
    src = str(p)
    rows = read_csv(p, "vertiport file", VERTIPORT_COLUMNS, ("weight",),
                    max_rows=MAX_VERTIPORTS)
    out: list[Vertiport] = []
    names: set[str] = set()
    for r, raw in rows:
        where = f"{_file('vertiport', src)} row {r}"
        name = raw["name"]
        if not name:
            raise InputError(f"{where}: name is empty")
        if name in names:
            raise InputError(f"{where}: name {shown(name)} appears twice")
        names.add(name)
        vals = {}
        for c, lo, hi, unit in (("x", -MAX_COORD_M, MAX_COORD_M, "m"),
                                ("y", -MAX_COORD_M, MAX_COORD_M, "m"),
                                ("weight", MIN_WEIGHT, MAX_SUMMED, "")):
            if c in raw:
                vals[c] = check_number(raw[c], f"{where}: {c} =", lo, hi, unit=unit)
        out.append(Vertiport(name, vals["x"], vals["y"], vals.get("weight", 1.0)))
    if len(out) < 2:
        raise InputError(f"{_file('vertiport', src)}: {len(out)} vertiport(s); a demand "
                         "needs at least two")
    return tuple(out)


def place_vertiports(lattice: Lattice, n: int, seed: int = 0, min_spacing_m: float = 60.0
                     ) -> tuple[Vertiport, ...]:
    """``n`` vertiports on free ground of the lattice (take-off column free up to the
    highest level), at least ``min_spacing_m`` apart, seeded.

    The free cells are taken in a seeded random order; a cell is a pad when no earlier
    pad is closer than the spacing. The cells closer than the spacing to each new pad are
    marked once, so placing costs time linear in the cells of the ground, whatever
    ``n`` and the spacing.

    Raises
    ------
    InputError
        When ``n`` is not in ``[2, MAX_VERTIPORTS]``, the spacing is not a number of metres
        in ``[0, MAX_SIZE_M]``, or the world has no room for ``n`` such pads.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or \
            not 2 <= n <= MAX_VERTIPORTS:
        raise InputError(f"vertiports = {shown(n)}: expected an integer from 2 to "
                         f"{MAX_VERTIPORTS}")
    spacing = check_number(min_spacing_m, "vertiport spacing", 0.0, MAX_SIZE_M, unit="m")
    mask = lattice.column_free(-1, lattice.n_levels - 1)
    cells = np.argwhere(mask)
    if len(cells) == 0:
        raise InputError("the world has no free ground whose column reaches the highest "
                         "flight level; give vertiports in a file")
    ny, nx = mask.shape
    rng = np.random.default_rng(int(seed))
    order = rng.permutation(len(cells))
    iys, ixs = cells[order, 0], cells[order, 1]
    xs, ys = lattice.cell_center(iys, ixs)
    # near[iy, ix]: the cell is closer than the spacing to a pad already placed
    near = np.zeros((ny, nx), dtype=bool)
    reach = min(math.ceil(spacing / float(lattice.grid.resolution)) + 1, max(ny, nx))
    chosen: list[tuple[float, float]] = []
    k = 0
    while len(chosen) < n and k < len(order):
        # the next candidate not marked, looked for in chunks (once pads fill the ground,
        # most candidates are marked)
        free = np.flatnonzero(~near[iys[k:k + 1024], ixs[k:k + 1024]])
        if not len(free):
            k += 1024
            continue
        k += int(free[0])
        x, y, iy, ix = float(xs[k]), float(ys[k]), int(iys[k]), int(ixs[k])
        k += 1
        chosen.append((x, y))
        if spacing > 0:
            y0, y1 = max(iy - reach, 0), min(iy + reach + 1, ny)
            x0, x1 = max(ix - reach, 0), min(ix + reach + 1, nx)
            cx, cy = lattice.cell_center(np.arange(y0, y1)[:, None], np.arange(x0, x1)[None, :])
            near[y0:y1, x0:x1] |= np.hypot(x - cx, y - cy) < spacing
    if len(chosen) < n:
        raise InputError(f"only {len(chosen)} vertiports fit on the free ground at least "
                         f"{spacing:g} m apart; {n} were asked for")
    return tuple(Vertiport(f"V{i:03d}", x, y) for i, (x, y) in enumerate(chosen))


def _check_generator_inputs(vertiports: Sequence[Vertiport], n_flights: int,
                            window_s: float, arrivals: str,
                            priorities: Mapping[int, float] | None, start_s: float
                            ) -> tuple[float, dict[int, float]]:
    """The window (s) and the priority shares of :func:`generate_demand`, checked."""
    if not 2 <= len(vertiports) <= MAX_VERTIPORTS:
        raise InputError(f"{len(vertiports)} vertiport(s); a demand needs from 2 to "
                         f"{MAX_VERTIPORTS}")
    for v in vertiports:
        check_number(v.weight, f"vertiport {shown(v.name)}: weight", MIN_WEIGHT, MAX_SUMMED)
    if isinstance(n_flights, bool) or not isinstance(n_flights, int | np.integer) or \
            not 0 <= n_flights <= MAX_FLIGHTS:
        raise InputError(f"flights = {shown(n_flights)}: expected an integer from 0 to "
                         f"{MAX_FLIGHTS}")
    W = check_number(window_s, "window", 0.0, MAX_DURATION_S, lo_open=True, unit="s")
    check_number(start_s, "start", 0.0, MAX_DURATION_S, unit="s")
    if arrivals not in ARRIVALS:
        raise InputError(f"arrivals {shown(arrivals)}: expected one of {', '.join(ARRIVALS)}")
    given = dict(DEFAULT_PRIORITIES if priorities is None else priorities)
    if not given or len(given) > MAX_PRIORITY + 1:
        raise InputError(f"{len(given)} priority classes; expected 1 to {MAX_PRIORITY + 1}")
    pri: dict[int, float] = {}
    for k, share in given.items():
        cls = check_number(k, "priority class", 0, MAX_PRIORITY, integer=True)
        if cls in pri:
            raise InputError(f"priority class {cls} is given twice")
        pri[cls] = check_number(share, f"share of priority {cls}", 0.0, MAX_SUMMED)
    if sum(pri.values()) <= 0:
        raise InputError(f"priority shares {shown(pri)} are all zero; expected some > 0")
    return W, pri


def generate_demand(vertiports: Sequence[Vertiport], n_flights: int, window_s: float,
                    seed: int = 0, arrivals: str = "uniform",
                    priorities: Mapping[int, float] | None = None,
                    start_s: float = 0.0) -> Demand:
    """Seeded flight requests between ``vertiports`` over ``[start_s, start_s + window_s)``.

    Raises
    ------
    InputError
        For fewer than two or more than ``MAX_VERTIPORTS`` vertiports, or weights outside
        ``[MIN_WEIGHT, MAX_SUMMED]``; a flight count outside ``[0, MAX_FLIGHTS]``; a window
        or start outside ``(0, MAX_DURATION_S]``; an unknown arrival process; priority
        classes outside ``[0, MAX_PRIORITY]`` or shares outside ``[0, MAX_SUMMED]`` or all
        zero (weights and shares are normalised by their sums, which must stay finite).
    """
    W, pri = _check_generator_inputs(vertiports, n_flights, window_s, arrivals, priorities,
                                     start_s)
    pv = np.array(list(pri.values()), dtype=float)
    rng = np.random.default_rng(int(seed))
    if arrivals == "uniform":
        t = np.sort(rng.uniform(0.0, W, int(n_flights)))
    else:
        gaps = rng.exponential(W / max(int(n_flights), 1), int(3 * n_flights + 30))
        t = np.cumsum(gaps)
        t = t[t < W]
    w = np.array([v.weight for v in vertiports], dtype=float)
    w = w / w.sum()
    n = len(t)
    o = rng.choice(len(vertiports), n, p=w)
    d = np.empty(n, dtype=np.int64)
    for i in range(n):
        ww = w.copy()
        ww[o[i]] = 0.0
        d[i] = rng.choice(len(vertiports), p=ww / ww.sum())
    classes = np.array(list(pri.keys()), dtype=np.int64)
    prio = classes[rng.choice(len(classes), n, p=pv / pv.sum())]
    width = max(4, len(str(n)))
    flights = tuple(
        FlightRequest(f"F{i + 1:0{width}d}", (vertiports[o[i]].x, vertiports[o[i]].y),
                      (vertiports[d[i]].x, vertiports[d[i]].y),
                      float(start_s + t[i]), int(prio[i]), i + 1)
        for i in range(n))
    params = {"n_flights": int(n_flights), "window_s": W, "seed": int(seed),
              "arrivals": arrivals, "priorities": {int(k): float(v) for k, v in pri.items()},
              "vertiports": len(vertiports)}
    return Demand(flights, tuple(vertiports), "generated", params)
