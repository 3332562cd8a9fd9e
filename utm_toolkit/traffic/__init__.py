"""utm_toolkit.traffic: many drones, operational intents and strategic deconfliction.

Pipeline
--------
1. **Demand** (:mod:`.demand`): vertiports on free ground (or a file), seeded departures
   over a window (uniform or Poisson), origin-destination by vertiport weight, priority
   classes; or a demand CSV.
2. **Corridors** (:mod:`.corridor`, :mod:`.routes`, :mod:`.lattice`): for each
   origin-destination pair, solo routes found by a weighted 2D jump-point search plus
   string pulling on a few flight levels of the grid planners' restricted lattice. A low
   level's route follows the streets and is usually valid on every level above; a high
   level's route is direct but only valid high.
   Every leg's validity on every level, the pads' columns and the level changes at each leg
   end come from the lattice.
3. **4D trajectories** (:mod:`.profile`): the follower's legs (split at corners of 10 deg or
   more, each flown rest to rest with a trapezoidal profile from the vehicle preset's
   cruise, climb, descent and acceleration limits), taken from
   :class:`~utm_toolkit.sim.reference.RouteReference` itself, so a flight without waits has
   exactly the timing ``utm simulate`` would fly. Rows sit on the profile; acceleration
   phases are split so chords stay within ``linearisation_m`` (0.25 m) of it.
4. **Strategies** (:mod:`.strategies`, entry-point group ``utm_toolkit.traffic_strategies``):
   ``none`` (solo route on time), ``layers`` (level by heading), ``deconflict`` (new
   operational intents fitted around the accepted ones, :mod:`.reservations`).
5. **Intents and detection** (:mod:`.pieces`, :mod:`.intents`, :mod:`.separation`): each
   accepted flight's operational intent as pieces (track segment, altitude range, time
   span) and F3548 ``Volume4D``; their 4D intersection; exact loss of separation on the
   piecewise-linear trajectories with a space-time hash index.
6. **Flying** (:mod:`.fly`): all accepted flights closed loop in one vectorised (numba)
   integration of the quadrotor model and cascaded PID of ``dynamics/quad.py`` and
   ``control/pid.py``, over all airborne drones at each control step.

The ``deconflict`` algorithm
----------------------------
Flights are taken in priority order (higher first), then by requested departure, then id.
For each flight:

a. *Fast path*: its solo trajectory departing on time is checked exactly against the
   reservations (the trajectories already accepted); if it is free it is accepted.
b. Otherwise a SIPP search (:mod:`.sipp`) runs on the corridor graph: nodes are (route, leg
   end, level) where the drone is at rest, edges the follower's moves (take-off to any level,
   a horizontal leg, a level change at a leg end, landing). Each node's safe intervals and
   each move's conflicting departure times are computed *exactly* against the reserved
   pieces near it (the departures at which a linear piece comes within (H, V) of another are
   the projection of a convex set: one interval, in closed form), so waiting (on the ground
   before take-off, or hovering at a leg end) is placed precisely. A* on earliest arrival
   (admissible heuristic: remaining no-wait time) returns the earliest-arriving plan within
   the maximum delay, using ground delay, level choice, the corridor's other routes
   (detour), level changes and hover. A plan that hovers is then tried with the same moves
   and the wait moved to the ground (same arrival, less time airborne).
c. The plan's 4D trajectory is checked again with the exact separation test (an
   implementation independent of the search's interval geometry) and its legs' clearance
   is certified with ``World.segments_clearance``; only then is it accepted and reserved.
   A flight with no plan inside the maximum delay is rejected with its reason, never
   forced.

Guarantees
----------
- No two accepted trajectories lose separation: each one passed the exact pairwise check
  against every trajectory accepted before it, and the final report re-checks all pairs
  (``conflict_pairs`` is 0 by construction for ``deconflict``). Distances within 1 um of H
  or V count as separated; drones exactly H or V apart do not lose separation, so flights
  on levels exactly V apart never conflict.
- Pads are sequenced: two drones within V of one pad at once would lose separation, so no
  two accepted flights use a pad at the same time; a landing at the instant of another's
  take-off is a loss of separation (airborne over closed intervals) and is avoided.
- Every accepted trajectory keeps the building margin by exact clearance, stays inside the
  world's bounds (the ceiling included), departs no earlier than requested and ends on the
  ground at its goal.
- Complete within its corridor (SIPP is complete and optimal in arrival time for the
  graph it is given) but not globally: flights are placed one at a time in order, so an
  earlier flight's reservation may force a later one to be delayed or rejected.
"""

from __future__ import annotations

from .._lazy import lazy_exports

_EXPORTS = {
    "plan_traffic": "core",
    "TrafficResult": "core",
    "FlightOutcome": "core",
    "TrafficContext": "core",
    "read_trajectories_csv": "core",
    "Demand": "demand",
    "FlightRequest": "demand",
    "Vertiport": "demand",
    "generate_demand": "demand",
    "place_vertiports": "demand",
    "read_demand": "demand",
    "read_vertiports": "demand",
    "Trajectories": "separation",
    "ConflictReport": "separation",
    "detect_conflicts": "separation",
    "Strategy": "strategies",
    "BaseStrategy": "strategies",
    "StrategyOption": "strategies",
    "register": "strategies",
    "available_strategies": "strategies:available",
    "make_strategy": "strategies",
    "build_lattice": "lattice",
    "Speeds": "profile",
    "TimedPlan": "profile",
    "fly_traffic": "fly",
    "TrafficFlight": "fly",
    "build_intents": "intents",
    "IntentSet": "intents",
    "traffic_scene": "view",
    "save_traffic_figure": "view",
}


__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS, globals())

__all__ = sorted(_EXPORTS)
