"""The documented limits on every number the toolkit accepts, and the memory budget.

Numbers from files and the command line are checked against these limits *before* anything
is allocated or handed to native code (FCL, qhull, OMPL, CasADi): a coordinate of 1e300 m is
not a city, and one that reaches FCL can crash it. The table in ``README.md`` beside this file
explains each value; change a limit here and there together.

Large allocations (grids, rasters, level lists, simulations, pair sets, generated cities)
are estimated first and refused with :func:`check_memory` when the estimate exceeds the
memory budget (:func:`memory_budget`).
"""

from __future__ import annotations

import math
import os

from ..errors import ResourceError

# ---------------------------------------------------------------------------- geometry
#: Largest absolute world coordinate (m): x, y, z of points, poses, bounds, origins. A local
#: ENU frame wider than 2000 km is not one city (and float64 keeps 0.1 nm steps at 1e6 m).
MAX_COORD_M = 1e6
#: Sizes (m) of one thing: a box side, a radius, a cylinder length, a city's side.
MIN_SIZE_M = 1e-6
MAX_SIZE_M = 1e5
#: Largest angle (rad) of a pose; beyond it a float angle has lost all precision.
MAX_ANGLE_RAD = 1e6
#: Flight-level altitudes (m above ground) lie in [0, MAX_ALTITUDE_M].
MAX_ALTITUDE_M = 1e4
#: Most flight levels one grid or raster may have.
MAX_LEVELS = 1000
#: Cell sizes (m) of grids and rasters.
MIN_RESOLUTION_M = 1e-3
MAX_RESOLUTION_M = 1e4
#: Largest margin (m) a route may be asked to keep.
MAX_MARGIN_M = 1e4
#: Most buildings a generated city (``city:SEED:SIZE_M``) or a grid's prisms may have.
MAX_BUILDINGS = 200_000
#: Memory (bytes) one building of a World takes, mesh and caches included (measured on
#: boxes: ~6 KB; rounded up for cylinders and FCL objects).
BUILDING_BYTES = 16_000
#: Most features one geodata file (OpenStreetMap, GeoJSON, GeoParquet) may give before
#: ``--bbox`` clips them. What lies inside the box (buildings, parts and regulated
#: elements) is held to MAX_BUILDINGS; without a box, every feature read is.
MAX_GEODATA_FEATURES = 1_000_000

# ---------------------------------------------------------------------------- planning
#: Planning time budget per query (s): (0, MAX_TIME_BUDGET_S]; OMPL's termination timers
#: overflow on absurd values.
MAX_TIME_BUDGET_S = 86_400.0
#: Seeds are integers in [0, MAX_SEED] (OMPL takes an unsigned 32-bit seed).
MAX_SEED = 2**32 - 1
#: Most runs (pairs x planners x runs) one comparison may have.
MAX_RUNS = 1_000_000
#: Most start/goal pairs of one comparison (drawn or read from a file).
MAX_PAIRS = 100_000
#: Most flights of one traffic demand (generated or read from a file).
MAX_FLIGHTS = 100_000
#: Most planner (or traffic strategy) configurations one comparison or study compares.
MAX_CONFIGS = 1000
#: Priority classes of traffic demand are integers in [0, MAX_PRIORITY].
MAX_PRIORITY = 1000
#: Most vertiports of one traffic demand (placed on free ground or read from a file).
MAX_VERTIPORTS = 10_000
#: Relative weights of vertiports lie in [MIN_WEIGHT, MAX_SUMMED]: normalised, even the
#: smallest against the largest stays a normal float64.
MIN_WEIGHT = 1e-12
#: Characters of one field of a CSV file we read (a flight id, a vertiport name, a number).
MAX_FIELD_CHARS = 256
#: Longest traffic duration (s): a demand window, a flight's largest delay.
MAX_DURATION_S = 1e7

# ---------------------------------------------------------------------------- constraints
#: Largest air-route network file (bytes) and most edges one may hold.
MAX_NETWORK_BYTES = 1 << 30
MAX_NETWORK_EDGES = MAX_GEODATA_FEATURES
#: Most vertices of one network edge's polyline.
MAX_EDGE_POINTS = 100_000
#: Most constraints (UAS zones, constraint references) one constraints file may hold.
MAX_CONSTRAINTS = 10_000
#: Most volumes of all the constraints of one file together.
MAX_CONSTRAINT_VOLUMES = 100_000
#: Most vertices of one constraint outline (its rings together, the closing repeat aside).
MAX_OUTLINE_VERTICES = 1000
#: Longest time-bounded activation (s): a start and an end without a weekly schedule cover
#: at most one day; longer restrictions are permanent or scheduled.
MAX_ACTIVATION_S = 86_400.0

# ---------------------------------------------------------------------------- studies
#: Most cells (combinations of worlds and grid values) one study may have; counted from the
#: lengths of its axes before any value is checked or any cell is made.
MAX_STUDY_CELLS = 10_000
#: Most runs (cells x pairs x configurations x repetitions) one study may have; counted
#: before any world is loaded.
MAX_STUDY_RUNS = 1_000_000
#: Values of one study grid axis (margins, airspaces, regulations, flights, separations).
MAX_GRID_VALUES = 1000
#: Repetitions (``runs``) of one study.
MAX_REPETITIONS = 10_000
#: Largest magnitude of a number that is summed or averaged with many others: run times
#: (ms), route lengths and clearances (m) read back from run logs, traffic metrics, priority
#: shares, vertiport weights. A sum of MAX_RUNS such numbers stays finite (and far from
#: float64's range), so a summary or a normalisation never turns into inf or NaN.
MAX_SUMMED = 1e12

# ---------------------------------------------------------------------------- simulation
#: Smallest control period (s) of the flight simulator (a 1 kHz loop).
MIN_DT_S = 1e-3
#: Slowest cruise speed (m/s) a flight may be asked to keep.
MIN_CRUISE_SPEED_M_S = 0.1
#: Most control steps of one simulated flight (at 100 Hz: 2.8 h of flight, ~2 min of wall
#: time).
MAX_SIM_STEPS = 1_000_000
#: Memory (bytes) one simulated control step takes (reference, wind, state, commands and the
#: metrics computed from them, float64).
SIM_STEP_BYTES = 80 * 8

# ---------------------------------------------------------------------------- files
#: Nesting depth of YAML and JSON documents (our formats need < 10; GeoJSON ~8).
MAX_DEPTH = 64
#: Nodes a YAML document may expand to, aliases counted as many times as they are used (the
#: "billion laughs" document expands 9 aliases to 10^9 nodes).
MAX_YAML_NODES = 1_000_000
#: Characters of a value quoted in an error message.
MAX_SHOWN_CHARS = 60

#: Memory the toolkit allows itself for one estimated allocation (bytes), before the
#: machine's own limits (:func:`memory_budget`). ``UTM_MEMORY_LIMIT`` (bytes, or with a
#: K/M/G suffix) overrides it.
MEMORY_LIMIT_BYTES = int(8e9)


def _env_limit() -> int | None:
    text = os.environ.get("UTM_MEMORY_LIMIT", "").strip().upper()
    if not text:
        return None
    scale = {"K": 1e3, "M": 1e6, "G": 1e9, "T": 1e12}.get(text[-1:], 1.0)
    try:
        v = float(text[:-1] if scale != 1.0 else text) * scale
    except ValueError:
        return None
    return int(v) if math.isfinite(v) and v > 0 else None


def _address_space_headroom() -> float:
    """Bytes left under this process's RLIMIT_AS (inf when unlimited)."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):
        return math.inf
    if soft == resource.RLIM_INFINITY or soft < 0:
        return math.inf
    try:
        with open("/proc/self/statm") as fh:
            used = int(fh.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        used = 0
    return max(0.0, float(soft - used))


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (OSError, ValueError, AttributeError):
        return math.inf


def memory_budget() -> float:
    """Bytes one allocation may take: the smallest of :data:`MEMORY_LIMIT_BYTES` (or
    ``UTM_MEMORY_LIMIT``), 80 % of the physical memory and 80 % of what this process's
    address-space limit (``ulimit -v``) leaves."""
    limit = float(_env_limit() or MEMORY_LIMIT_BYTES)
    return min(limit, 0.8 * _physical_memory(), 0.8 * _address_space_headroom())


def check_memory(n_bytes: float, what: str, limit: float | None = None,
                 hint: str = "use a coarser --resolution, --reduce K or smaller bounds") -> None:
    """Refuse an allocation estimated at ``n_bytes`` when it exceeds ``limit`` (default
    :func:`memory_budget`).

    Parameters
    ----------
    n_bytes
        The estimate (bytes); may be a huge int or inf.
    what
        What needs it, for the message (e.g. ``"rasterising 7 levels of 200 x 200 cells"``).
    hint
        What the user can do instead.

    Raises
    ------
    ResourceError
        With the estimate and the budget in GB.
    """
    budget = memory_budget() if limit is None else float(limit)
    try:
        need = float(n_bytes)
    except OverflowError:
        need = math.inf
    if not need <= budget:  # NaN counts as too much
        shown = f"{need / 1e9:.1f} GB" if math.isfinite(need) and need < 1e15 else \
            "more than 1e6 GB"
        raise ResourceError(f"{what} needs about {shown}, more than the {budget / 1e9:.1f} GB "
                            f"limit; {hint}")
