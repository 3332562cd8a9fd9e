"""Traffic at scale (issue 13 targets), measured in one run.

Scenario: ``city:1:2000`` (5046 buildings, 2 m lattice, 7 levels 55-115 m), 80 vertiports
placed on free ground (seed 0), 1000 flights departing uniformly over a 15-minute window
(seed 0), separation H = 30 m, V = 10 m, margin 2 m, maximum delay 600 s, ardrone2 timing.

- ``deconflict``: planning time (target < 60 s), acceptance, losses of separation by the
  exact check (target 0), delays; ``none`` and ``layers`` on the same demand (the conflicts
  that exist without management);
- ``--fly``: all accepted flights closed loop in one batched integration (target < 120 s
  wall), flown separation and deviations;
- peers, in this run: the batched integration against ``utm_toolkit.sim.fly`` flying drones
  one at a time (drone-steps per second), and the indexed exact detector against the
  all-pairs closed form on the same trajectories.

Full mode also repeats ``deconflict`` with 40 vertiports (twice the pad load).
"""

from __future__ import annotations

import time

import numpy as np

CITY = "city:1:2000"
SEP = (30.0, 10.0)


def _demand(lat, n_flights: int, n_ports: int):  # type: ignore[no-untyped-def]
    from utm_toolkit.traffic.demand import generate_demand, place_vertiports

    ports = place_vertiports(lat, n_ports, seed=0)
    return generate_demand(ports, n_flights, 900.0, seed=0)


def _row(name: str, m: dict) -> str:  # type: ignore[type-arg]
    def f(v, nd=1):  # type: ignore[no-untyped-def]
        return "n/a" if v is None else f"{v:.{nd}f}"

    return (f"{name:<22} {m['flights_accepted']:>5}/{m['flights_requested']:<5} "
            f"{m['conflict_pairs']:>7} {m['los_events']:>7} {f(m['delay_mean_s']):>7} "
            f"{f(m['delay_p95_s']):>7} {f(m['delay_max_s']):>7} {f(m['planning_time_s'], 2):>8}")


def _all_pairs_seconds(traj, H: float, V: float, n: int) -> tuple[float, int]:  # type: ignore[no-untyped-def]
    """The peer: every flight pair, every piece pair, exact in closed form (numpy, no
    index): the vertical window |dz| < V, then the closest horizontal approach inside it."""
    t0 = time.perf_counter()
    hits = 0
    rows = [traj.rows_of(k) for k in range(n)]
    Hs, Vs = H - 1e-6, V - 1e-6
    for i in range(n):
        ta, pa = rows[i]
        for j in range(i + 1, n):
            tb, pb = rows[j]
            if ta[-1] < tb[0] or tb[-1] < ta[0]:
                continue
            s0 = np.maximum(ta[:-1][:, None], tb[:-1][None])
            s1 = np.minimum(ta[1:][:, None], tb[1:][None])
            ok = s0 <= s1
            if not ok.any():
                continue
            va = np.diff(pa, axis=0) / np.diff(ta)[:, None]
            vb = np.diff(pb, axis=0) / np.diff(tb)[:, None]
            d = (pa[:-1][:, None] + va[:, None] * (s0 - ta[:-1][:, None])[..., None]) - (
                pb[:-1][None] + vb[None] * (s0 - tb[:-1][None])[..., None])
            r = va[:, None] - vb[None]
            T = s1 - s0
            rz, dz = r[..., 2], d[..., 2]
            with np.errstate(divide="ignore", invalid="ignore"):
                za = np.where(rz != 0, np.minimum((-Vs - dz) / rz, (Vs - dz) / rz), -np.inf)
                zb = np.where(rz != 0, np.maximum((-Vs - dz) / rz, (Vs - dz) / rz), np.inf)
                lo, hi = np.maximum(za, 0.0), np.minimum(zb, T)
                win = ok & ((rz != 0) | (np.abs(dz) < Vs)) & (za < T) & (zb > 0) & (lo <= hi)
                rr = (r[..., :2] ** 2).sum(-1)
                s = np.clip(np.where(rr > 0, -(d[..., :2] * r[..., :2]).sum(-1) / rr, lo),
                            lo, hi)
            c = d[..., :2] + r[..., :2] * s[..., None]
            hits += int((win & ((c * c).sum(-1) < Hs * Hs)).any())
    return time.perf_counter() - t0, hits


def run(quick: bool = False) -> str:
    from utm_toolkit import load_world
    from utm_toolkit.sim import fly
    from utm_toolkit.traffic.core import plan_traffic
    from utm_toolkit.traffic.fly import fly_traffic
    from utm_toolkit.traffic.lattice import build_lattice
    from utm_toolkit.traffic.separation import detect_conflicts

    n_flights = 200 if quick else 1000
    t0 = time.perf_counter()
    world = load_world(CITY)
    load_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    lat = build_lattice(world, 2.0)
    lattice_s = time.perf_counter() - t0
    demand = _demand(lat, n_flights, 80)
    lines = [f"{CITY}: {len(world.buildings)} buildings, loaded in {load_s:.1f} s; lattice "
             f"{lat.shape} at {lat.resolution:g} m in {lattice_s:.1f} s (shared by the runs "
             "below, not counted in their planning time)",
             f"demand: {len(demand)} flights over 900 s from 80 vertiports; H {SEP[0]:g} m, "
             f"V {SEP[1]:g} m, margin 2 m, max delay 600 s",
             "",
             f"{'strategy':<22} {'accepted':>11} {'pairs':>7} {'events':>7} {'delay':>7} "
             f"{'p95':>7} {'max':>7} {'plan s':>8}"]
    results = {}
    for strat in (("deconflict", "none") if quick else ("deconflict", "none", "layers")):
        res = plan_traffic(world, demand, strat, SEP, margin_m=2.0, max_delay_s=600.0)
        results[strat] = res
        lines.append(_row(strat, dict(res.metrics)))
    dense = None
    if not quick:
        dense = plan_traffic(world, _demand(lat, n_flights, 40), "deconflict", SEP,
                             margin_m=2.0, max_delay_s=600.0, intents=False)
        lines.append(_row("deconflict (40 ports)", dict(dense.metrics)))
    dec = results["deconflict"]
    m = dec.metrics
    lines += [
        "",
        f"deconflict time: routes {m['route_search_s']:.1f} s, certification "
        f"{m['certification_s']:.1f} s, search and checks "
        f"{m['planning_time_s'] - m['route_search_s'] - m['certification_s']:.1f} s; "
        f"{m['flights_searched']} flights needed the space-time search, "
        f"{m['flights_with_hover']} hover; mean ground delay {m['ground_delay_mean_s']:.1f} s",
        f"unmanaged conflicts on this demand: {m['unmanaged_conflict_pairs']} pairs, "
        f"{m['unmanaged_los_events']} events; removed {m['conflict_pairs_removed']} pairs",
        f"intents: {m['intent_volumes']} volumes, {m['intent_conflict_pairs']} intersecting "
        f"pairs (buffers {m['intent_buffers_m'][0]:g} m / {m['intent_buffers_m'][1]:g} m)",
    ]
    # ---------------------------------------------------------------- flying
    t0 = time.perf_counter()
    flown = fly_traffic(dec)
    fly_total_s = time.perf_counter() - t0
    fm = flown.metrics()
    rate = flown.drone_steps / flown.wall_time_s
    lines += [
        "",
        f"--fly: {fm['flown_landed']}/{fm['flown_flights']} landed, "
        f"{flown.drone_steps / 1e6:.1f} M drone-steps (dt {flown.dt_s:g} s) in "
        f"{flown.wall_time_s:.1f} s integration ({rate / 1e6:.2f} M drone-steps/s), "
        f"{fly_total_s:.1f} s in all (with the flown separation check)",
        f"       flown min separation {fm['flown_min_separation_m']:.2f} m, "
        f"{fm['flown_conflict_pairs']} pairs within (H, V) (adjacent levels crossing with "
        f"tracking error), {fm['flown_conflict_pairs_beyond_allowance']} beyond the allowance; "
        f"deviation max {fm['deviation_max_h_m']:.2f} m h / {fm['deviation_max_v_m']:.2f} m v",
    ]
    # peer 1: sim.fly, one drone at a time (3 flights), in drone-steps per second
    sample = dec.accepted[:3]
    t0 = time.perf_counter()
    steps = 0
    for f in sample:
        fr = fly(f.plan.waypoints(), "ardrone2")
        steps += len(fr.t)
    one_rate = steps / (time.perf_counter() - t0)
    lines.append(f"peer: utm_toolkit.sim.fly one drone at a time: {one_rate / 1e3:.1f} k "
                 f"drone-steps/s; batched is {rate / one_rate:.0f}x faster (1000 flights "
                 f"one at a time would take ~{flown.drone_steps / one_rate / 60:.0f} min)")
    # peer 2: all-pairs closed form vs the indexed detector on the unmanaged trajectories
    none = results["none"]
    traj = none.trajectories()
    n_sub = min(len(traj), 150 if quick else 300)
    sub = type(traj).from_rows({traj.flight_ids[k]: traj.rows_of(k) for k in range(n_sub)})
    t0 = time.perf_counter()
    rep = detect_conflicts(sub, *SEP)
    idx_s = time.perf_counter() - t0
    brute_s, brute_pairs = _all_pairs_seconds(sub, *SEP, n_sub)
    t0 = time.perf_counter()
    detect_conflicts(traj, *SEP)
    full_s = time.perf_counter() - t0
    lines.append(f"peer: exact detector on {n_sub} flights: indexed {idx_s * 1e3:.0f} ms vs "
                 f"all pairs {brute_s:.1f} s ({brute_s / idx_s:.0f}x), same pairs: "
                 f"{rep.conflict_pairs == brute_pairs}; all {len(traj)} flights indexed in "
                 f"{full_s:.2f} s")
    # ---------------------------------------------------------------- targets
    ok_plan = m["planning_time_s"] < 60.0
    ok_los = m["conflict_pairs"] == 0 and m["los_events"] == 0
    reasons = set(m["rejected_reasons"])
    ok_acc = reasons <= {"no conflict-free trajectory within the maximum delay of 600 s"}
    ok_fly = fly_total_s < 120.0
    lines += [
        "",
        f"target deconflict planning < 60 s: {m['planning_time_s']:.1f} s "
        f"{'PASS' if ok_plan else 'FAIL'}",
        f"target 0 losses of separation: {m['conflict_pairs']} pairs "
        f"{'PASS' if ok_los else 'FAIL'}",
        f"target accept all or reject only beyond the max delay: {m['flights_accepted']}/"
        f"{m['flights_requested']} accepted {'PASS' if ok_acc else 'FAIL'}",
        f"target none shows the conflicts: {results['none'].metrics['conflict_pairs']} pairs",
        f"target --fly < 120 s wall: {fly_total_s:.1f} s "
        f"{'PASS' if ok_fly else 'FAIL'}"
        + ("" if not quick else f" (quick: {len(dec.accepted)} flights)"),
    ]
    if dense is not None:
        dm = dense.metrics
        lines.append(f"(40 vertiports: {dm['flights_accepted']}/{dm['flights_requested']} "
                     f"accepted, {dm['conflict_pairs']} LoS pairs, {dm['planning_time_s']:.1f}"
                     f" s planning)")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(run(quick="--quick" in sys.argv))
