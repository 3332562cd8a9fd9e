"""Shared fixtures of the traffic tests: a small town of boxes with three flight levels
10 m apart, pads on its streets, and planned results reused across tests."""

from __future__ import annotations

import numpy as np
import pytest

from utm_toolkit.geometry.world import World
from utm_toolkit.traffic.demand import Demand, FlightRequest, Vertiport

LEVELS = (30.0, 40.0, 50.0)
#: Street crossings of the town (free ground, columns clear to the top level).
PADS = ((-100.0, -100.0), (100.0, 100.0), (-100.0, 100.0), (100.0, -100.0), (0.0, 0.0),
        (0.0, -100.0), (-100.0, 0.0), (100.0, 0.0), (0.0, 100.0))


def town() -> World:
    """300 m square, 16 blocks of 30 x 30 m (heights 20-60 m) centred at x, y in
    {-125, -50, 50, 125}, so the lines x, y in {-100, 0, 100} are free streets."""
    rng = np.random.default_rng(7)
    boxes = []
    for cx in (-50.0, 50.0, -150.0 + 25, 150.0 - 25):
        for cy in (-50.0, 50.0, -125.0, 125.0):
            h = float(rng.choice([20.0, 35.0, 45.0, 60.0]))
            boxes.append((cx - 15, cy - 15, 0.0, cx + 15, cy + 15, h))
    return World.from_boxes(boxes, bounds=(-150.0, -150.0, 0.0, 150.0, 150.0, 60.0),
                            levels=LEVELS, source="test-town")


@pytest.fixture(scope="session")
def world() -> World:
    return town()


def random_demand(seed: int, n: int, window_s: float, pads=PADS) -> Demand:
    rng = np.random.default_rng(seed)
    flights = []
    for i in range(n):
        a, b = rng.choice(len(pads), 2, replace=False)
        flights.append(FlightRequest(f"R{seed}_{i:03d}", pads[a], pads[b],
                                     float(rng.uniform(0, window_s)), int(rng.integers(0, 3)),
                                     i + 1))
    return Demand(tuple(flights), tuple(Vertiport(f"P{k}", *p) for k, p in enumerate(pads)))


def head_on_demand() -> Demand:
    """Pairs flying the same streets in opposite directions at the same time, and many
    flights sharing two pads."""
    pairs = [((-100.0, -100.0), (100.0, -100.0)), ((-100.0, 0.0), (100.0, 0.0)),
             ((0.0, -100.0), (0.0, 100.0))]
    flights = []
    k = 0
    for t in (0.0, 20.0):
        for a, b in pairs:
            for s, g in ((a, b), (b, a)):
                k += 1
                flights.append(FlightRequest(f"H{k:02d}", s, g, t, 0, k))
    for j in range(10):  # one pad, ten departures within 30 s, to one other pad
        k += 1
        flights.append(FlightRequest(f"H{k:02d}", (0.0, 0.0), (100.0, 100.0), 3.0 * j, 1, k))
    return Demand(tuple(flights))


def trajectories_of(result) -> dict[str, tuple[np.ndarray, np.ndarray]]:  # type: ignore[no-untyped-def]
    return {f.request.flight_id: (f.t, f.xyz) for f in result.accepted}
