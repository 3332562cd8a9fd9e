"""OMPL planners: validity checks per second, and planners on the generated city, one run.

Part 1 measures the validity oracle on the same random states of the generated city, called
the way OMPL calls it (one Python call per state): the precomputed distance field with its
exact fallback (what the planners use), against the exact analytic ``world.distance`` per
state, and against ``world.distance`` vectorised over all states at once (a bound no
per-state callback reaches). Part 2 runs OMPL planners between ground points of the city
(take-off/landing included) and reports medians over seeds, plus the checks per second
measured inside OMPL's own solve loop.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

MARGIN_M = 5.0


def _ground_pairs(world, n: int, seed: int) -> list[tuple[tuple, tuple]]:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(seed)
    b = world.bounds
    out: list[tuple[tuple, tuple]] = []
    while len(out) < n:
        P = np.column_stack([rng.uniform(b[0], b[3], 64), rng.uniform(b[1], b[4], 64),
                             np.zeros(64)])
        ok = P[world.distance(P) > MARGIN_M + 2.0]
        for i in range(0, len(ok) - 1, 2):
            if np.linalg.norm(ok[i] - ok[i + 1]) > 0.6 * (b[3] - b[0]):
                out.append((tuple(ok[i]), tuple(ok[i + 1])))
    return out[:n]


def _checks_table(world, n_states: int) -> tuple[list[str], float]:  # type: ignore[no-untyped-def]
    from utm_toolkit.planners import ompl_rrt
    from utm_toolkit.planners.base import Problem

    prob = Problem(start=(0, 0, 0), goal=(1, 1, 0), world=world, margin_m=MARGIN_M)
    ex = ompl_rrt._excess(prob)
    b = world.bounds
    lo, hi = np.array(b[:3]), np.array(b[3:])
    t = time.perf_counter()
    fld = ompl_rrt._build_field(ex, lo, hi, 500_000, h_min=0.25, tau=2.0)  # as planners
    field_s = time.perf_counter() - t
    stats: dict = {}
    check = ompl_rrt._make_checker(fld, ex, 1.0, stats)
    rng = np.random.default_rng(0)
    P = lo + rng.random((n_states, 3)) * (hi - lo)
    states = [tuple(p) for p in P]  # indexable like an OMPL state

    def per_state_exact(s) -> bool:  # type: ignore[no-untyped-def]
        return bool(ex.points(np.array([[s[0], s[1], s[2]]]))[0] >= 1.0)

    rows = []
    rates = {}
    for label, fn, sub in (("field + exact fallback", check, states),
                           ("exact world.distance per state", per_state_exact,
                            states[: max(n_states // 20, 200)])):
        t = time.perf_counter()
        for s in sub:
            fn(s)
        dt = time.perf_counter() - t
        rates[label] = len(sub) / dt
    t = time.perf_counter()
    ex.points(P)
    rates["world.distance vectorised (batch)"] = n_states / (time.perf_counter() - t)
    base = rates["exact world.distance per state"]
    for label, r in rates.items():
        rows.append(f"  {label:34s} {r:12,.0f} /s   x{r / base:7.1f}")
    fb = stats["_counts"][1] / max(stats["_counts"][0], 1)
    rows.append(f"  field: {fld.shape[2]}x{fld.shape[1]}x{fld.shape[0]} vertices at "
                f"{fld.h:.2f} m, built in {field_s * 1e3:.0f} ms; exact fallbacks "
                f"{100 * fb:.1f}% of field checks")
    return rows, field_s


def run(quick: bool = False) -> str:
    """Run the benchmark and return the printed table."""
    from utm_toolkit.geometry.loaders.city import generate_city
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.ompl import available_planners, ompl_unavailable_reason
    from utm_toolkit.planners.run import plan

    reason = ompl_unavailable_reason()
    if reason:
        return f"bench_ompl: skipped: {reason}"
    world = generate_city(0)
    lines = [f"OMPL planners on the generated city ({len(world.buildings)} buildings, "
             f"bounds {world.bounds}), margin {MARGIN_M} m"]
    lines.append("validity checks per second (same random states, one Python call each):")
    rows, _ = _checks_table(world, 20_000 if quick else 100_000)
    lines += rows

    names = [c.name for c in available_planners()]
    if quick:
        names = [n for n in ("rrtconnect", "rrtstar", "bitstar") if n in names]
    pairs = _ground_pairs(world, 1 if quick else 2, seed=1)
    seeds = range(1, 3)
    budget = 2.0 if quick else 3.0
    lines.append(f"planners: {len(pairs)} ground start/goal pair(s) x {len(seeds)} seed(s), "
                 f"time budget {budget:g} s; medians over runs")
    lines.append(f"  {'planner':16s} {'solved':>7s} {'time ms':>9s} {'length m':>9s} "
                 f"{'clear m':>8s} {'states':>7s} {'checks/s':>10s} {'field ms':>9s}")
    from utm_toolkit.planners import ompl_rrt

    ompl_rrt._FIELD_CACHE.clear()  # the first planner pays the field, as a user would
    for n in names:
        times, lengths, clears, states, rates, fields = [], [], [], [], [], []
        ok = 0
        for s, g in pairs:
            for seed in seeds:
                r = plan(Problem(start=s, goal=g, world=world, margin_m=MARGIN_M,
                                 time_budget_s=budget, seed=seed), n)
                fields.append(r.info.get("field_ms", float("nan")))
                if r.info.get("checks_per_s"):
                    rates.append(r.info["checks_per_s"])
                if r.solved:
                    ok += 1
                    times.append(r.time_ms)
                    lengths.append(r.length_m)
                    clears.append(r.min_clearance_m)
                    if r.expansions:
                        states.append(r.expansions)

        def med(v: list, fmt: str) -> str:
            return format(statistics.median(v), fmt) if v else "-"

        lines.append(f"  {n:16s} {ok:>3d}/{len(pairs) * len(seeds):<3d} {med(times, '9.1f')} "
                     f"{med(lengths, '9.1f')} {med(clears, '8.2f')} {med(states, '7.0f')} "
                     f"{med(rates, '10,.0f')} {max(fields):9.0f}")
    lines.append("  time ms = planning (proof of connectivity, OMPL solve, simplification, exact "
                 "certification); field ms = distance-field precompute "
                 "(largest: the run that built it; cached per world after), reported apart")
    return "\n".join(lines)


if __name__ == "__main__":
    print(run(quick=True))
