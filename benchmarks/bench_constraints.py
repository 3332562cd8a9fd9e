"""Traffic during a changing day (issue 22): constraints published while 1000 drones fly.

Scenario: ``bench_traffic``'s (``city:1:2000``, 80 vertiports, 1000 flights over 900 s,
H 30 m, V 10 m, margin 2 m, maximum delay 600 s, ``deconflict``) and 5 prohibited volumes
(circles and squares of 120 m, ground to 1000 m) over the busiest places of the demand
(:func:`utm_toolkit.traffic.dynamic.busy_constraints`), published at evenly spread times of
the window, each active from 60 s after its publication for 600 s; notification latency 5 s.

Targets: 0 intrusions into active volumes by the exact 4D check of the final plans (and of
the flown trajectories in full mode), 0 losses of separation, every flight whose unhandled
plan would intrude handled with an event, each publication handled in < 5 s of planning time
(``replanning_s`` per publication, measured in this process).
"""

from __future__ import annotations

import time

CITY = "city:1:2000"
SEP = (30.0, 10.0)
LATENCY_S = 5.0


def _load() -> float:
    import os

    return os.getloadavg()[0]


def run(quick: bool = False) -> str:
    from utm_toolkit import load_world
    from utm_toolkit.geometry.constraints import parse_constraints
    from utm_toolkit.traffic.core import plan_traffic
    from utm_toolkit.traffic.demand import generate_demand, place_vertiports
    from utm_toolkit.traffic.dynamic import busy_constraints, constraint_intrusions
    from utm_toolkit.traffic.lattice import build_lattice

    n = 200 if quick else 1000
    world = load_world(CITY)
    lat = build_lattice(world, 2.0)
    demand = generate_demand(place_vertiports(lat, 80, seed=0), n, 900.0, seed=0)
    cs = parse_constraints(busy_constraints(demand, 5), "busy.json").place(world)
    t0 = time.perf_counter()
    plain = plan_traffic(world, demand, "deconflict", SEP, margin_m=2.0, max_delay_s=600.0)
    plain_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    day = plan_traffic(world, demand, "deconflict", SEP, margin_m=2.0, max_delay_s=600.0,
                       constraints=cs, notify_latency_s=LATENCY_S)
    day_s = time.perf_counter() - t0
    m = day.metrics
    rows = {f.request.flight_id: (f.t, f.xyz) for f in plain.accepted}
    would = {fid for fid, _ in constraint_intrusions(cs, LATENCY_S, rows)}
    handled = {e.flight_id for e in day.events if e.constraint_id is not None}

    def flag(ok: bool) -> str:
        return "met" if ok else "NOT met"

    lines = [f"{CITY}: {len(demand)} flights over 900 s from 80 vertiports, 5 prohibited "
             f"volumes; plain deconflict {plain_s:.1f} s, with constraints {day_s:.1f} s",
             f"{'published+latency s':>20} {'affected':>8} {'replan':>6} {'reroute':>7} "
             f"{'held':>4} {'divert':>6} {'landed':>6} {'reject':>6} {'unres':>5} "
             f"{'+delay s':>9} {'+dist m':>8} {'wall s':>6} {'CPU s':>6}"]
    for p in m["publications"]:
        lines.append(f"{p['t_s']:>20.1f} {p['flights_affected']:>8} {p['replanned']:>6} "
                     f"{p['rerouted']:>7} {p['held']:>4} {p['diverted']:>6} {p['landed']:>6} "
                     f"{p['rejected']:>6} {p['unresolved']:>5} {p['added_delay_s']:>9.0f} "
                     f"{p['added_distance_m']:>8.0f} {p['replanning_s']:>6.2f} "
                     f"{p['replanning_cpu_s']:>6.2f}")
    worst = m["replanning_time_max_s"]
    lines += [
        "",
        f"accepted {m['flights_accepted']}/{m['flights_requested']} (plain "
        f"{plain.metrics['flights_accepted']}); affected {m['flights_affected']}, replanned "
        f"{m['flights_replanned']}, re-routed {m['flights_rerouted']}, held "
        f"{m['flights_held']}, diverted {m['flights_diverted']}, landed {m['flights_landed']}, "
        f"rejected {m['flights_rejected_by_constraint']}, unresolved {m['flights_unresolved']}",
        f"intrusions into active volumes (exact 4D, final plans): {m['constraint_intrusions']} "
        f"(without handling: {len(would)} flights would intrude)  target 0: "
        f"{flag(m['constraint_intrusions'] == 0)}",
        f"losses of separation: {m['conflict_pairs']} pairs, {m['los_events']} events; "
        f"intersecting intents {m['intent_conflict_pairs']}  target 0: "
        f"{flag(m['los_events'] == 0)}",
        f"every would-be intruder handled with an event: {len(would - handled)} missing  "
        f"{flag(not (would - handled))}",
        f"handling per publication: max {worst:.2f} s wall, "
        f"{m['replanning_cpu_max_s']:.2f} s CPU (load average {_load():.1f}), total "
        f"{m['replanning_time_total_s']:.2f} s  target < 5 s: wall {flag(worst < 5.0)}, "
        f"CPU {flag(m['replanning_cpu_max_s'] < 5.0)}",
    ]
    if not quick:
        from utm_toolkit.traffic.fly import fly_traffic

        t0 = time.perf_counter()
        flight = fly_traffic(day, "ardrone2")
        flown = constraint_intrusions(cs, LATENCY_S, dict(flight.tracks))
        fm = flight.metrics()
        lines.append(f"flown ({time.perf_counter() - t0:.0f} s, planned without a tracking "
                     f"envelope: flown LoS events {fm['flown_los_events']}): intrusions "
                     f"{len(flown)}  target 0: {flag(not flown)}")
    return "\n".join(lines)
