"""Traffic at scale (issue 13 targets) and F3548 traffic (issue 21 targets), measured in one
run.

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

Issue 21 (F3548): on the ``deconflict`` plan, equal-priority intersecting intent pairs
(target 0), every trajectory inside its intent, tightness (target <= 3x), every volume parsed
with ``uas_standards``' Volume4D (the world given ``--georef``), planning time against the
figure measured at c3f8fb0 on this machine (30.8 s; target <= 2x). Then the same demand
planned robustly with the measured envelope in a 5 m/s wind and flown in it (gusts and
sensor noise): flown losses of separation (target 0), the margin kept, every flight landed,
conformance >= 95 % for every flight.
"""

from __future__ import annotations

import time

import numpy as np

CITY = "city:1:2000"
SEP = (30.0, 10.0)
#: deconflict planning time of this bench's 1000 flights at c3f8fb0, before issue 21 (s,
#: this machine, measured alone): the reference of "at most 2x today's"
PLANNING_BEFORE_S = 30.8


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
    lines += _f3548(world, dec, demand, quick)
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
        f"       (no wind; a plan without an envelope: no allowance, no pad dwell) flown min "
        f"separation {fm['flown_min_separation_m']:.2f} m, "
        f"{fm['flown_conflict_pairs']} pairs within (H, V); deviation max "
        f"{fm['deviation_max_h_m']:.2f} m h / {fm['deviation_max_v_m']:.2f} m v",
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


def _f3548(world, dec, demand, quick: bool) -> list[str]:  # type: ignore[no-untyped-def]
    """Issue 21's targets on the deconflict plan, then robust in wind, flown."""
    import dataclasses

    from implicitdict import ImplicitDict
    from uas_standards.astm.f3548.v21.api import Volume4D

    from utm_toolkit.geometry.georef import Georef
    from utm_toolkit.sim.envelope import measure_envelope
    from utm_toolkit.traffic.core import plan_traffic
    from utm_toolkit.traffic.demand import generate_demand, place_vertiports
    from utm_toolkit.traffic.fly import fly_traffic
    from utm_toolkit.traffic.lattice import build_lattice

    def flag(ok: bool) -> str:
        return "PASS" if ok else "FAIL"

    m = dec.metrics
    ip = m["intersecting_intent_pairs"]
    iset = dataclasses.replace(dec.intents(), georef=Georef.centred(60.17, 24.94))
    doc = iset.to_json()
    t0 = time.perf_counter()
    parsed = total = 0
    for e in doc["intents"]:
        for v in e["volumes"]:
            total += 1
            ImplicitDict.parse(v, Volume4D)
            parsed += 1
    parse_s = time.perf_counter() - t0
    n = m["flights_requested"]
    ref = PLANNING_BEFORE_S * n / 1000.0
    out = [
        "",
        f"issue 21, deconflict on intents ({n} flights):",
        f"target 0 equal-priority intersecting intent pairs: {ip['equal_priority']} "
        f"({ip['different_priority']} of different priority) {flag(ip['equal_priority'] == 0)}",
        f"target every trajectory inside its intent: {m['trajectories_inside_intents']} "
        f"{flag(bool(m['trajectories_inside_intents']))}",
        f"target tightness <= 3x: max {m['intent_tightness_max']:.2f}x, mean "
        f"{m['intent_tightness_mean']:.2f}x {flag(m['intent_tightness_max'] <= 3.0)}",
        f"target every volume parses as uas_standards Volume4D: {parsed}/{total} in "
        f"{parse_s:.1f} s {flag(parsed == total)}",
        f"target planning <= 2x the {ref:.1f} s measured at c3f8fb0: "
        f"{m['planning_time_s']:.1f} s ({m['planning_time_s'] / ref:.2f}x) "
        f"{flag(m['planning_time_s'] <= 2 * ref)}; {m['flights_accepted']}/{n} accepted, "
        f"mean delay {m['delay_mean_s']:.1f} s",
    ]
    # robust in wind, flown
    wind = 5.0
    t0 = time.perf_counter()
    env = measure_envelope("ardrone2", wind)
    env_s = time.perf_counter() - t0
    margin = 2.0 + float(np.hypot(env.horizontal_m, env.vertical_m))
    ports = place_vertiports(build_lattice(world, margin), 80, seed=0)
    robust_demand = generate_demand(ports, len(demand), 900.0, seed=0)
    rob = plan_traffic(world, robust_demand, "deconflict", SEP, margin_m=2.0,
                       max_delay_s=600.0, envelope=env)
    rm = rob.metrics
    t0 = time.perf_counter()
    flown = fly_traffic(rob, wind=(wind, 0.0, 0.0), gust_m_s=env.gust_m_s,
                        sensor_noise=(env.noise_m, env.noise_m_s), seed=1)
    fly_s = time.perf_counter() - t0
    fm = flown.metrics()
    out += [
        "",
        f"issue 21, robust in a {wind:g} m/s wind (envelope {env.horizontal_m:.2f} m h / "
        f"{env.vertical_m:.2f} m v, landing delay {env.landing_delay_s:.2f} s at "
        f"{env.cruise_speed_m_s:.2f} m/s, measured or cached in {env_s:.1f} s): margin "
        f"{rm['margin_m']:.2f} m, planned {rm['planning_separation_m'][0]:.1f} m / "
        f"{rm['planning_separation_m'][1]:.1f} m apart, pads held {rm['pad_dwell_s']:.1f} s; "
        f"{rm['flights_accepted']}/{rm['flights_requested']} accepted in "
        f"{rm['planning_time_s']:.1f} s, mean delay {rm['delay_mean_s']:.1f} s; flown in "
        f"{fly_s:.1f} s",
        f"target 0 flown losses of separation: {fm['flown_los_events']} events "
        f"({fm['flown_conflict_pairs']} pairs; min {fm['flown_min_separation_m']:.2f} m) "
        f"{flag(fm['flown_los_events'] == 0)}",
        f"target every flown trajectory keeps the 2 m margin: min clearance "
        f"{fm['flown_min_clearance_m']:.2f} m {flag(fm['flown_margin_kept'])}",
        f"target every flight lands: {fm['flown_landed']}/{fm['flown_flights']} "
        f"{flag(fm['flown_landed'] == fm['flown_flights'])}",
        f"target conformance >= 95 % for every flight: min "
        f"{100 * fm['conformance_min']:.2f} %, {fm['flights_nonconforming']} non-conforming "
        f"by F3548's thresholds {flag(fm['conformance_min'] >= 0.95)}",
    ]
    if quick:
        out.append(f"(quick: {n} flights)")
    return out


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(run(quick="--quick" in sys.argv))
