"""Generated cities following the paper's description of its simulated city.

A square grid of courts separated by streets, centred on the origin. The central court has a
take-off and landing area in its middle column (kept free, recorded in ``meta``) flanked by
15 x 15 m buildings; every other court holds 20 x 15 m buildings (``cols x rows``). Heights are
drawn uniformly in ``height_range_m`` (quantised to ``height_step_m``, 10 m like the paper's
world; 0 for continuous). The defaults reproduce the layout of the paper's ``city2.world``
(200 m square, 3 x 3 courts). The same seed and parameters give the same city.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import WorldError
from ...io.inputs import check_number, shown
from ...io.limits import BUILDING_BYTES, MAX_ALTITUDE_M, MAX_BUILDINGS, MAX_SIZE_M, check_memory
from ..building import Building
from ..world import CEILING_M, PAPER_LEVELS, World
from . import LoadOptions, Source

#: Largest seed of a generated city (numpy's generators take any integer >= 0; this keeps
#: the spec short).
MAX_CITY_SEED = 2**63 - 1


@dataclass(frozen=True)
class CityParams:
    """Layout parameters (m)."""

    size_m: float = 200.0
    court_m: float = 55.0
    street_m: float = 10.0
    building_m: tuple[float, float] = (20.0, 15.0)
    central_building_m: tuple[float, float] = (15.0, 15.0)
    cols: int = 2
    rows: int = 3
    height_range_m: tuple[float, float] = (10.0, 120.0)
    height_step_m: float = 10.0

    def check(self) -> None:
        """Raise a WorldError naming the first parameter out of its range."""
        def bad(what: str) -> WorldError:
            return WorldError(f"city parameters: {what}")

        vals = {"size_m": self.size_m, "court_m": self.court_m, "street_m": self.street_m}
        for k, v in vals.items():
            check_number(v, f"city parameters: {k}", 0.0, MAX_SIZE_M, lo_open=True, unit="m",
                         error=WorldError)
        for k, pair in (("building_m", self.building_m),
                        ("central_building_m", self.central_building_m)):
            if len(pair) != 2 or not all(math.isfinite(v) and 0 < v <= MAX_SIZE_M
                                         for v in pair):
                raise bad(f"{k} must be two sizes in (0, {MAX_SIZE_M:g}] m, got {shown(pair)}")
        for k, n in (("cols", self.cols), ("rows", self.rows)):
            check_number(n, f"city parameters: {k}", 1, 1000, integer=True, error=WorldError)
        lo, hi = self.height_range_m
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi <= MAX_ALTITUDE_M):
            raise bad(f"height_range_m must be 0 < lo <= hi <= {MAX_ALTITUDE_M:g}, got "
                      f"{shown(self.height_range_m)}")
        if not math.isfinite(self.height_step_m) or not 0 <= self.height_step_m <= MAX_SIZE_M:
            raise bad(f"height_step_m must be in [0, {MAX_SIZE_M:g}], got "
                      f"{shown(self.height_step_m)}")
        bx, by = self.building_m
        if self.cols * bx > self.court_m or self.rows * by > self.court_m:
            raise bad(f"{self.cols} x {self.rows} buildings of {bx} x {by} m do not fit a "
                      f"{self.court_m} m court")
        cx, cy = self.central_building_m
        if 3 * cx > self.court_m or self.rows * cy > self.court_m:
            raise bad("central buildings do not fit the court around the landing area")
        if self.size_m < self.court_m:
            raise bad(f"size_m {self.size_m} is smaller than one court ({self.court_m} m)")


def generate_city(seed: int = 0, params: CityParams | None = None,
                  levels: tuple[float, ...] = PAPER_LEVELS) -> World:
    """A city of boxes; see the module docstring.

    Parameters
    ----------
    seed
        Seed of the height draws.
    params
        Layout (``CityParams()`` by default: the paper's 200 m city).
    """
    p = params or CityParams()
    p.check()
    pitch = p.court_m + p.street_m
    n = int((p.size_m + p.street_m) // pitch)
    if n % 2 == 0:
        n -= 1  # odd, so one court sits on the origin
    n = max(n, 1)
    # Counted before anything is made: a 100 km city is 14 million buildings.
    count = (n * n - 1) * p.cols * p.rows + 2 * p.rows
    if count > MAX_BUILDINGS:
        raise WorldError(f"city of {p.size_m:g} m: about {count} buildings, more than the "
                         f"{MAX_BUILDINGS} a generated city may have; use a smaller SIZE_M "
                         f"(at most about {_max_city_size(p):.0f} m)")
    check_memory(count * BUILDING_BYTES, f"a generated city of {count} buildings",
                 hint="use a smaller SIZE_M")
    rng = np.random.default_rng(int(seed))
    offs = (np.arange(n) - n // 2) * pitch
    # Building centres inside a court, relative to the court centre: columns spread to the
    # court's edges, rows too (city2: x at -15/+15 of a 55 m court, y at -20/0/+20).
    def spread(count: int, size: float) -> np.ndarray:
        if count == 1:
            return np.zeros(1)
        half = (p.court_m - size) / 2
        return np.linspace(-half, half, count)

    bx, by = p.building_m
    cx, cy = p.central_building_m
    ox, oy = spread(p.cols, bx), spread(p.rows, by)
    # Centre court: two columns of small buildings at the edges, the middle column free.
    cox, coy = spread(3, cx)[[0, 2]], spread(p.rows, cy)
    centres: list[tuple[float, float]] = []
    sizes: list[tuple[float, float]] = []
    names: list[str] = []
    for i, X in enumerate(offs):
        for j, Y in enumerate(offs):
            central = i == n // 2 and j == n // 2
            xs, ys, sz = (cox, coy, (cx, cy)) if central else (ox, oy, (bx, by))
            for a, x in enumerate(xs):
                for b, y in enumerate(ys):
                    centres.append((X + x, Y + y))
                    sizes.append(sz)
                    names.append(f"court_{i}_{j}/b_{a}_{b}")
    lo, hi = p.height_range_m
    st = p.height_step_m
    if st > 0 and math.floor(hi / st) >= math.ceil(lo / st):
        # Uniform over the multiples of the step inside the range (city2: 10, 20, ..., 120).
        k = rng.integers(math.ceil(lo / st), math.floor(hi / st) + 1, len(centres))
        h = k * st
    else:
        h = rng.uniform(lo, hi, len(centres))
    hz = np.asarray(h, float)
    xy = np.asarray(centres, float).reshape(-1, 2)
    buildings = Building.boxes(
        names, np.column_stack([np.asarray(sizes, float).reshape(-1, 2), hz]),
        np.column_stack([xy, hz / 2]))
    half = p.size_m / 2
    land = (-(p.court_m - 2 * cx) / 2 + 0.0, -p.court_m / 2, (p.court_m - 2 * cx) / 2,
            p.court_m / 2)
    meta: dict[str, object] = {
        "generator": "city", "seed": int(seed), "courts_per_side": n,
        "landing_area": land, "params": p.__dict__.copy(),
    }
    return World(buildings, (-half, -half, 0.0, half, half, CEILING_M), tuple(levels),
                 f"city:{seed}:{p.size_m:g}", meta)


def _max_city_size(p: CityParams) -> float:
    """The largest ``size_m`` whose city keeps within :data:`MAX_BUILDINGS`."""
    per_court = p.cols * p.rows
    n = math.isqrt(MAX_BUILDINGS // per_court)
    n -= 1 - n % 2
    return n * (p.court_m + p.street_m) - p.street_m


def city_from_spec(spec: str) -> World:
    """``city:SEED[:SIZE_M]`` -> :func:`generate_city` (SEED an integer >= 0, SIZE_M in
    metres, at least one court)."""
    parts = spec.split(":")
    if parts[0] != "city" or len(parts) not in (2, 3):
        raise WorldError(f"city spec {shown(spec)}: expected city:SEED[:SIZE_M]")
    where = f"city spec {shown(spec)}"
    seed = check_number(parts[1], f"{where}: SEED", 0, MAX_CITY_SEED, integer=True,
                        error=WorldError)
    p = CityParams()
    size = 200.0 if len(parts) == 2 else check_number(
        parts[2], f"{where}: SIZE_M", p.court_m, MAX_SIZE_M, unit="m", error=WorldError)
    return generate_city(seed, CityParams(size_m=size))


class CityLoader:
    """``city:SEED[:SIZE_M]`` -> :func:`generate_city` (the load options do not apply)."""

    name = "city"
    summary = "city:SEED[:SIZE_M] (a generated city)"

    def matches(self, src: str) -> bool:
        """Whether ``src`` is a ``city:`` spec."""
        return src.startswith("city:")

    def load(self, src: str, options: LoadOptions) -> Source:
        """The generated city of ``src`` (``city:SEED[:SIZE_M]``)."""
        return Source(city_from_spec(src), None, src)
