"""Traffic strategies behind one interface, and their registry.

A strategy is a class with a ``name``, a tuple of :class:`StrategyOption` and
``plan(context, requests) -> list[FlightOutcome]``, constructed with its options as keyword
arguments. Strategies register through the entry-point group
``utm_toolkit.traffic_strategies`` (ours are declared in this project's pyproject, a plugin
declares its own) or in-process with :func:`register` (``replace=True`` to take over a taken
name, :func:`unregister` to remove one); :data:`registry` is an instance of the toolkit's
one registry type. ``README.md`` beside this file says how to write one; ``_template.py``
is a complete example to copy.

Built in:

- ``none``: every flight alone on its solo route (the fastest route and level), departing at
  its requested time; the baseline that shows the conflicts of unmanaged traffic.
- ``layers``: the cruise level chosen by heading (the semicircular rule, one sector of
  360 / levels degrees per level), departing on time; no other coordination.
- ``deconflict``: strategic deconfliction before take-off (ASTM F3548's: a new operational
  intent must not intersect an accepted one), flights taken in priority then first-come
  order; each is fitted against the intents of the flights accepted before it
  (:class:`.reservations.Reservations`) by :func:`.sipp.plan_sipp` (ground delay, level
  choice, detour, en-route hover, level changes) and accepted only if its intent passes the
  exact check; a flight that fits nowhere within the maximum delay is rejected, never
  forced.
- ``corridors`` (:mod:`utm_toolkit.traffic.network`): flights on an air-route network, each
  at the earliest departure whose intent is disjoint from the accepted ones and whose edges
  stay within their capacity.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from .._registry import Entry, Registry, RegistryProblem, class_problem
from ..options import Option, configure

if TYPE_CHECKING:  # pragma: no cover
    from .core import FlightOutcome, TrafficContext
    from .demand import FlightRequest

GROUP = "utm_toolkit.traffic_strategies"
#: The strategies our own pyproject declares, in the order they are listed.
BUILTINS = ("none", "layers", "deconflict", "corridors")


#: Strategy options are the toolkit's typed options (validated the same way as planners').
StrategyOption = Option


@runtime_checkable
class Strategy(Protocol):
    """What the registry accepts."""

    name: ClassVar[str]
    options: ClassVar[tuple[StrategyOption, ...]]

    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]:
        """Decide every request: one outcome per flight (accepted with its plan, or rejected with
        a reason)."""


class BaseStrategy:
    """Validates keyword options against ``options``; ``self.config`` holds them all."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    options: ClassVar[tuple[StrategyOption, ...]] = ()
    #: Whether the accepted trajectories keep the separation pairwise (the contract tests
    #: check it with an independent closest-approach computation).
    separates: ClassVar[bool] = False

    def __init__(self, **opts: Any) -> None:
        self.config = configure(self.options, opts, f"strategy {self.name!r}")

    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]:  # pragma: no cover - abstract
        """Decide every request against ``ctx``: one outcome per flight (see :class:`Strategy`)."""
        raise NotImplementedError


def priority_order(requests: Sequence[FlightRequest]) -> list[FlightRequest]:
    """Higher priority first, then earlier requested departure, then flight id."""
    return sorted(requests, key=lambda f: (-f.priority, f.requested_departure_s, f.flight_id))


class _OnTime(BaseStrategy):
    """Every flight departs when it asked, on a level :meth:`level` picks among those its
    corridor can fly directly (or the solo route's own, without ``picks``); no other
    coordination."""

    picks: ClassVar[bool] = True

    def level(self, ctx: TrafficContext, req: FlightRequest,
              choices: list[tuple[float, Any, int]]) -> tuple[float, Any, int]:
        raise NotImplementedError  # pragma: no cover - abstract

    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]:
        out = []
        for req in requests:
            t0 = time.perf_counter()
            corr, solo = ctx.solo(req)
            if solo is None:
                out.append(ctx.reject(req, ctx.no_route_reason(req, corr), None, t0))
                continue
            _, r, L = self.level(ctx, req, corr.direct_choices()) if self.picks else solo
            out.append(ctx.accept(req, corr, corr.direct_plan(r, L, req.requested_departure_s),
                                  solo, t0))
        return out


class NoneStrategy(_OnTime):
    """The baseline ``none``: every flight alone on its solo route (fastest route and level),
    departing on time."""

    name: ClassVar[str] = "none"
    summary: ClassVar[str] = "every flight alone on its solo route, on time (baseline)"
    picks: ClassVar[bool] = False  # the solo route's own level


class LayersStrategy(_OnTime):
    """``layers``: each flight on time, at the cruise level of its heading's sector."""

    name: ClassVar[str] = "layers"
    summary: ClassVar[str] = "cruise level by heading sector, on time, no other coordination"

    def level(self, ctx: TrafficContext, req: FlightRequest,
              choices: list[tuple[float, Any, int]]) -> tuple[float, Any, int]:
        """The choice ``(duration s, route, level)`` at the heading's level, else the nearest
        level a route can fly (the higher on a tie, then the faster)."""
        from .corridor import heading_level

        want = heading_level(req.start, req.goal, ctx.lattice.n_levels)
        # the heading's level if a route can fly it, else the nearest level that can
        return min(choices, key=lambda c: (abs(c[2] - want), -c[2], c[0]))


class DeconflictStrategy(BaseStrategy):
    """``deconflict``: strategic deconfliction, each flight in priority then first-come order
    fitted against the intents accepted before it (delay, level, detour, hover)."""

    name: ClassVar[str] = "deconflict"
    summary: ClassVar[str] = ("strategic deconfliction: SIPP against the accepted intents in "
                              "priority then first-come order (delay, level, detour, hover)")
    separates: ClassVar[bool] = True
    options: ClassVar[tuple[StrategyOption, ...]] = (
        StrategyOption("ground_delay", bool, True, "allow waiting on the ground before take-off"),
        StrategyOption("hover", bool, True, "allow waiting in the air at a leg end"),
        StrategyOption("level_choice", bool, True, "allow any cruise level, not only the solo one"),
        StrategyOption("level_change", bool, True, "allow changing level at a leg end"),
        StrategyOption("detour", bool, True, "allow the corridor's other routes"),
        StrategyOption("max_expansions", int, 20000, "search states per flight before giving up",
                       min=1),
    )

    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]:
        """Fit each request in priority order: its solo trajectory on time if its intent is free,
        else the earliest-arriving plan :func:`.sipp.plan_sipp` finds; rejected when none fits
        within the maximum delay."""
        from .reservations import Reservations
        from .sipp import Actions

        cfg = self.config
        actions = Actions(cfg["ground_delay"], cfg["hover"], cfg["level_choice"],
                          cfg["level_change"], cfg["detour"])
        # the accepted intents: a new one must not meet them (F3548 strategic
        # deconfliction); flights of higher priority were planned first
        res = Reservations(ctx.shape)
        out = []
        for k, req in enumerate(priority_order(requests)):
            t0 = time.perf_counter()
            corr, solo = ctx.solo(req)
            if solo is None:
                out.append(ctx.reject(req, ctx.no_route_reason(req, corr), None, t0))
                continue
            found = self._fit(ctx, res, corr, req, solo, actions)
            if isinstance(found, str):
                out.append(ctx.reject(req, found, solo, t0))
                continue
            plan, how, pieces = found
            outcome = ctx.accept(req, corr, plan, solo, t0, how=how, pieces=pieces)
            if outcome.accepted:
                res.add(pieces, k)
            out.append(outcome)
        return out

    def _fit(self, ctx: TrafficContext, res: Any, corr: Any, req: FlightRequest,
             solo: tuple[float, Any, int], actions: Any
             ) -> tuple[Any, str, np.ndarray] | str:
        """The earliest plan whose intent meets no reserved one, how it was found
        (``direct``: the solo trajectory on time) and its pieces; or why there is none."""
        from .sipp import plan_sipp

        cfg = self.config
        dur, r, L = solo
        req_t = req.requested_departure_s
        plan = corr.direct_plan(r, L, req_t)
        pieces = ctx.pieces(plan)
        if res.conflicts(pieces) < 0:
            return plan, "direct", pieces
        found, stats = plan_sipp(corr, res, req_t, req_t + ctx.max_delay_s,
                                 req_t + dur + ctx.max_delay_s, (r, L), actions,
                                 cfg["max_expansions"])
        if found is None:
            return (f"search limit of {cfg['max_expansions']} states reached"
                    if stats.limit_hit else
                    f"no conflict-free trajectory within the maximum delay of "
                    f"{ctx.max_delay_s:g} s")
        plan = found
        if plan.hover_s > 1e-6 and actions.ground_delay:
            # the same moves without hovering, departing later: same arrival, less time in
            # the air, if its intent is also free
            alt = _no_hover(plan)
            if alt.departure_s <= req_t + ctx.max_delay_s:
                alt_pieces = ctx.pieces(alt)
                if res.conflicts(alt_pieces) < 0:
                    return alt, "search", alt_pieces
        pieces = ctx.pieces(plan)
        if res.conflicts(pieces) >= 0:
            return "the searched trajectory's intent failed the exact intersection check"
        return plan, "search", pieces


def _no_hover(plan: Any) -> Any:
    from .profile import TimedPlan

    starts = [plan.starts[0] + plan.hover_s]
    for leg in plan.legs[:-1]:
        starts.append(starts[-1] + leg.duration)
    return TimedPlan(plan.legs, tuple(starts))


# ----------------------------------------------------------------------------- registry
class StrategyEntry(Entry):
    """A registered strategy class and the distribution that provided it."""

    @property
    def cls(self) -> type[Strategy]:
        """The strategy class."""
        return self.obj  # type: ignore[no-any-return]


def strategy_class_problem(obj: Any) -> str | None:
    """Why ``obj`` is not a strategy class (None when it is one)."""
    return class_problem(obj, {"options": tuple}, ("plan",))


class StrategyRegistry(Registry[StrategyEntry]):
    """Traffic strategies by name: an instance of the toolkit's one registry type.

    Parameters
    ----------
    group
        The entry-point group (another one gives a registry without the built-ins).
    """

    def __init__(self, group: str = GROUP) -> None:
        super().__init__("traffic strategy", group, StrategyEntry, check=strategy_class_problem,
                         builtins=BUILTINS if group == GROUP else ())


#: The process-wide registry ``plan_traffic``, ``utm traffic`` and studies use.
registry = StrategyRegistry()


def register(cls: Any, name: str | None = None, *, replace: bool = False) -> Any:
    """Register a strategy class in this process (also usable as a class decorator).

    Raises
    ------
    InputError
        When ``cls`` lacks ``name``/``options``/``plan``, or its name is taken (a built-in's
        too) and ``replace`` is false.
    """
    return registry.register(cls, name, replace=replace)


def unregister(name: str) -> None:
    """Remove the strategy registered under ``name`` (see :meth:`Registry.unregister`)."""
    registry.unregister(name)


def available() -> dict[str, StrategyEntry]:
    """Strategies by name: entry points (ours first), then in-process registrations."""
    return registry.entries()


def registry_problems() -> tuple[RegistryProblem, ...]:
    """Entry points that could not be used, and why."""
    return registry.problems()


def make_strategy(name: str, **options: Any) -> Strategy:
    """Instantiate the strategy ``name`` with validated options."""
    return registry.make(name, **options)
