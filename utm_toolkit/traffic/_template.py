"""A complete traffic strategy to copy: a ground-delay programme (``ground-delay``).

Flights are taken in priority then first-come order. Each flies its solo route (or, with
``any_level``, any route and level its corridor flies directly) and departs at the first
time, from its requested one in steps of ``step_s``, at which its operational intent
meets no intent accepted before it (so the trajectories keep the separation). A flight
that finds no such time within the maximum delay is rejected with the reason; nothing is
forced. Simpler than
``deconflict`` (no hover, no level change, no detour search), and a fair baseline of what
waiting on the ground alone achieves.

Copy this file into your own package, rename the class, change ``name``, ``summary``,
``options`` and ``plan``, and register it (see ``README.md`` beside this file)::

    from utm_toolkit.traffic import strategies
    strategies.register(GroundDelayStrategy)        # in-process

or, from another package's ``pyproject.toml``::

    [project.entry-points."utm_toolkit.traffic_strategies"]
    ground-delay = "my_package.my_strategy:GroundDelayStrategy"

It imports only the toolkit's public modules (absolute imports), so it works unchanged
outside the toolkit.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import ClassVar

from utm_toolkit.traffic.core import FlightOutcome, TrafficContext
from utm_toolkit.traffic.demand import FlightRequest
from utm_toolkit.traffic.pieces import shifted
from utm_toolkit.traffic.reservations import Reservations
from utm_toolkit.traffic.strategies import BaseStrategy, StrategyOption, priority_order


class GroundDelayStrategy(BaseStrategy):
    """Departure slots in priority then first-come order, on the solo route."""

    # `name` is what `utm traffic --strategy` and `plan_traffic(..., strategy=)` take;
    # `summary` is the line `utm traffic --list-strategies` shows.
    name: ClassVar[str] = "ground-delay"
    summary: ClassVar[str] = ("ground delay only: each flight departs at the first slot "
                              "free of the flights accepted before it")
    # Typed options: BaseStrategy validates them at construction (`-o step_s=10` on the
    # command line arrives as the string "10") and keeps them in `self.config`.
    options: ClassVar[tuple[StrategyOption, ...]] = (
        StrategyOption("step_s", float, 5.0, "seconds between the departure times tried",
                       min=0.1, max=3600.0),
        StrategyOption("any_level", bool, False,
                       "at each departure time, try every route and level flown directly "
                       "(fastest first), not only the solo one"),
    )
    # The promise the contract tests check with an independent closest-approach
    # computation: accepted trajectories keep the separation pairwise.
    separates: ClassVar[bool] = True

    def plan(self, ctx: TrafficContext, requests: Sequence[FlightRequest]
             ) -> list[FlightOutcome]:
        step = float(self.config["step_s"])
        # The accepted flights' operational intents, indexed in space and time;
        # `conflicts` is the exact check that a new intent meets none of them (disjoint
        # intents keep the separation H, V of the context).
        reserved = Reservations(ctx.shape)
        out: list[FlightOutcome] = []
        for k, req in enumerate(priority_order(requests)):
            t0 = time.perf_counter()  # accept/reject record the planning time from here
            corr, solo = ctx.solo(req)
            if solo is None:  # no route keeps the margin: say why, in the context's words
                out.append(ctx.reject(req, ctx.no_route_reason(req, corr), None, t0))
                continue
            # (duration s, route, level) choices, fastest first; the solo one is the first
            choices = corr.direct_choices() if self.config["any_level"] else [solo]
            # each choice's intent once: a later departure only shifts its times
            intents = [ctx.pieces(corr.direct_plan(r, L, req.requested_departure_s))
                       for _, r, L in choices]
            found = None
            n_slots = int(ctx.max_delay_s // step) + 1  # never beyond the maximum delay
            for slot in range(n_slots):
                wait = slot * step
                for (_, r, L), pieces in zip(choices, intents, strict=True):
                    if reserved.conflicts(shifted(pieces, wait)) < 0:
                        found = corr.direct_plan(r, L, req.requested_departure_s + wait)
                        break
                if found is not None:
                    break
            if found is None:
                out.append(ctx.reject(req, f"no departure within the maximum delay of "
                                      f"{ctx.max_delay_s:g} s keeps the separation",
                                      solo, t0))
                continue
            # accept() certifies the trajectory (exact clearance to every building, inside
            # the world) and may still reject it; reserve only what was accepted
            pieces = ctx.pieces(found)
            outcome = ctx.accept(req, corr, found, solo, t0, pieces=pieces)
            if outcome.accepted:
                reserved.add(pieces, k)
            out.append(outcome)
        return out
