"""The one registry type behind planners, world loaders and traffic strategies: each kind
registers, unregisters, replaces and reloads through it; built-ins come through our own
entry points like any plugin's and are never overridden silently; broken entry points of
an installed distribution are typed problems, never fatal."""

from __future__ import annotations

import importlib.metadata as md
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from utm_toolkit._plugins import OWN
from utm_toolkit._registry import LOCAL, Registry
from utm_toolkit.errors import InputError, UnknownNameError
from utm_toolkit.geometry.loaders import LoaderRegistry
from utm_toolkit.geometry.loaders import registry as loader_registry
from utm_toolkit.geometry.loaders._template import BoxesCsvLoader
from utm_toolkit.planners._template import DirectRoute
from utm_toolkit.planners.registry import PlannerRegistry
from utm_toolkit.planners.registry import registry as planner_registry
from utm_toolkit.traffic import strategies
from utm_toolkit.traffic._template import GroundDelayStrategy


class SdfLookalike(BoxesCsvLoader):
    name = "sdf"


class Astar2dLookalike(DirectRoute):
    name = "astar2d"


class DeconflictLookalike(GroundDelayStrategy):
    name = "deconflict"


@dataclass(frozen=True)
class Kind:
    """One extension point: a fresh registry of it, a plugin and what it must refuse."""

    make: Callable[[], Registry[Any]]
    group: str
    plugin: Callable[[], Any]  # a valid object of the kind, not a built-in
    invalid: Any
    builtin: str  # the name of one built-in
    lookalike: Callable[[], Any]  # a valid object with the built-in's name
    #: the fake distribution's entry points of this group, as in entry_points.txt
    entry_points: str
    #: the causes of the problems its fake entry points make
    causes: frozenset[str]


FAKE = "fake_registry_plugins"
#: The registry a fake plugin module registers into while it is imported (set by its test).
EAGER: Registry[Any] | None = None
KINDS = {
    "planner": Kind(
        PlannerRegistry, "utm_toolkit.planners", lambda: DirectRoute, object(), "astar2d",
        lambda: Astar2dLookalike,
        f"direct = {FAKE}:DirectRoute\nastar2d = {FAKE}:DirectRoute\n"
        f"number = {FAKE}:NUMBER\ngone = no_such_module_for_registry_tests:X\n"
        f"provider = {FAKE}:broken_provider\n",
        frozenset({"duplicate", "invalid", "import", "load"})),
    "world loader": Kind(
        LoaderRegistry, "utm_toolkit.world_loaders", BoxesCsvLoader, object(), "sdf",
        SdfLookalike,
        f"boxes = {FAKE}:BoxesCsvLoader\nshadow = {FAKE}:SdfLookalike\n"
        f"number = {FAKE}:NUMBER\ngone = no_such_module_for_registry_tests:X\n"
        f"exploding = {FAKE}:Exploding\n",
        frozenset({"duplicate", "invalid", "import", "load"})),
    "traffic strategy": Kind(
        strategies.StrategyRegistry, "utm_toolkit.traffic_strategies",
        lambda: GroundDelayStrategy, object(), "deconflict", lambda: DeconflictLookalike,
        f"ground-delay = {FAKE}:GroundDelayStrategy\ndeconflict = {FAKE}:GroundDelayStrategy\n"
        f"number = {FAKE}:NUMBER\ngone = no_such_module_for_registry_tests:X\n",
        frozenset({"duplicate", "invalid", "import"})),
}


def _fake_distribution(site: Path, name: str, entry_points: str, modules: dict[str, str],
                       monkeypatch: pytest.MonkeyPatch) -> None:
    """An installed distribution as importlib.metadata finds it: a dist-info and its
    modules on sys.path (removed again by ``monkeypatch.undo()`` or the test's end)."""
    for mod, text in modules.items():
        (site / f"{mod}.py").write_text(text)
    info = site / f"{name.replace('-', '_')}-2.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 2.0\n")
    (info / "entry_points.txt").write_text(entry_points)
    monkeypatch.syspath_prepend(str(site))


def _install_fake_distribution(site: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Entry points in every group: a good one, a built-in's name, and broken ones."""
    module = (
        "from utm_toolkit.geometry.loaders._template import BoxesCsvLoader\n"
        "from utm_toolkit.planners._template import DirectRoute\n"
        "from utm_toolkit.traffic._template import GroundDelayStrategy\n"
        "from tests.test_registry import SdfLookalike\n"
        "NUMBER = 42\n"
        "def broken_provider():\n    raise RuntimeError('provider bug')\n"
        "class Exploding(BoxesCsvLoader):\n"
        "    name = 'exploding'\n"
        "    def __init__(self):\n        raise RuntimeError('constructor bug')\n")
    _fake_distribution(site, "fake-registry-plugins", "".join(
        f"[{k.group}]\n{k.entry_points}\n" for k in KINDS.values()), {FAKE: module},
        monkeypatch)


@pytest.fixture(params=sorted(KINDS))
def kind(request: pytest.FixtureRequest) -> Kind:
    return KINDS[request.param]


def test_the_process_wide_registries_are_the_one_type() -> None:
    for reg, kind in ((planner_registry, "planner"), (loader_registry, "world loader"),
                      (strategies.registry, "traffic strategy")):
        assert isinstance(reg, Registry) and reg.kind == kind
        assert reg.problems() == ()
        assert all(reg.get(n).builtin for n in reg.names()[:3])


def test_builtins_come_through_our_own_entry_points(kind: Kind) -> None:
    reg = kind.make()
    ours = {ep.name: ep.value for ep in md.entry_points(group=kind.group)
            if ep.dist is not None and ep.dist.name == OWN}
    assert kind.builtin in ours
    e = reg.get(kind.builtin)
    assert e.builtin and e.distribution == OWN and e.version
    assert e.entry_point == f"{kind.builtin} = {ours[kind.builtin]}"
    assert reg.problems() == ()


def test_register_and_unregister(kind: Kind) -> None:
    reg = kind.make()
    before = reg.names()
    obj = kind.plugin()
    assert reg.register(obj) is obj
    name = obj.name
    assert reg.names() == (*before, name)  # after every entry point
    e = reg.get(name)
    assert (e.obj, e.distribution, e.builtin) == (obj, LOCAL, False)
    with pytest.raises(InputError, match=f"{reg.kind} name {name!r} is already registered"):
        reg.register(kind.plugin())
    with pytest.raises(InputError, match=f"cannot register .* as a {reg.kind}"):
        reg.register(kind.invalid)
    reg.unregister(name)
    assert reg.names() == before and name not in reg
    with pytest.raises(UnknownNameError, match=f"unknown {reg.kind} {name!r}"):
        reg.unregister(name)
    with pytest.raises(UnknownNameError):
        reg.get(name)


def test_a_builtin_is_replaced_only_on_purpose(kind: Kind) -> None:
    reg = kind.make()
    order = reg.names()
    original = reg.get(kind.builtin).obj
    with pytest.raises(InputError, match=f"{kind.builtin!r} is already registered .by {OWN}"):
        reg.register(kind.lookalike())
    assert reg.get(kind.builtin).obj is original
    new = kind.lookalike()
    assert reg.replace(new) is new
    assert reg.names() == order  # the replacement keeps the built-in's place
    assert reg.get(kind.builtin).obj is new and reg.get(kind.builtin).distribution == LOCAL
    with pytest.raises(UnknownNameError):
        reg.replace(kind.plugin())  # replace() needs a name to take over
    reg.unregister(kind.builtin)  # the replacement goes, the built-in comes back
    assert reg.get(kind.builtin).obj is original and reg.names() == order
    reg.unregister(kind.builtin)  # and then the built-in itself
    assert kind.builtin not in reg
    reg.reload()  # in-process decisions outlive a reload ...
    assert kind.builtin not in reg
    reg.reset()  # ... and reset() drops them (a loader instance is made again)
    assert reg.names() == order
    assert type(reg.get(kind.builtin).obj) is type(original) and reg.get(kind.builtin).builtin


def test_reload_reads_new_entry_points_and_records_broken_ones(
        kind: Kind, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    reg = kind.make()
    local = kind.plugin()
    before = reg.names()
    _install_fake_distribution(tmp_path, monkeypatch)
    assert reg.names() == before  # read once, on first use
    reg.reload()
    plugin_name = kind.plugin().name
    added = [n for n in reg.names() if n not in before]
    assert added == [plugin_name]
    e = reg.get(plugin_name)
    assert (e.distribution, e.version, e.builtin) == ("fake-registry-plugins", "2.0", False)
    ours = [n for n in reg.names() if reg.get(n).builtin]
    assert reg.names()[:len(ours)] == tuple(ours)  # plugins come after our own entry points
    # a plugin cannot take over a built-in's name; the built-in is kept
    assert reg.get(kind.builtin).builtin
    problems = reg.problems()
    assert {p.cause for p in problems} == kind.causes
    assert all(p.distribution == "fake-registry-plugins" and "\n" not in p.reason
               for p in problems)
    dup = next(p for p in problems if p.cause == "duplicate")
    assert f"{kind.builtin!r} is already registered (by {OWN}); skipped" in dup.reason
    gone = next(p for p in problems if p.cause == "import")
    assert gone.entry_point.startswith("gone = ") and "ModuleNotFoundError" in gone.reason
    assert str(gone).startswith("gone = ") and "(fake-registry-plugins)" in str(gone)
    # an in-process registration cannot take the plugin's name either, and survives reloads
    with pytest.raises(InputError, match="already registered .by fake-registry-plugins"):
        reg.register(local)
    reg.register(kind.lookalike(), "mine")
    monkeypatch.undo()  # the distribution is uninstalled
    reg.reload()
    assert plugin_name not in reg and reg.problems() == ()
    assert reg.names() == (*before, "mine")


def test_a_plugin_registering_while_imported_cannot_take_a_builtin_name(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import sys

    reg = strategies.StrategyRegistry()
    monkeypatch.setattr(sys.modules[__name__], "EAGER", reg)
    mod = "fake_registry_eager"
    _fake_distribution(tmp_path, "fake-eager", f"[{strategies.GROUP}]\neager = {mod}:X\n",
                       {mod: "from tests.test_registry import EAGER, DeconflictLookalike\n"
                             "EAGER.register(DeconflictLookalike)\nX = DeconflictLookalike\n"},
                       monkeypatch)
    # the module registers into the registry that is reading its entry point
    assert reg.get("deconflict").obj is strategies.DeconflictStrategy
    (problem,) = reg.problems()
    assert (problem.entry_point, problem.distribution, problem.cause) == \
        (f"eager = {mod}:X", "fake-eager", "import")
    assert "InputError: traffic strategy name 'deconflict' is already registered (by " \
        "utm-toolkit)" in problem.reason
    assert "eager" not in reg and "deconflict" not in reg._local


def test_reload_forgets_derived_data() -> None:
    """The classes behind planner names may change: what they prepared must not be reused."""
    from utm_toolkit.geometry.world import World
    from utm_toolkit.planners.astar_grid import AStar2D
    from utm_toolkit.planners.base import Problem

    w = World.from_boxes([(40, 0, 0, 60, 70, 50)], bounds=(0, 0, 0, 100, 100, 120),
                         levels=(60.0,))
    p = AStar2D()
    prob = Problem((10, 20, 0), (90, 20, 0), world=w, margin_m=2.0)
    assert p.plan(prob).solved
    lat = p.prepare(prob)
    assert p.prepare(prob) is lat  # cached on the World
    PlannerRegistry().reload()
    assert w.__dict__["_utm_derived"].get("freespace-lattice") in (None, {})
    again = p.prepare(prob)
    assert again is not lat and (again.blocked == lat.blocked).all()


def test_every_registry_refuses_a_name_its_validator_refuses() -> None:
    class Nameless(DirectRoute):
        name = ""

    for reg, obj in ((PlannerRegistry(), Nameless), (LoaderRegistry(), SdfLookalike),
                     (strategies.StrategyRegistry(), BoxesCsvLoader)):
        with pytest.raises(InputError, match=f"as a {reg.kind}"):
            reg.register(obj)
