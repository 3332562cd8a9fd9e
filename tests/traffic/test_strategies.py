"""Strategies behind one interface: the entry-point group, in-process registration of a new
strategy, options."""

from __future__ import annotations

import importlib.metadata as md
from typing import ClassVar

import numpy as np
import pytest

from utm_toolkit.errors import InputError
from utm_toolkit.traffic import strategies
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
