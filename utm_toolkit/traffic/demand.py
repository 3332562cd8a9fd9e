"""Demand: vertiports, flight requests, the seeded generator and the demand CSV.

A demand file (``--demand CSV``) has exactly the columns
``flight_id, start_x, start_y, goal_x, goal_y, requested_departure_s, priority`` (x, y in
the world frame, m; starts and goals on the ground; departure in s from the scenario start;
a higher ``priority`` is more important). A vertiport file has ``name, x, y`` and an
optional ``weight`` (relative share of origins and destinations).

The generator places vertiports on free ground (cells whose take-off column to the highest
flight level keeps the margin, at least ``min_spacing_m`` apart), draws departures over a
window (``uniform``: exactly ``n_flights`` uniform times, i.e. a Poisson process conditioned
on its count; ``poisson``: a Poisson process of rate ``n_flights / window``, so the count
varies), origins and destinations by vertiport weight (never the same vertiport), and a
priority class per flight from given probabilities. Same seed, same demand.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError
from ..io.inputs import read_text
from ..io.limits import MAX_FLIGHTS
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
        return f"demand row {self.row} (flight {self.flight_id!r})" if self.row else \
            f"flight {self.flight_id!r}"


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
                raise InputError(f"{_src(self.source)}row {row}: flight_id {f.flight_id!r} "
                                 f"duplicates row {seen[f.flight_id]}")
            seen[f.flight_id] = row
            _check_request(f, self.source, row)

    def __len__(self) -> int:
        return len(self.flights)

    def check_world(self, world: World) -> None:
        """Every start and goal inside the world's ground bounds and outside buildings.

        Raises
        ------
        InputError
            Naming the row, the field and the building or the bounds.
        """
        xmin, ymin, _, xmax, ymax, _ = world.bounds
        pts = []
        for f in self.flights:
            for what, (x, y) in (("start", f.start), ("goal", f.goal)):
                if not (xmin <= x <= xmax and ymin <= y <= ymax):
                    raise InputError(
                        f"{_src(self.source)}{f.where()}: {what} ({x:g}, {y:g}) is outside "
                        f"the world, which covers x in [{xmin:g}, {xmax:g}] and y in "
                        f"[{ymin:g}, {ymax:g}] m")
                pts.append((x, y, 0.05))
        if not world.buildings or not pts:
            return
        d = np.asarray(world.distance(np.asarray(pts)), dtype=float)
        bad = np.flatnonzero(d < 0)
        if len(bad):
            k = int(bad[0])
            f = self.flights[k // 2]
            what = "start" if k % 2 == 0 else "goal"
            x, y, _ = pts[k]
            _, b = world.nearest((x, y, 0.05))
            raise InputError(f"{_src(self.source)}{f.where()}: {what} ({x:g}, {y:g}) is inside "
                             f"building {world.buildings[b].name!r}; starts and goals must be "
                             "on free ground")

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
    return f"demand {source!r} " if source else ""


def _check_request(f: FlightRequest, source: str, row: int) -> None:
    where = f"{_src(source)}row {row} (flight {f.flight_id!r})"
    if not f.flight_id:
        raise InputError(f"{_src(source)}row {row}: flight_id is empty")
    for name, v in (("start_x", f.start[0]), ("start_y", f.start[1]), ("goal_x", f.goal[0]),
                    ("goal_y", f.goal[1])):
        if not isinstance(v, int | float) or not math.isfinite(v):
            raise InputError(f"{where}: {name} = {v!r} must be a finite number of metres")
    t = f.requested_departure_s
    if not isinstance(t, int | float) or not math.isfinite(t) or t < 0:
        raise InputError(f"{where}: requested_departure_s = {t!r} must be a finite number of "
                         "seconds >= 0")
    if isinstance(f.priority, bool) or not isinstance(f.priority, int | np.integer):
        raise InputError(f"{where}: priority = {f.priority!r} must be an integer")
    if math.hypot(f.goal[0] - f.start[0], f.goal[1] - f.start[1]) < 1e-6:
        raise InputError(f"{where}: goal ({f.goal[0]:g}, {f.goal[1]:g}) is the start; a "
                         "flight must go somewhere")


def read_demand(path: str | Path) -> Demand:
    """Read a demand CSV.

    Raises
    ------
    InputError
        Missing file, unknown or missing columns, or a row whose field is not a number,
        negative or NaN departure, non-integer priority, duplicate flight id (each naming
        the row and the field).
    """
    p = Path(path)
    src = str(p)
    if not os.path.lexists(p):
        raise InputError(f"demand CSV {src!r} cannot be read (no such file)")
    rows = list(csv.reader(io.StringIO(read_text(p, "demand file"), newline="")))
    if not rows:
        raise InputError(f"demand CSV {src!r} is empty; expected a header "
                         f"{','.join(DEMAND_COLUMNS)}")
    if len(rows) - 1 > MAX_FLIGHTS:
        raise InputError(f"demand CSV {src!r}: {len(rows) - 1} rows, more than the "
                         f"{MAX_FLIGHTS} flights a demand may have")
    header = [h.strip() for h in rows[0]]
    for h in header:
        if h not in DEMAND_COLUMNS:
            raise InputError(f"demand CSV {src!r}: unknown column {h!r}; expected "
                             f"{', '.join(DEMAND_COLUMNS)}")
    missing = [c for c in DEMAND_COLUMNS if c not in header]
    if missing:
        raise InputError(f"demand CSV {src!r}: missing column {missing[0]!r}; expected "
                         f"{', '.join(DEMAND_COLUMNS)}")
    if len(set(header)) != len(header):
        dup = next(h for h in header if header.count(h) > 1)
        raise InputError(f"demand CSV {src!r}: column {dup!r} appears twice")
    col = {h: i for i, h in enumerate(header)}
    flights = []
    for r, raw in enumerate(rows[1:], start=1):
        if not any(c.strip() for c in raw):
            continue
        if len(raw) != len(header):
            raise InputError(f"demand CSV {src!r} row {r}: {len(raw)} fields; expected "
                             f"{len(header)}")
        fid = raw[col["flight_id"]].strip()

        def num(name: str, raw: list[str] = raw, r: int = r, fid: str = fid) -> float:
            text = raw[col[name]].strip()
            try:
                return float(text)
            except ValueError:
                raise InputError(f"demand CSV {src!r} row {r} (flight {fid!r}): {name} = "
                                 f"{text!r} is not a number") from None

        prio_text = raw[col["priority"]].strip()
        try:
            prio_f = float(prio_text)
        except ValueError:
            prio_f = math.nan
        if not math.isfinite(prio_f) or prio_f != int(prio_f):
            raise InputError(f"demand CSV {src!r} row {r} (flight {fid!r}): priority = "
                             f"{prio_text!r} must be an integer (higher is more important)")
        flights.append(FlightRequest(
            fid, (num("start_x"), num("start_y")), (num("goal_x"), num("goal_y")),
            num("requested_departure_s"), int(prio_f), r))
    return Demand(tuple(flights), (), src)


def read_vertiports(path: str | Path) -> tuple[Vertiport, ...]:
    """Read a vertiport CSV (``name, x, y`` and optionally ``weight``).

    Raises
    ------
    InputError
        Missing file or columns, unknown columns, non-numeric or non-positive values,
        duplicate names.
    """
    p = Path(path)
    src = str(p)
    if not os.path.lexists(p):
        raise InputError(f"vertiport CSV {src!r} cannot be read (no such file)")
    rows = list(csv.reader(io.StringIO(read_text(p, "demand file"), newline="")))
    allowed = (*VERTIPORT_COLUMNS, "weight")
    if not rows:
        raise InputError(f"vertiport CSV {src!r} is empty; expected a header name,x,y")
    header = [h.strip() for h in rows[0]]
    for h in header:
        if h not in allowed:
            raise InputError(f"vertiport CSV {src!r}: unknown column {h!r}; expected "
                             f"{', '.join(allowed)}")
    for c in VERTIPORT_COLUMNS:
        if c not in header:
            raise InputError(f"vertiport CSV {src!r}: missing column {c!r}")
    col = {h: i for i, h in enumerate(header)}
    out: list[Vertiport] = []
    names: set[str] = set()
    for r, raw in enumerate(rows[1:], start=1):
        if not any(c.strip() for c in raw):
            continue
        name = raw[col["name"]].strip()
        if name in names:
            raise InputError(f"vertiport CSV {src!r} row {r}: name {name!r} appears twice")
        names.add(name)
        vals = {}
        for c in ("x", "y", "weight"):
            if c not in col:
                continue
            text = raw[col[c]].strip()
            try:
                vals[c] = float(text)
            except ValueError:
                raise InputError(f"vertiport CSV {src!r} row {r}: {c} = {text!r} is not a "
                                 "number") from None
            if not math.isfinite(vals[c]) or (c == "weight" and vals[c] <= 0):
                raise InputError(f"vertiport CSV {src!r} row {r}: {c} = {text!r} must be "
                                 + ("a number > 0" if c == "weight" else "finite"))
        out.append(Vertiport(name, vals["x"], vals["y"], vals.get("weight", 1.0)))
    if len(out) < 2:
        raise InputError(f"vertiport CSV {src!r}: {len(out)} vertiport(s); a demand needs at "
                         "least two")
    return tuple(out)


def place_vertiports(lattice: Lattice, n: int, seed: int = 0, min_spacing_m: float = 60.0
                     ) -> tuple[Vertiport, ...]:
    """``n`` vertiports on free ground of the lattice (take-off column free up to the
    highest level), at least ``min_spacing_m`` apart, seeded.

    Raises
    ------
    InputError
        When ``n < 2`` or the world has no room for ``n`` such pads.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
        raise InputError(f"vertiports = {n!r}: expected an integer >= 2")
    spacing = float(min_spacing_m)
    if not math.isfinite(spacing) or spacing < 0:
        raise InputError(f"vertiport spacing {min_spacing_m!r} must be a number of metres >= 0")
    mask = lattice.column_free(-1, lattice.n_levels - 1)
    cells = np.argwhere(mask)
    if len(cells) == 0:
        raise InputError("the world has no free ground whose column reaches the highest "
                         "flight level; give vertiports in a file")
    rng = np.random.default_rng(int(seed))
    order = rng.permutation(len(cells))
    xs, ys = lattice.cell_center(cells[order, 0], cells[order, 1])
    chosen: list[tuple[float, float]] = []
    arr = np.zeros((0, 2))
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        if len(arr) and np.min(np.hypot(arr[:, 0] - x, arr[:, 1] - y)) < spacing:
            continue
        chosen.append((x, y))
        arr = np.asarray(chosen)
        if len(chosen) == n:
            break
    if len(chosen) < n:
        raise InputError(f"only {len(chosen)} vertiports fit on the free ground at least "
                         f"{spacing:g} m apart; {n} were asked for")
    return tuple(Vertiport(f"V{i:03d}", x, y) for i, (x, y) in enumerate(chosen))


def generate_demand(vertiports: Sequence[Vertiport], n_flights: int, window_s: float,
                    seed: int = 0, arrivals: str = "uniform",
                    priorities: Mapping[int, float] | None = None,
                    start_s: float = 0.0) -> Demand:
    """Seeded flight requests between ``vertiports`` over ``[start_s, start_s + window_s)``.

    Raises
    ------
    InputError
        For fewer than two vertiports, a negative flight count, a window <= 0, an unknown
        arrival process or priority probabilities that are negative or sum to zero.
    """
    if len(vertiports) < 2:
        raise InputError(f"{len(vertiports)} vertiport(s); a demand needs at least two")
    if isinstance(n_flights, bool) or not isinstance(n_flights, int | np.integer) or n_flights < 0:
        raise InputError(f"flights = {n_flights!r}: expected an integer >= 0")
    W = float(window_s)
    if not math.isfinite(W) or W <= 0:
        raise InputError(f"window {window_s!r} must be a number of seconds > 0")
    if arrivals not in ARRIVALS:
        raise InputError(f"arrivals {arrivals!r}: expected one of {', '.join(ARRIVALS)}")
    pri = dict(DEFAULT_PRIORITIES if priorities is None else priorities)
    pv = np.array(list(pri.values()), dtype=float)
    if not pri or not np.all(np.isfinite(pv)) or np.any(pv < 0) or pv.sum() <= 0:
        raise InputError(f"priority probabilities {pri!r} must be >= 0 and not all zero")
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
