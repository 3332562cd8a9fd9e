"""The traffic-strategy contract, checked for every strategy in the registry (built-in,
plugins) and for the template of ``traffic/_template.py`` (registered in-process here).

Each strategy plans the same small traffic in the test town: random flights between the
street pads, most of them meeting others when flown unmanaged, plus one whose take-off
column is too close to a building for any flight level. Its outcomes are checked against
references built in the tests: clearance by python-fcl objects of the town's boxes,
separation by the brute-force closest approach of ``brute.py``. What is expected of a
strategy beyond the common contract comes from what it declares (``separates``), not from
a list of names here.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from functools import cache

import numpy as np
import pytest

from tests.contract import bad_values, fcl_clearance, registered
from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.traffic._template import GroundDelayStrategy
from utm_toolkit.traffic.core import TrafficResult, plan_traffic
from utm_toolkit.traffic.demand import Demand, FlightRequest
from utm_toolkit.traffic.strategies import available, make_strategy, registry

from .brute import brute_conflicts
from .conftest import random_demand, town, trajectories_of

H, V = 30.0, 10.0
MARGIN = 2.0
MAX_DELAY_S = 300.0
TEMPLATES = (GroundDelayStrategy,)
NAMES = sorted({*available(), *(c.name for c in TEMPLATES)})
#: 1 m from the wall of the block centred at (-50, -50): inside the 2 m margin of its side
#: all the way up, so no flight level can be reached from it.
CRAMPED = (-34.0, -50.0)


@pytest.fixture(autouse=True)
def _templates_registered() -> Iterator[None]:
    yield from registered(registry, TEMPLATES)


@cache
def world():  # type: ignore[no-untyped-def]
    return town()


@cache
def demand() -> Demand:
    d = random_demand(5, 16, 60.0)
    return Demand((*d.flights, FlightRequest("CRAMPED", CRAMPED, (100.0, 100.0), 10.0, 0, 99)))


@cache
def planned(name: str) -> TrafficResult:
    return plan_traffic(world(), demand(), name, (H, V), margin_m=MARGIN,
                        max_delay_s=MAX_DELAY_S, intents=False, baseline=True)


def boxes() -> list[tuple[float, ...]]:
    return [tuple(float(v) for v in np.ravel(b.bounds)) for b in world().buildings]


def test_the_template_is_not_a_builtin() -> None:
    assert {"none", "layers", "deconflict"} <= set(NAMES)
    assert GroundDelayStrategy.name in registry
    assert registry.get(GroundDelayStrategy.name).distribution == "(in-process)"
    assert registry.get("deconflict").builtin


@pytest.mark.parametrize("name", NAMES)
def test_one_outcome_per_flight(name: str) -> None:
    res = planned(name)
    assert [o.request.flight_id for o in res.flights] == [f.flight_id for f in demand().flights]
    assert all(o.status in ("accepted", "rejected") for o in res.flights)
    m = res.metrics
    assert (m["flights_requested"], m["flights_accepted"] + m["flights_rejected"]) == \
        (len(demand()), len(demand()))
    assert m["strategy"] == name
    for o in res.rejected:
        assert o.reason and "\n" not in o.reason
        assert o.plan is None and len(o.t) == 0 and len(o.xyz) == 0
    # the cramped pad has no way up: rejected, saying which part failed
    cramped = res.outcome("CRAMPED")
    assert not cramped.accepted and "take-off" in cramped.reason
    # every other flight has a route; at least half of them fly
    assert len(res.accepted) >= len(demand()) // 2


@pytest.mark.parametrize("name", NAMES)
def test_every_accepted_trajectory_is_certified(name: str) -> None:
    res = planned(name)
    xmin, ymin, _, xmax, ymax, zmax = world().bounds
    for o in res.accepted:
        t, p = o.t, o.xyz
        assert len(t) == len(p) >= 2 and np.all(np.diff(t) >= 0)
        # from the start pad on the ground to the goal pad on the ground
        assert np.allclose(p[0], (*o.request.start, 0.0), atol=1e-6)
        assert np.allclose(p[-1], (*o.request.goal, 0.0), atol=1e-6)
        assert (t[0], t[-1]) == pytest.approx((o.departure_s, o.arrival_s), abs=1e-6)
        # never before its requested time, never later than the maximum delay allows
        assert o.request.requested_departure_s - 1e-9 <= o.departure_s
        assert o.ground_delay_s <= MAX_DELAY_S + 1e-6
        assert math.isfinite(o.delay_s) and o.delay_s >= 0
        assert np.all((p[:, 0] >= xmin - 1e-9) & (p[:, 0] <= xmax + 1e-9)
                      & (p[:, 1] >= ymin - 1e-9) & (p[:, 1] <= ymax + 1e-9)
                      & (p[:, 2] >= -1e-9) & (p[:, 2] <= zmax + 1e-9))
        clearance = fcl_clearance(boxes(), p)  # independent of the toolkit's geometry
        assert clearance >= MARGIN - 1e-6, o.request.flight_id
        assert o.min_clearance_m == pytest.approx(clearance, abs=1e-5)


@pytest.mark.parametrize("name", NAMES)
def test_conflicts_are_counted_and_removed_when_promised(name: str) -> None:
    res = planned(name)
    brute = brute_conflicts(trajectories_of(res), H, V)
    assert res.metrics["conflict_pairs"] == len(brute)  # the detector counts what is there
    assert res.unmanaged is not None and res.unmanaged.conflict_pairs > 5  # work to do
    if getattr(registry.get(name).cls, "separates", False):
        assert brute == {}


@pytest.mark.parametrize("name", NAMES)
def test_same_demand_same_outcomes(name: str) -> None:
    first = planned(name)
    again = plan_traffic(world(), demand(), name, (H, V), margin_m=MARGIN,
                         max_delay_s=MAX_DELAY_S, intents=False)
    for a, b in zip(first.flights, again.flights, strict=True):
        assert (a.status, a.reason) == (b.status, b.reason)
        assert np.array_equal(a.t, b.t) and np.array_equal(a.xyz, b.xyz)


@pytest.mark.parametrize("name", NAMES)
def test_options_validated(name: str) -> None:
    cls = registry.get(name).cls
    with pytest.raises(UnknownNameError):
        make_strategy(name, no_such_option=1)
    checked = 0
    for opt in cls.options:
        for value in bad_values(opt):
            with pytest.raises(InputError):
                make_strategy(name, **{opt.name: value})
            checked += 1
    assert checked > 0 or not cls.options
