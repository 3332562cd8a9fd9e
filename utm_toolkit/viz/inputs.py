"""Inputs of the viewer: route files (PlanResult JSON) and flight trajectories (CSV).

Every loader raises :class:`~utm_toolkit.errors.InputError` naming the file and what was
expected; nothing from numpy or json escapes for bad input.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import InputError
from ..io.inputs import parse_json, read_text, shown
from ..io.limits import MAX_COORD_M, check_memory

if TYPE_CHECKING:  # pragma: no cover
    from ..planners.base import PlanResult

#: Columns of the flight engineer's trajectory CSV (issue 5).
FLIGHT_COLUMNS = (
    "t", "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz",
    "p", "q", "r", "u1", "u2", "u3", "u4",
)


@dataclass(frozen=True, eq=False)
class Flight:
    """A flown trajectory in the world frame.

    Parameters
    ----------
    t
        Times (s), shape (N,), non-decreasing.
    position
        Positions (m), shape (N, 3), ENU world frame.
    quaternion
        Attitudes as unit quaternions ``(qw, qx, qy, qz)``, shape (N, 4), or None (level flight).
    source
        File or description, for messages.
    """

    t: np.ndarray
    position: np.ndarray
    quaternion: np.ndarray | None = None
    source: str = ""


# ----------------------------------------------------------------------------- routes
def _route_from_obj(obj: Any, where: str) -> PlanResult:
    from ..planners.base import PlanResult

    if not isinstance(obj, Mapping):
        raise InputError(f"{where}: expected a route object (as printed by `utm plan --json`), "
                         f"got {type(obj).__name__}")
    if "planner" not in obj or "status" not in obj:
        raise InputError(f"{where}: route object lacks 'planner' or 'status'; expected the "
                         "`utm plan --json` format")
    wps = obj.get("waypoints", [])
    if not isinstance(wps, list) or any(
        not isinstance(p, list | tuple) or len(p) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in p)
        for p in wps
    ):
        raise InputError(f"{where}: 'waypoints' must be a list of [x, y, z] numbers in metres")
    try:
        res = PlanResult.from_json(obj)
    except (InputError, ValueError, TypeError, IndexError, OverflowError) as exc:
        raise InputError(f"{where}: {str(exc)[:200]}") from None
    if not np.all(np.isfinite(res.path)):
        raise InputError(f"{where}: route {shown(res.planner)} has a NaN or infinite waypoint")
    if len(res.path) and np.abs(res.path).max() > MAX_COORD_M:
        raise InputError(f"{where}: route {shown(res.planner)} has a waypoint beyond "
                         f"+-{MAX_COORD_M:g} m of the origin")
    return res


def _routes_from_file(path: Path) -> list[PlanResult]:
    text = read_text(path, "routes file")
    if path.suffix == ".jsonl":
        return _routes_from_jsonl(path, text)
    doc = parse_json(text, f"routes file {path}")
    items = doc if isinstance(doc, list) else [doc]
    if not items:
        raise InputError(f"routes file {path}: empty list; expected at least one route")
    return [_route_from_obj(o, f"routes file {path}" + (f" item {i}" if len(items) > 1 else ""))
            for i, o in enumerate(items)]


def _routes_from_jsonl(path: Path, text: str) -> list[PlanResult]:
    """A comparison's routes.jsonl: one run per line; each route is named after its
    configuration, scenario and run so every run is its own object in the scene."""
    from dataclasses import replace

    out = []
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        where = f"routes file {path} line {n}"
        obj = parse_json(line, where)
        res = _route_from_obj(obj, where)
        label = "/".join(str(obj[k]) for k in ("config", "scenario") if k in obj)
        if "run" in obj:
            label += f"/run{obj['run']}"
        out.append(replace(res, planner=label or res.planner))
    if not out:
        raise InputError(f"routes file {path}: no routes in it")
    return out


def load_routes(src: str | os.PathLike[str]) -> list[PlanResult]:
    """Read routes: a JSON file of one PlanResult object or a list of them (what
    ``utm plan --json`` prints), a comparison's ``routes.jsonl`` (one run per line), or a
    directory searched recursively for ``route.json`` files (any ``*.json`` if there is
    none).

    Raises
    ------
    InputError
        Naming the file when it is missing, not JSON or not a route.
    """
    p = Path(src)
    if p.is_dir():
        files = _route_files(p)
        if not files:
            raise InputError(f"routes directory {p}: no route.json or *.json files in it")
        out: list[PlanResult] = []
        for f in files:
            out.extend(_routes_from_file(f))
        return out
    if not p.exists() and not p.is_symlink():
        raise InputError(f"routes file {p} does not exist")
    return _routes_from_file(p)


#: Most route files read from one routes directory.
MAX_ROUTE_FILES = 10_000


def _route_files(root: Path) -> list[Path]:
    """``route.json`` files under ``root`` (else any ``*.json``), symbolic links to folders
    not followed (no loops), at most :data:`MAX_ROUTE_FILES`."""
    named: list[Path] = []
    other: list[Path] = []
    for folder, dirs, names in os.walk(root):
        dirs.sort()
        for n in sorted(names):
            if n.endswith(".json"):
                (named if n == "route.json" else other).append(Path(folder) / n)
        if len(named) + len(other) > MAX_ROUTE_FILES:
            raise InputError(f"routes directory {root}: more than {MAX_ROUTE_FILES} JSON files "
                             "in it; give the files you want")
    return sorted(named) or sorted(other)


def as_routes(routes: Any) -> list[PlanResult]:
    """Normalise what :func:`~utm_toolkit.viz.show` accepts as routes: PlanResults, route
    dicts, file or directory paths, ``(name, waypoints)`` pairs, or a sequence of those."""
    from ..planners.base import SOLVED, PlanResult

    if routes is None:
        return []
    if isinstance(routes, PlanResult | Mapping | str | os.PathLike):
        routes = [routes]
    out: list[PlanResult] = []
    for i, r in enumerate(routes):
        if isinstance(r, PlanResult):
            out.append(r)
        elif isinstance(r, Mapping):
            out.append(_route_from_obj(r, f"route {i}"))
        elif isinstance(r, str | os.PathLike):
            out.extend(load_routes(r))
        elif isinstance(r, tuple) and len(r) == 2 and isinstance(r[0], str):
            pts = np.asarray(r[1], dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
                raise InputError(f"route {r[0]!r}: waypoints must be a finite (N, 3) array in m")
            out.append(PlanResult(planner=r[0], status=SOLVED, waypoints=tuple(map(tuple, pts))))
        else:
            raise InputError(f"route {i}: unsupported type {type(r).__name__}; expected a "
                             "PlanResult, a route dict, a file path or (name, waypoints)")
    return out


# ----------------------------------------------------------------------------- flight
def load_flight(path: str | os.PathLike[str]) -> Flight:
    """Read a trajectory CSV with a header naming at least ``t,x,y,z`` (the flight issue
    writes ``t,x,y,z,vx,vy,vz,qw,qx,qy,qz,p,q,r,u1,u2,u3,u4``).

    Raises
    ------
    InputError
        Naming the file when it is missing, lacks columns, has non-numeric or non-finite
        values, fewer than 2 rows, or times that go backwards.
    """
    p = Path(path)
    header, _, body = read_text(p, "flight file").partition("\n")
    cols = [c.strip() for c in header.strip().split(",")]
    missing = [c for c in ("t", "x", "y", "z") if c not in cols]
    if missing:
        raise InputError(f"flight file {p}: header lacks column(s) {', '.join(missing)}; "
                         f"expected a CSV with columns {','.join(FLIGHT_COLUMNS)}")
    rows = [ln for ln in body.splitlines() if ln.strip()]
    check_memory(8.0 * len(rows) * len(cols) * 3, f"flight file {p}: {len(rows)} rows of "
                 f"{len(cols)} columns", hint="give a shorter trajectory")
    data = np.empty((len(rows), len(cols)))
    for i, ln in enumerate(rows):
        parts = ln.split(",")
        if len(parts) != len(cols):
            raise InputError(f"flight file {p}: line {i + 2} has {len(parts)} fields; "
                             f"the header has {len(cols)}")
        try:
            data[i] = [float(v) for v in parts]
        except ValueError:
            raise InputError(f"flight file {p}: line {i + 2} has a non-numeric value") from None
    idx = {c: k for k, c in enumerate(cols)}
    quat = None
    if all(c in idx for c in ("qw", "qx", "qy", "qz")):
        quat = data[:, [idx["qw"], idx["qx"], idx["qy"], idx["qz"]]]
    return _check_flight(
        data[:, idx["t"]], data[:, [idx["x"], idx["y"], idx["z"]]], quat, f"flight file {p}"
    )


def _check_flight(t: np.ndarray, pos: np.ndarray, quat: np.ndarray | None, where: str) -> Flight:
    t = np.asarray(t, dtype=float).reshape(-1)
    pos = np.asarray(pos, dtype=float).reshape(-1, 3)
    if len(t) < 2 or len(pos) != len(t):
        raise InputError(f"{where}: needs at least 2 samples of t, x, y, z; got {len(t)}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(pos))):
        raise InputError(f"{where}: t, x, y or z has a NaN or infinite value")
    if np.abs(pos).max() > MAX_COORD_M:
        raise InputError(f"{where}: a position lies beyond +-{MAX_COORD_M:g} m of the origin")
    if np.any(np.diff(t) < 0):
        k = int(np.argmax(np.diff(t) < 0))
        raise InputError(f"{where}: time goes backwards at sample {k + 1} "
                         f"({t[k]:g} s -> {t[k + 1]:g} s)")
    if quat is not None:
        quat = np.asarray(quat, dtype=float).reshape(-1, 4)
        norms = np.linalg.norm(quat, axis=1)
        if not np.all(np.isfinite(quat)) or np.any(norms < 1e-9):
            raise InputError(f"{where}: quaternion qw,qx,qy,qz is zero or not finite")
        quat = quat / norms[:, None]
    return Flight(t=t, position=pos, quaternion=quat, source=where)


def as_flight(flight: Any) -> Flight | None:
    """Normalise what :func:`~utm_toolkit.viz.show` accepts as a flight: a :class:`Flight`, a
    CSV path, an array with columns ``t, x, y, z[, ...]`` (18 columns = the CSV layout), a
    mapping / DataFrame with columns ``t, x, y, z`` (and optionally ``qw..qz``), or an object
    with such attributes (``t`` and ``position(s)``/``quaternion(s)``, e.g. a
    ``sim.Trajectory``, or ``t`` and ``states`` like ``sim.FlightResult``)."""
    if flight is None or isinstance(flight, Flight):
        return flight
    if isinstance(flight, str | os.PathLike):
        return load_flight(flight)
    if isinstance(flight, np.ndarray):
        a = np.asarray(flight, dtype=float)
        if a.ndim != 2 or a.shape[1] < 4:
            raise InputError(f"flight array has shape {a.shape}; expected (N, >=4) t,x,y,z,...")
        quat = a[:, 7:11] if a.shape[1] >= 11 else None
        return _check_flight(a[:, 0], a[:, 1:4], quat, "flight array")

    def get(name: str) -> Any:
        if isinstance(flight, Mapping) or hasattr(flight, "columns"):
            try:
                return flight[name]
            except (KeyError, IndexError):
                return None
        return getattr(flight, name, None)

    t = get("t")
    pos = get("position") if get("position") is not None else get("positions")
    states = get("states")
    if pos is None and states is not None and np.ndim(states) == 2 and np.shape(states)[1] >= 10:
        # sim.FlightResult: states = x, y, z, vx, vy, vz, qw, qx, qy, qz, ...
        pos = np.asarray(states)[:, 0:3]
        if get("quaternion") is None and get("quaternions") is None:
            return _check_flight(np.asarray(t), pos, np.asarray(states)[:, 6:10], "flight")
    if pos is None and all(get(c) is not None for c in ("x", "y", "z")):
        pos = np.column_stack([np.asarray(get(c), dtype=float) for c in ("x", "y", "z")])
    if t is None or pos is None:
        raise InputError(f"flight of type {type(flight).__name__} has no t and x, y, z; "
                         "expected a trajectory CSV path or columns t,x,y,z")
    quat = get("quaternion") if get("quaternion") is not None else get("quaternions")
    if quat is None and all(get(c) is not None for c in ("qw", "qx", "qy", "qz")):
        quat = np.column_stack([np.asarray(get(c), dtype=float) for c in ("qw", "qx", "qy", "qz")])
    return _check_flight(np.asarray(t), np.asarray(pos), quat, "flight")


# ----------------------------------------------------------------------------- frame checks
def frame_tolerance(bounds: Sequence[float]) -> float:
    """Slack (m) allowed outside the world bounds before data is called mismatched."""
    ext = max(bounds[3] - bounds[0], bounds[4] - bounds[1], 1.0)
    return max(5.0, 0.05 * ext)


def check_in_frame(points: np.ndarray, bounds: Sequence[float], what: str) -> None:
    """Raise InputError when ``points`` (N, 3) leave the world ``bounds`` by more than
    :func:`frame_tolerance` (a routes or flight file from another world, or in another frame).
    """
    if len(points) == 0:
        return
    tol = frame_tolerance(bounds)
    lo = np.array(bounds[:3], dtype=float) - tol
    hi = np.array(bounds[3:], dtype=float) + tol
    lo[2] = min(lo[2], -tol)  # the ground is z = 0 whatever zmin says
    bad = np.any((points < lo) | (points > hi), axis=1)
    if np.any(bad):
        k = int(np.argmax(bad))
        p = points[k]
        raise InputError(
            f"{what}: point {k} ({p[0]:.6g}, {p[1]:.6g}, {p[2]:.6g}) m lies outside the world "
            f"bounds x [{bounds[0]:g}, {bounds[3]:g}], y [{bounds[1]:g}, {bounds[4]:g}], "
            f"z [{min(bounds[2], 0):g}, {bounds[5]:g}] (+{tol:g} m); expected world-frame "
            "metres of the same world"
        )
