"""Strategic deconfliction, checked by the independent brute force: no loss of separation on
seeded random demands (pads shared by many flights, head-on pairs), margins kept, starts on
or after the request, ends at the goal; `none` shows exactly the conflicts that exist."""

from __future__ import annotations

import numpy as np
import pytest

from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.demand import Demand, FlightRequest

from .brute import brute_conflicts
from .conftest import PADS, head_on_demand, random_demand, trajectories_of

H, V = 30.0, 10.0
MARGIN = 2.0
DEMANDS = {
    "random0": lambda: random_demand(0, 45, 200.0),
    "random1": lambda: random_demand(1, 45, 120.0),
    "shared_pads": lambda: random_demand(2, 30, 150.0, pads=PADS[:3]),
    "head_on": head_on_demand,
}


@pytest.fixture(scope="module", params=sorted(DEMANDS))
def planned(request, world):  # type: ignore[no-untyped-def]
    demand = DEMANDS[request.param]()
    res = plan_traffic(world, demand, "deconflict", (H, V), margin_m=MARGIN, max_delay_s=900)
    return demand, res


def test_no_loss_of_separation(planned) -> None:  # type: ignore[no-untyped-def]
    demand, res = planned
    assert len(res.accepted) >= 0.9 * len(demand)
    assert brute_conflicts(trajectories_of(res), H, V) == {}
    assert res.metrics["conflict_pairs"] == 0 and res.metrics["los_events"] == 0
    # the demand had conflicts to remove
    assert res.unmanaged is not None and res.unmanaged.conflict_pairs > 5
    assert res.metrics["min_separation_m"] is None or res.metrics["min_separation_m"] >= H - 1e-6


def test_trajectories_keep_the_margin_start_on_time_and_end_at_the_goal(planned, world
                                                                         ) -> None:  # type: ignore[no-untyped-def]
    demand, res = planned
    xmin, ymin, _, xmax, ymax, zmax = world.bounds
    for f in res.accepted:
        t, p = f.t, f.xyz
        r = f.request
        assert t[0] >= r.requested_departure_s - 1e-9
        np.testing.assert_allclose(p[0], [r.start[0], r.start[1], 0.0], atol=1e-9)
        np.testing.assert_allclose(p[-1], [r.goal[0], r.goal[1], 0.0], atol=1e-9)
        assert np.all(np.diff(t) > 0)
        assert np.all((p[:, 0] >= xmin) & (p[:, 0] <= xmax) & (p[:, 1] >= ymin)
                      & (p[:, 1] <= ymax) & (p[:, 2] >= 0) & (p[:, 2] <= zmax))
        seg = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9
        d = world.segments_clearance(p[:-1][seg], p[1:][seg])
        assert float(np.min(d)) >= MARGIN - 1e-7, f.request.flight_id
        assert f.min_clearance_m == pytest.approx(float(np.min(d)), abs=1e-6)
        assert f.delay_s >= 0 and f.departure_s >= r.requested_departure_s
    for f in res.rejected:
        assert f.reason


def test_pads_are_used_by_one_drone_at_a_time(planned) -> None:  # type: ignore[no-untyped-def]
    _, res = planned
    # times each flight is within V of a pad (on its column), per pad
    uses: dict[tuple[float, float], list[tuple[float, float, str]]] = {}
    for f in res.accepted:
        for end, pad in ((0, f.request.start), (-1, f.request.goal)):
            t, p = f.t, f.xyz
            on = (np.hypot(p[:, 0] - pad[0], p[:, 1] - pad[1]) < 1e-9) & (p[:, 2] < V)
            idx = np.flatnonzero(on)
            # rows below V on the column are contiguous at take-off and at landing
            run = idx[idx <= idx[0] + (len(idx) - 1)] if end == 0 else idx
            lo, hi = float(t[run.min()]), float(t[run.max()])
            # the piece leaving (reaching) V is partly below it: extend to where z = V
            if end == 0:
                k = run.max()
                hi = float(np.interp(V, p[k:k + 2, 2], t[k:k + 2]))
            else:
                k = run.min()
                lo = float(np.interp(-V, -p[k - 1:k + 1, 2], t[k - 1:k + 1]))
            uses.setdefault(pad, []).append((lo, hi, f.request.flight_id))
    shared = 0
    for pad, u in uses.items():
        u.sort()
        shared += len(u) > 1
        for (_a0, a1, fa), (b0, _b1, fb) in zip(u, u[1:], strict=False):
            assert b0 > a1, (pad, fa, fb, a1, b0)  # closed intervals never touch
    assert shared >= 1


def test_none_shows_exactly_the_conflicts_that_exist(world) -> None:  # type: ignore[no-untyped-def]
    for demand in (random_demand(0, 45, 200.0), head_on_demand()):
        res = plan_traffic(world, demand, "none", (H, V), margin_m=MARGIN)
        ref = brute_conflicts(trajectories_of(res), H, V)
        assert len(ref) > 5
        assert set(res.conflicts.pairs) == set(ref)
        assert res.metrics["conflict_pairs"] == len(ref)
        assert res.metrics["los_events"] == sum(len(v) for v in ref.values())
        for f in res.accepted:  # on time, no waits
            assert f.departure_s == f.request.requested_departure_s and f.hover_s == 0
        # the unmanaged baseline of any strategy is this very traffic
        dec = plan_traffic(world, demand, "deconflict", (H, V), margin_m=MARGIN,
                           intents=False)
        assert dec.unmanaged is not None and set(dec.unmanaged.pairs) == set(ref)
        assert dec.metrics["conflict_pairs_removed"] == len(ref)


def test_higher_priority_keeps_its_slot(world) -> None:  # type: ignore[no-untyped-def]
    a, b = (-100.0, -100.0), (100.0, -100.0)
    flights = (FlightRequest("low", a, b, 0.0, 0, 1), FlightRequest("high", b, a, 0.0, 5, 2))
    res = plan_traffic(world, Demand(flights), "deconflict", (H, V), margin_m=MARGIN)
    assert res.outcome("high").delay_s == 0.0
    assert res.outcome("high").departure_s == 0.0
    assert res.outcome("low").delay_s > 0
    assert brute_conflicts(trajectories_of(res), H, V) == {}


def test_rejected_not_forced_when_the_delay_bound_is_too_small(world) -> None:  # type: ignore[no-untyped-def]
    # ten departures from one pad at once: with no delay allowed only one fits the pad
    flights = tuple(FlightRequest(f"q{i}", (0.0, 0.0), PADS[1 + i % 3], 0.0, 0, i + 1)
                    for i in range(10))
    res = plan_traffic(world, Demand(flights), "deconflict", (H, V), margin_m=MARGIN,
                       max_delay_s=0.0)
    assert 1 <= len(res.accepted) < 10
    assert all("maximum delay of 0 s" in f.reason for f in res.rejected)
    assert brute_conflicts(trajectories_of(res), H, V) == {}
    assert res.metrics["flights_rejected"] == 10 - len(res.accepted)
    # with time to wait they all go, one after the other
    res = plan_traffic(world, Demand(flights), "deconflict", (H, V), margin_m=MARGIN,
                       max_delay_s=900.0)
    assert len(res.accepted) == 10
    assert brute_conflicts(trajectories_of(res), H, V) == {}
    assert sorted(f.departure_s for f in res.accepted)[-1] > 20.0


@pytest.mark.parametrize("off", ["hover", "level_change", "level_choice", "detour"])
def test_every_action_subset_stays_conflict_free(world, off) -> None:  # type: ignore[no-untyped-def]
    res = plan_traffic(world, random_demand(3, 30, 120.0), "deconflict", (H, V),
                       margin_m=MARGIN, strategy_options={off: False}, intents=False)
    assert brute_conflicts(trajectories_of(res), H, V) == {}
    if off == "hover":
        assert all(f.hover_s == 0 for f in res.accepted)
    if off == "level_choice":
        assert res.metrics["flights_accepted"] > 0


def test_layers_flies_by_heading(world) -> None:  # type: ignore[no-untyped-def]
    from utm_toolkit.traffic.corridor import heading_level

    res = plan_traffic(world, random_demand(4, 30, 200.0), "layers", (H, V),
                       margin_m=MARGIN, intents=False)
    lv = res.levels
    hits = 0
    for f in res.accepted:
        want = lv[heading_level(f.request.start, f.request.goal, len(lv))]
        assert len(f.levels_m) == 1
        hits += f.levels_m[0] == want
        assert f.departure_s == f.request.requested_departure_s
    assert hits == len(res.accepted)  # every level is reachable in this town
    assert set(res.conflicts.pairs) == set(brute_conflicts(trajectories_of(res), H, V))
