"""Traffic strategies behind one interface, and their registry.

A strategy is a class with a ``name``, a tuple of :class:`StrategyOption` and
``plan(context, requests) -> list[FlightOutcome]``, constructed with its options as keyword
arguments. Strategies register through the entry-point group
``utm_toolkit.traffic_strategies`` (ours are declared in this project's pyproject, a plugin
declares its own) or in-process with :func:`register`.

Built in:

- ``none``: every flight alone on its solo route (the fastest route and level), departing at
  its requested time; the baseline that shows the conflicts of unmanaged traffic.
- ``layers``: the cruise level chosen by heading (the semicircular rule, one sector of
  360 / levels degrees per level), departing on time; no other coordination.
- ``deconflict``: strategic deconfliction before take-off, flights taken in priority then
  first-come order; each is fitted against the reservations of the flights accepted before
  it by :func:`.sipp.plan_sipp` (ground delay, level choice, detour, en-route hover, level
  changes) and accepted only if the exact separation check of its trajectory passes; a
  flight that fits nowhere within the maximum delay is rejected, never forced.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from ..errors import InputError, unknown_name
from ..options import Option, configure

if TYPE_CHECKING:  # pragma: no cover
    from .core import FlightOutcome, TrafficContext
    from .demand import FlightRequest

GROUP = "utm_toolkit.traffic_strategies"


#: Strategy options are the toolkit's typed options (validated the same way as planners').
StrategyOption = Option


@runtime_checkable
class Strategy(Protocol):
    """What the registry accepts."""

    name: ClassVar[str]
    options: ClassVar[tuple[StrategyOption, ...]]

    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]: ...


class BaseStrategy:
    """Validates keyword options against ``options``; ``self.config`` holds them all."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    options: ClassVar[tuple[StrategyOption, ...]] = ()

    def __init__(self, **opts: Any) -> None:
        self.config = configure(self.options, opts, f"strategy {self.name!r}")

    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]:  # pragma: no cover - abstract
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
    name: ClassVar[str] = "none"
    summary: ClassVar[str] = "every flight alone on its solo route, on time (baseline)"
    picks: ClassVar[bool] = False  # the solo route's own level


class LayersStrategy(_OnTime):
    name: ClassVar[str] = "layers"
    summary: ClassVar[str] = "cruise level by heading sector, on time, no other coordination"

    def level(self, ctx: TrafficContext, req: FlightRequest,
              choices: list[tuple[float, Any, int]]) -> tuple[float, Any, int]:
        from .corridor import heading_level

        want = heading_level(req.start, req.goal, ctx.lattice.n_levels)
        # the heading's level if a route can fly it, else the nearest level that can
        return min(choices, key=lambda c: (abs(c[2] - want), -c[2], c[0]))


class DeconflictStrategy(BaseStrategy):
    name: ClassVar[str] = "deconflict"
    summary: ClassVar[str] = ("strategic deconfliction: SIPP against reservations in "
                              "priority then first-come order (delay, level, detour, hover)")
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
        from .reservations import Reservations
        from .sipp import Actions, plan_sipp

        cfg = self.config
        actions = Actions(cfg["ground_delay"], cfg["hover"], cfg["level_choice"],
                          cfg["level_change"], cfg["detour"])
        res = Reservations(ctx.h_m, ctx.v_m)
        out = []
        for k, req in enumerate(priority_order(requests)):
            t0 = time.perf_counter()
            corr, solo = ctx.solo(req)
            if solo is None:
                out.append(ctx.reject(req, ctx.no_route_reason(req, corr), None, t0))
                continue
            dur, r, L = solo
            req_t = req.requested_departure_s
            plan = corr.direct_plan(r, L, req_t)
            t, p = plan.rows(ctx.linearisation_m)
            how = "direct"
            if res.conflicts(t, p) >= 0:
                plan_or_none, stats = plan_sipp(
                    corr, res, req_t, req_t + ctx.max_delay_s, req_t + dur + ctx.max_delay_s,
                    (r, L), actions, cfg["max_expansions"])
                if plan_or_none is None:
                    why = (f"search limit of {cfg['max_expansions']} states reached"
                           if stats.limit_hit else
                           f"no conflict-free trajectory within the maximum delay of "
                           f"{ctx.max_delay_s:g} s")
                    out.append(ctx.reject(req, why, solo, t0))
                    continue
                plan = plan_or_none
                how = "search"
                if plan.hover_s > 1e-6 and actions.ground_delay:
                    # the same moves without hovering, departing later: same arrival, less
                    # time in the air, if it is also free
                    alt = _no_hover(plan)
                    if alt.departure_s <= req_t + ctx.max_delay_s:
                        ta, pa = alt.rows(ctx.linearisation_m)
                        if res.conflicts(ta, pa) < 0:
                            plan = alt
                t, p = plan.rows(ctx.linearisation_m)
                if res.conflicts(t, p) >= 0:
                    out.append(ctx.reject(req, "the searched trajectory failed the exact "
                                          "separation check", solo, t0))
                    continue
            outcome = ctx.accept(req, corr, plan, solo, t0, how=how)
            if outcome.status == "accepted":
                res.add(outcome.t, outcome.xyz, k)
            out.append(outcome)
        return out


def _no_hover(plan: Any) -> Any:
    from .profile import TimedPlan

    starts = [plan.starts[0] + plan.hover_s]
    for leg in plan.legs[:-1]:
        starts.append(starts[-1] + leg.duration)
    return TimedPlan(plan.legs, tuple(starts))


# ----------------------------------------------------------------------------- registry
_BUILTIN: tuple[type[BaseStrategy], ...] = (NoneStrategy, LayersStrategy, DeconflictStrategy)
_REGISTERED: dict[str, Any] = {}


@dataclass(frozen=True)
class StrategyEntry:
    """A registered strategy and who provided it."""

    name: str
    cls: Any
    provider: str


def _is_strategy(obj: Any) -> bool:
    name = getattr(obj, "name", None)
    return (isinstance(obj, type) and isinstance(name, str) and bool(name)
            and isinstance(getattr(obj, "options", None), tuple)
            and callable(getattr(obj, "plan", None)))


@lru_cache(maxsize=1)
def _from_entry_points() -> tuple[dict[str, StrategyEntry], tuple[str, ...]]:
    from .._plugins import entry_points

    found: dict[str, StrategyEntry] = {}
    problems: list[str] = []
    for ep in entry_points(GROUP):
        where = f"{ep.label} ({ep.distribution})"
        if ep.error is not None:
            problems.append(f"{where}: {ep.error}")
        elif not _is_strategy(ep.obj):
            problems.append(f"{where}: not a strategy class (needs str `name`, tuple "
                            "`options`, `plan`)")
        elif ep.name in found:
            problems.append(f"{where}: duplicate name; skipped")
        else:
            found[ep.name] = StrategyEntry(ep.name, ep.obj, ep.distribution)
    return found, tuple(problems)


def register(cls: Any, name: str | None = None) -> Any:
    """Register a strategy class in this process (also usable as a class decorator).

    Raises
    ------
    InputError
        When ``cls`` lacks ``name``/``options``/``plan``.
    """
    if not _is_strategy(cls):
        raise InputError(f"{cls!r} is not a strategy class (needs str `name`, tuple "
                         "`options`, `plan`)")
    _REGISTERED[name or cls.name] = cls
    return cls


def available() -> dict[str, StrategyEntry]:
    """Strategies by name: built-ins, entry points, then in-process registrations."""
    out = {c.name: StrategyEntry(c.name, c, "utm-toolkit") for c in _BUILTIN}
    for k, e in _from_entry_points()[0].items():
        out.setdefault(k, e)
    for k, c in _REGISTERED.items():
        out[k] = StrategyEntry(k, c, "register()")
    return out


def registry_problems() -> tuple[str, ...]:
    """Entry points that could not be used, and why."""
    return _from_entry_points()[1]


def make_strategy(name: str, **options: Any) -> Strategy:
    """Instantiate the strategy ``name`` with validated options."""
    entries = available()
    if name not in entries:
        raise unknown_name("traffic strategy", name, list(entries))
    return entries[name].cls(**options)  # type: ignore[no-any-return]
