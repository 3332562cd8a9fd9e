"""A city's day of traffic (issue 23, item 6): 10,000 flights in 2 h on the 5 km city.

Scenario: ``city:7:5000`` (35,574 buildings, 2 m lattice, 7 levels 55-115 m), 300 vertiports
placed on free ground (seed 0), flights departing uniformly over the window (seed 0),
separation H = 30 m, V = 10 m, margin 2 m, maximum delay 600 s, ardrone2 timing, strategy
``deconflict`` with its intents, the unmanaged baseline on (it is part of what a user runs).

Each case runs in its own process, so the peak resident memory printed is that case's alone
(the world, its lattice, the plan, the intents, the detection; then with the flight).
Targets, each against its
reference measured in the same run:

- 10,000 flights in 2 h: planning < 300 s wall, >= 99 % accepted, 0 losses of separation by
  the exact check, peak memory < 8 GB;
- time per flight at 10,000 at most 2x that at 1,000, for both readings of "at 1,000": the same
  density (1,000 flights in 12 min) and the same window (1,000 flights in 2 h);
- the batched closed-loop flight of the 10,000 accepted flights in < 10 min.

Quick mode (``make bench --quick``) runs the scale ladder at a tenth (1,000 in 2 h against 100
in 12 min and 100 in 2 h, 30 vertiports) and flies nothing: the same ratios, not the targets.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

CITY = "city:7:5000"
SEP = (30.0, 10.0)
TARGET_WALL_S = 300.0
TARGET_ACCEPTED = 0.99
TARGET_RSS_GB = 8.0
TARGET_PER_FLIGHT_RATIO = 2.0
TARGET_FLY_S = 600.0


def _case(n: int, window_s: float, ports: int, fly: bool) -> dict:  # type: ignore[type-arg]
    """One case, in this process: plan (and fly), the figures as a dict."""
    import resource

    from utm_toolkit import load_world
    from utm_toolkit.traffic.core import plan_traffic
    from utm_toolkit.traffic.demand import generate_demand, place_vertiports
    from utm_toolkit.traffic.lattice import build_lattice

    world = load_world(CITY)
    lat = build_lattice(world, 2.0)
    demand = generate_demand(place_vertiports(lat, ports, seed=0), n, window_s, seed=0)
    t0 = time.perf_counter()
    res = plan_traffic(world, demand, "deconflict", SEP, margin_m=2.0, max_delay_s=600.0)
    wall = time.perf_counter() - t0
    m = res.metrics
    out = {k: m.get(k) for k in (
        "flights_requested", "flights_accepted", "conflict_pairs", "los_events",
        "unmanaged_conflict_pairs", "intent_conflict_pairs", "trajectories_inside_intents",
        "planning_time_s", "route_search_s", "certification_s", "intents_s", "delay_mean_s")}
    out["wall_s"] = wall
    # the peak so far: the world, its lattice, the plan, its intents and detection
    out["rss_plan_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    if fly:
        from utm_toolkit.traffic.fly import fly_traffic

        t0 = time.perf_counter()
        flown = fly_traffic(res)
        out["fly_s"] = time.perf_counter() - t0
        fm = flown.metrics()
        out["flown_landed"] = fm["flown_landed"]
        out["flown_flights"] = fm["flown_flights"]
        out["drone_steps"] = flown.drone_steps
    out["rss_gb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6
    return out


def _child(n: int, window_s: float, ports: int, fly: bool) -> dict:  # type: ignore[type-arg]
    code = ("import json, sys; from benchmarks.bench_traffic_scale import _case; "
            f"print('RESULT' + json.dumps(_case({n}, {window_s}, {ports}, {fly})))")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       check=False, cwd=Path(__file__).resolve().parents[1])
    for line in p.stdout.splitlines():
        if line.startswith("RESULT"):
            return json.loads(line[6:])  # type: ignore[no-any-return]
    raise RuntimeError(f"case {n} flights / {window_s:g} s failed: {p.stderr.strip()[-400:]}")


def _line(name: str, r: dict) -> str:  # type: ignore[type-arg]
    acc = r["flights_accepted"] / max(r["flights_requested"], 1)
    return (f"{name:<26} {r['flights_accepted']:>6}/{r['flights_requested']:<6} "
            f"{100 * acc:>6.1f}% {r['los_events']:>4} {r['wall_s']:>8.1f} "
            f"{1e3 * r['wall_s'] / r['flights_requested']:>9.1f} {r['rss_plan_gb']:>6.2f}")


def _verdict(ok: bool) -> str:
    return "met" if ok else "NOT MET"


def run(quick: bool = False) -> str:
    scale = 10 if quick else 1
    big_n, ref_n = 10_000 // scale, 1_000 // scale
    ports = 30 if quick else 300
    window, dense_window = 7200.0, 7200.0 / 10
    big = _child(big_n, window, ports, not quick)
    same_density = _child(ref_n, dense_window, ports, False)
    same_window = _child(ref_n, window, ports, False)
    lines = [
        f"{CITY}, {ports} vertiports, deconflict with intents and the unmanaged baseline, "
        f"H {SEP[0]:g} m V {SEP[1]:g} m, margin 2 m; each case in its own process",
        "",
        f"{'case':<26} {'accepted':>13} {'':>7} {'LoS':>4} {'wall s':>8} {'ms/flight':>9} "
        f"{'RSS GB':>6}",
        _line(f"{big_n} in {window / 3600:g} h", big),
        _line(f"{ref_n} in {dense_window / 60:g} min (density)", same_density),
        _line(f"{ref_n} in {window / 3600:g} h (window)", same_window),
        "",
        f"time split of the {big_n}: routes {big['route_search_s']:.1f} s, certification "
        f"{big['certification_s']:.1f} s, intents {big['intents_s']:.1f} s, "
        f"planning {big['planning_time_s']:.1f} s of {big['wall_s']:.1f} s wall",
    ]
    per_big = big["wall_s"] / big["flights_requested"]
    r_density = per_big / (same_density["wall_s"] / same_density["flights_requested"])
    r_window = per_big / (same_window["wall_s"] / same_window["flights_requested"])
    acc = big["flights_accepted"] / max(big["flights_requested"], 1)
    prefix = "(quick: a tenth of the scale, the targets are the full run's) " if quick else ""
    lines += [
        "",
        f"{prefix}targets:",
        f"  planning wall {big['wall_s']:.1f} s (target < {TARGET_WALL_S:g} s): "
        f"{_verdict(big['wall_s'] < TARGET_WALL_S)}",
        f"  accepted {100 * acc:.1f} % (target >= {100 * TARGET_ACCEPTED:g} %): "
        f"{_verdict(acc >= TARGET_ACCEPTED)}",
        f"  losses of separation {big['los_events']} (target 0): "
        f"{_verdict(big['los_events'] == 0)}",
        f"  peak memory of the planning {big['rss_plan_gb']:.2f} GB (target < "
        f"{TARGET_RSS_GB:g} GB): {_verdict(big['rss_plan_gb'] < TARGET_RSS_GB)}",
        f"  time per flight against the same density {r_density:.2f}x, against the same "
        f"window {r_window:.2f}x (target <= {TARGET_PER_FLIGHT_RATIO:g}x): "
        f"{_verdict(max(r_density, r_window) <= TARGET_PER_FLIGHT_RATIO)}",
    ]
    if not quick:
        lines.append(
            f"  batched flight of {big['flown_flights']} ({big['flown_landed']} landed, "
            f"{big['drone_steps'] / 1e6:.0f} M drone-steps) {big['fly_s']:.1f} s (target < "
            f"{TARGET_FLY_S:g} s): {_verdict(big['fly_s'] < TARGET_FLY_S)}; peak memory with "
            f"the flight {big['rss_gb']:.2f} GB")
    return "\n".join(lines)


if __name__ == "__main__":
    print(run(quick="--quick" in sys.argv))
