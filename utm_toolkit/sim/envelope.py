"""Measured tracking envelopes: how far a vehicle flown by its controller strays from its
4D reference, per wind class, from a seeded Monte Carlo of the CasADi model.

A *run* flies one of the representative manoeuvres (:data:`MANOEUVRES`: a long straight
leg, a 90 degree turn, a level change at a 45 degree turn, each with its vertical take-off
and landing) closed loop (:func:`utm_toolkit.sim.fly`: the CasADi quadrotor model, the
cascaded PID, RK4) in a wind of the class's mean speed from a random direction, with gusts
(first-order Gauss-Markov) and white sensor noise, each seeded. The error of a sample is the
flown position's distance from the reference position *at the same instant* (the 4D
trajectory the traffic promised), horizontal and vertical, from take-off to the reference's
end. The envelope of a class is the ``quantile`` (p99.9) of those errors over every sample of
every run. *Landings* (a short leg at the lowest level, then the descent, :data:`LANDING`)
measure the landing delay: the same quantile of the time from the reference's end to
touchdown.

The cruise speed is the vehicle's, or slower in wind (:func:`robust_cruise_m_s`): a drone
that falls behind its 4D reference must be able to catch up, so the planned ground speed
keeps a share of headroom below what the vehicle can fly against the wind and its gusts
(flown at its limit, a drone's lag into a headwind grows with every metre of the leg).

Planning with an envelope (``utm traffic --fly``/``--robust``) adds its errors to the
building margin and to the intents' tracking allowance and holds each pad for the landing
delay after a landing, so what is flown keeps what was promised.

Files (``utm vehicle envelope --out FILE``): ``{"format": "utm-envelope/1", "vehicle",
"classes": [{"wind_m_s", "gust_m_s", "noise_m", "noise_m_s", "cruise_speed_m_s", "runs",
"seed", "quantile", "horizontal_m", "vertical_m", "landing_delay_s", "max_horizontal_m",
"max_vertical_m", "samples"}, ...]}``, read back through the input layer; measured ones are
also kept in the cache directory (``$UTM_CACHE_DIR``, ``off``) by their inputs.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError

FORMAT = "utm-envelope/1"
#: The quantile of the errors an envelope reports.
QUANTILE = 0.999
#: Representative manoeuvres (waypoints, m; the cruise at the paper's lowest level): a long
#: straight leg (a lag that builds up against the wind), a 90 degree turn, a level change at
#: a 45 degree turn, each with its vertical take-off and landing.
MANOEUVRES: tuple[tuple[tuple[float, float, float], ...], ...] = (
    ((0, 0, 0), (0, 0, 55), (900, 0, 55), (900, 0, 0)),
    ((0, 0, 0), (0, 0, 55), (250, 0, 55), (250, 250, 55), (250, 250, 0)),
    ((0, 0, 0), (0, 0, 55), (200, 0, 55), (200, 0, 65), (341.4, 141.4, 65),
     (341.4, 141.4, 0)),
)
#: The landing manoeuvre: a short leg, then the descent from the lowest level.
LANDING: tuple[tuple[float, float, float], ...] = (
    (0, 0, 0), (0, 0, 55), (40, 0, 55), (40, 0, 0))
#: Gusts of a wind class unless given: this share of its mean speed (m/s).
GUST_SHARE = 0.2
#: The robust cruise leaves the vehicle this factor of speed to catch up with.
HEADROOM = 1.25
#: Default sensor noise: position (m) and velocity (m/s) standard deviations.
NOISE = (0.05, 0.05)
_CODE = 1  # bump when what a run measures changes (cached envelopes become stale)


@dataclass(frozen=True)
class TrackingEnvelope:
    """A vehicle's measured tracking errors in one wind class (see the module docstring)."""

    vehicle: str
    wind_m_s: float
    gust_m_s: float
    noise_m: float
    noise_m_s: float
    cruise_speed_m_s: float
    runs: int
    landings: int
    seed: int
    quantile: float
    horizontal_m: float
    vertical_m: float
    landing_delay_s: float
    max_horizontal_m: float
    max_vertical_m: float
    samples: int

    def to_json(self) -> dict[str, Any]:
        """The envelope as a class of an envelope file (the vehicle is the file's)."""
        return {k: v for k, v in asdict(self).items() if k != "vehicle"}

    @staticmethod
    def from_json(vehicle: str, obj: Any, where: str) -> TrackingEnvelope:
        """One class of an envelope file, its shape and numbers checked first (errors name
        ``where`` and the field: a negative error, say)."""
        from ..io.schema import check_shape

        doc = check_shape(obj, CLASS_SHAPE(), where)
        return TrackingEnvelope(vehicle, **{k: doc[k] for k in _FIELDS})


#: The fields of a class in an envelope file, in order.
_FIELDS = ("wind_m_s", "gust_m_s", "noise_m", "noise_m_s", "cruise_speed_m_s", "runs",
           "landings", "seed", "quantile", "horizontal_m", "vertical_m", "landing_delay_s",
           "max_horizontal_m", "max_vertical_m", "samples")


def CLASS_SHAPE() -> Any:  # noqa: N802 - a shape, built when io.schema is imported
    """The shape of one wind class in an envelope file."""
    from ..io.schema import Int, Num, Obj

    m = Num(0.0, 1000.0)
    return Obj({"wind_m_s": Num(0.0, 100.0), "gust_m_s": Num(0.0, 50.0),
                "noise_m": Num(0.0, 10.0), "noise_m_s": Num(0.0, 10.0),
                "cruise_speed_m_s": Num(0.0, 100.0), "runs": Int(1, 10_000),
                "landings": Int(1, 10_000),
                "seed": Int(0, 2**31 - 1), "quantile": Num(0.5, 1.0), "horizontal_m": m,
                "vertical_m": m, "landing_delay_s": Num(0.0, 3600.0), "max_horizontal_m": m,
                "max_vertical_m": m, "samples": Int(0, 2**62)})


def robust_cruise_m_s(vehicle: Any, wind_m_s: float, gust_m_s: float) -> float:
    """The cruise speed (m/s) a traffic plans at in a wind class: the vehicle's, or less,
    so that it can fly :data:`HEADROOM` times faster against the wind and two gust
    deviations within its drag-limited top speed (at least the toolkit's slowest cruise)."""
    from ..dynamics.quad import load_vehicle
    from ..io.limits import MIN_CRUISE_SPEED_M_S

    v = load_vehicle(vehicle)
    room = (v.reachable_speed_m_s - float(wind_m_s) - 2.0 * float(gust_m_s)) / HEADROOM
    return float(min(v.cruise_speed_m_s, max(room, MIN_CRUISE_SPEED_M_S)))


def measure_envelope(vehicle: Any = "ardrone2", wind_m_s: float = 0.0, *,
                     gust_m_s: float | None = None,
                     sensor_noise: Sequence[float] | str | None = NOISE, runs: int = 12,
                     landings: int = 48, seed: int = 0,
                     cruise_speed_m_s: float | None = None, dt_s: float = 0.01,
                     quantile: float = QUANTILE, cache_dir: str = "") -> TrackingEnvelope:
    """The vehicle's envelope in a wind of mean speed ``wind_m_s`` (m/s) from random
    directions (see the module docstring): ``runs`` runs over the manoeuvres in turn and
    ``landings`` landings, at ``cruise_speed_m_s`` (default :func:`robust_cruise_m_s`).
    Cached on disk by its inputs (``cache_dir``: ``''`` the default, ``'off'`` none).

    Raises
    ------
    InputError
        A negative or non-finite wind, gust or noise, runs < 1, an unknown vehicle.
    SimulationError
        A wind the vehicle cannot hold against.
    """
    from ..dynamics.quad import load_vehicle
    from ..io.inputs import check_number
    from .flight import check_flight_options, check_noise

    veh = load_vehicle(vehicle)
    w = check_number(wind_m_s, "wind", 0.0, 100.0, unit="m/s")
    g = w * GUST_SHARE if gust_m_s is None else check_number(gust_m_s, "gust", 0.0, 50.0,
                                                              unit="m/s")
    noise = check_noise(sensor_noise)
    n = int(check_number(runs, "runs", 1, 10_000, integer=True))
    nl = int(check_number(landings, "landings", 1, 10_000, integer=True))
    sd = int(check_number(seed, "seed", 0, 2**31 - 1, integer=True))
    q = check_number(quantile, "quantile", 0.5, 1.0, unit="")
    if cruise_speed_m_s is None:
        cruise_speed_m_s = robust_cruise_m_s(veh, w, g)
    _, gust, dt, cruise = check_flight_options(veh, (w, 0.0, 0.0), g, cruise_speed_m_s, dt_s)
    key = {"code": _CODE, "vehicle": _vehicle_digest(veh), "wind": w, "gust": gust,
           "noise": list(noise), "runs": n, "landings": nl, "seed": sd, "cruise": cruise,
           "dt": dt, "quantile": q}
    cached = _cache_get(key, veh.name, cache_dir)
    if cached is not None:
        return cached
    env = _measure(veh, w, gust, noise, n, nl, sd, cruise, dt, q)
    _cache_put(key, env, cache_dir)
    return env


def _measure(veh: Any, w: float, gust: float, noise: tuple[float, float], runs: int,
             landings: int, seed: int, cruise: float, dt: float, q: float
             ) -> TrackingEnvelope:
    rng = np.random.default_rng(seed)
    dh_all: list[np.ndarray] = []
    dv_all: list[np.ndarray] = []
    delays: list[float] = []
    for r in range(runs + landings):
        route = MANOEUVRES[r % len(MANOEUVRES)] if r < runs else LANDING
        theta = float(rng.uniform(0.0, 2 * math.pi))
        dh, dv, delay = _run(veh, np.asarray(route, dtype=float),
                             (w * math.cos(theta), w * math.sin(theta), 0.0), gust, noise,
                             int(rng.integers(0, 2**31 - 1)), cruise, dt)
        if r < runs:
            dh_all.append(dh)
            dv_all.append(dv)
        else:
            delays.append(delay)
    if not all(math.isfinite(d) for d in delays):
        from ..errors import SimulationError

        raise SimulationError(f"{veh.name} did not land in every run in a {w:g} m/s wind: "
                              "no envelope")
    dh, dv = np.concatenate(dh_all), np.concatenate(dv_all)
    return TrackingEnvelope(veh.name, w, gust, noise[0], noise[1], cruise, runs, landings,
                            seed, q, float(np.quantile(dh, q)), float(np.quantile(dv, q)),
                            float(np.quantile(np.asarray(delays), q)), float(dh.max()),
                            float(dv.max()), int(len(dh)))


def _run(veh: Any, route: np.ndarray, wind: tuple[float, float, float], gust: float,
         noise: tuple[float, float], seed: int, cruise: float, dt: float
         ) -> tuple[np.ndarray, np.ndarray, float]:
    """One flight: horizontal and vertical errors (m) at every control instant until the
    reference ends, and the landing delay (s; inf when it did not land)."""
    from .flight import fly
    from .reference import RouteReference

    f = fly(route, veh, wind=wind, gust_m_s=gust, cruise_speed_m_s=cruise, dt_s=dt,
            seed=seed, warn=False, sensor_noise=noise)
    ref = RouteReference(route, cruise, veh.max_climb_m_s, veh.max_descent_m_s,
                         veh.max_accel_m_s2)
    sel = f.t <= ref.duration_s
    P, _, _ = ref.sample(f.t[sel])
    d = f.states[sel, 0:3] - P
    end = float(f.t[-1]) if f.status == "landed" else math.inf
    return np.hypot(d[:, 0], d[:, 1]), np.abs(d[:, 2]), max(0.0, end - ref.duration_s)


def _vehicle_digest(veh: Any) -> str:
    return hashlib.sha256(repr(veh).encode()).hexdigest()[:16]


def _cache_path(key: dict[str, Any], cache_dir: str) -> Path | None:
    from ..geometry.freespace.cache import cache_dir as directory

    d = directory(cache_dir)
    if d is None:
        return None
    digest = hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:24]
    return d / f"envelope-{digest}.json"


def _cache_get(key: dict[str, Any], vehicle: str, cache_dir: str) -> TrackingEnvelope | None:
    p = _cache_path(key, cache_dir)
    if p is None or not p.is_file():
        return None
    try:
        envs = read_envelopes(p)
    except InputError:
        return None  # a damaged cache entry is measured again and rewritten
    return envs[0] if envs and envs[0].vehicle == vehicle else None


def _cache_put(key: dict[str, Any], env: TrackingEnvelope, cache_dir: str) -> None:
    import contextlib

    p = _cache_path(key, cache_dir)
    if p is None:
        return
    with contextlib.suppress(OSError, InputError):
        p.parent.mkdir(parents=True, exist_ok=True)
        write_envelopes(p, [env])


# ============================================================================ files
def write_envelopes(path: str | Path, envelopes: Sequence[TrackingEnvelope]) -> Path:
    """An envelope file of one vehicle's classes."""
    from ..io.outputs import atomic_write

    if not envelopes:
        raise InputError("no envelope to write")
    doc = {"format": FORMAT, "vehicle": envelopes[0].vehicle,
           "classes": [e.to_json() for e in envelopes]}
    p = Path(path)
    atomic_write(p, json.dumps(doc, indent=1, allow_nan=False) + "\n", "envelope file")
    return p


def read_envelopes(path: str | Path) -> list[TrackingEnvelope]:
    """The classes of an envelope file (regular file, bounded JSON, shape and numbers
    checked: a negative error is one line naming the class and the field)."""
    from ..io.inputs import load_json
    from ..io.schema import Anything, List, Obj, Str, check_shape

    where = f"envelope file {str(path)!r}"
    doc = load_json(path, "envelope file", max_bytes=1 << 20)
    check_shape(doc, Obj({"format": Str((FORMAT,)), "vehicle": Str(max_chars=200),
                          "classes": List(Anything(), max_items=1000)}), where)
    if not doc["classes"]:
        raise InputError(f"{where}: classes: expected at least one wind class")
    return [TrackingEnvelope.from_json(doc["vehicle"], c, f"{where} classes[{i}]")
            for i, c in enumerate(doc["classes"])]


def envelope_for(envelopes: Sequence[TrackingEnvelope], wind_m_s: float,
                 where: str = "envelope") -> TrackingEnvelope:
    """The class that covers a wind of ``wind_m_s`` (the smallest class at or above it)."""
    fit = sorted((e for e in envelopes if e.wind_m_s >= wind_m_s - 1e-9),
                 key=lambda e: e.wind_m_s)
    if not fit:
        top = max(e.wind_m_s for e in envelopes)
        raise InputError(f"{where}: no wind class covers {wind_m_s:g} m/s (its strongest is "
                         f"{top:g} m/s); measure one with utm vehicle envelope --wind "
                         f"{wind_m_s:g}")
    return fit[0]
