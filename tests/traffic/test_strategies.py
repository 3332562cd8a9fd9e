"""Strategies behind one interface: the entry-point group, in-process registration of a new
strategy, options; the search kernel's departure intervals against sampling."""

from __future__ import annotations

import importlib.metadata as md
from typing import ClassVar

import numpy as np
import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.traffic import strategies
from utm_toolkit.traffic._sep_kernels import los_interval
from utm_toolkit.traffic._sipp_kernels import bad_tau
from utm_toolkit.traffic.core import plan_traffic

from .brute import brute_conflicts
from .conftest import random_demand, trajectories_of


def test_builtins_come_from_our_entry_point_group() -> None:
    eps = {e.name: e.value for e in md.entry_points(group=strategies.GROUP)}
    assert eps["none"].endswith(":NoneStrategy")
    assert eps["deconflict"].endswith(":DeconflictStrategy")
    assert {"none", "layers", "deconflict"} <= set(strategies.available())
    assert strategies.registry_problems() == ()


class Staggered(strategies.BaseStrategy):
    """A plug-in: every flight on its solo route, departing `gap` s after the previous."""

    name: ClassVar[str] = "staggered"
    options: ClassVar[tuple[strategies.StrategyOption, ...]] = (
        strategies.StrategyOption("gap", float, 30.0, "seconds between departures", min=0.0),)

    def plan(self, ctx, requests):  # type: ignore[no-untyped-def]
        import time

        out = []
        dep = -float("inf")
        for req in strategies.priority_order(requests):
            t0 = time.perf_counter()
            corr, solo = ctx.solo(req)
            dep = max(req.requested_departure_s, dep + self.config["gap"])
            out.append(ctx.accept(req, corr, corr.direct_plan(solo[1], solo[2], dep), solo, t0))
        return out


def test_a_registered_strategy_plugs_in(world) -> None:  # type: ignore[no-untyped-def]
    strategies.register(Staggered)
    try:
        assert strategies.available()["staggered"].distribution == "(in-process)"
        res = plan_traffic(world, random_demand(8, 12, 60.0), "staggered",
                           strategy_options={"gap": "200"}, intents=False)
        deps = sorted(f.departure_s for f in res.accepted)
        assert np.all(np.diff(deps) >= 200 - 1e-9)
        # spread out that much, nobody meets anybody
        assert brute_conflicts(trajectories_of(res), 30.0, 10.0) == {}
        assert res.metrics["strategy_options"] == {"gap": 200.0}
        with pytest.raises(InputError, match="'gap' of strategy 'staggered': -1.0 is below"):
            strategies.make_strategy("staggered", gap=-1)
    finally:
        strategies.unregister("staggered")
    assert "staggered" not in strategies.available()
    with pytest.raises(InputError, match="as a traffic strategy: object has no str .name."):
        strategies.register(object)
    with pytest.raises(InputError, match="has no `plan` method"):
        strategies.register(type("NoPlan", (), {"name": "noplan", "options": ()}))


def test_a_builtin_is_never_overridden_silently() -> None:
    class Impostor(Staggered):
        name: ClassVar[str] = "deconflict"

    with pytest.raises(InputError, match="'deconflict' is already registered .by utm-toolkit"):
        strategies.register(Impostor)
    assert strategies.available()["deconflict"].cls is strategies.DeconflictStrategy
    strategies.register(Impostor, replace=True)
    try:
        assert strategies.available()["deconflict"].cls is Impostor
        assert list(strategies.available())[:3] == ["none", "layers", "deconflict"]
        assert isinstance(strategies.make_strategy("deconflict"), Impostor)
    finally:
        strategies.unregister("deconflict")  # the built-in comes back
    assert strategies.available()["deconflict"].cls is strategies.DeconflictStrategy


def test_search_intervals_contain_every_sampled_conflict() -> None:
    """bad_tau's exact interval (convex projection) against dense sampling of departures,
    each checked with the detector's own closed form."""
    rng = np.random.default_rng(3)
    found = 0
    for trial in range(600):
        kind = trial % 4
        P0 = rng.uniform(-50, 50, 3)
        U = (rng.uniform(-5, 5, 3) if kind != 1 else np.array([0, 0, rng.uniform(-2, 2)]))
        s0 = rng.uniform(0, 10)
        s1 = s0 + (rng.uniform(0.5, 20) if kind != 3 else 0.0)
        if kind == 3:
            U = np.zeros(3)  # a drone at rest: the node's unsafe times
        Q0 = rng.uniform(-50, 50, 3)
        r0 = rng.uniform(-20, 40)
        r1 = r0 + rng.uniform(0, 30)
        W = rng.uniform(-5, 5, 3) if kind != 2 else np.array([0, 0, rng.uniform(-2, 2)])
        Q1 = Q0 + W * (r1 - r0)
        ok, lo, hi = bad_tau(P0, U, s0, s1, Q0, Q1, r0, r1, 30.0, 10.0)
        taus = np.linspace(r0 - s1 - 5, r1 - s0 + 5, 2001)
        step = taus[1] - taus[0]
        bad = [tau for tau in taus
               if los_interval(P0, P0 + U * (s1 - s0), tau + s0, tau + s1, Q0, Q1, r0, r1,
                               30.0, 10.0)[0]]
        if bad:
            found += 1
            assert ok
            assert lo <= min(bad) + 1e-9 and hi >= max(bad) - 1e-9  # never misses one
            assert min(bad) - lo <= 4 * step and hi - max(bad) <= 4 * step  # and is tight
        elif ok:
            assert hi - lo <= 4 * step  # at most a sliver the sampling stepped over
    assert found > 50
