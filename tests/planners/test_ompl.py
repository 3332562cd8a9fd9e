"""The OMPL planners: every OMPL call they rely on, and their guarantees on box worlds."""

from __future__ import annotations

import math
import re
import subprocess
import sys
import textwrap
from functools import lru_cache

import numpy as np
import pytest

pytest.importorskip("ompl")

import ompl.base as ob  # noqa: E402
import ompl.geometric as og  # noqa: E402
import ompl.util as ou  # noqa: E402

from utm_toolkit.errors import InputError  # noqa: E402
from utm_toolkit.geometry.clearance import ClearanceModel  # noqa: E402
from utm_toolkit.geometry.world import World  # noqa: E402
from utm_toolkit.planners import ompl as ompl_pkg  # noqa: E402
from utm_toolkit.planners.base import NO_PATH, SOLVED, TIMEOUT, Problem  # noqa: E402
from utm_toolkit.planners.ompl import field as ompl_field  # noqa: E402
from utm_toolkit.planners.ompl import planner as ompl_planner  # noqa: E402
from utm_toolkit.planners.run import plan  # noqa: E402

BOUNDS = (0.0, 0.0, 0.0, 100.0, 100.0, 60.0)
PY = sys.executable


@lru_cache(maxsize=1)
def box_world() -> World:
    return World.from_boxes([(40, 0, 0, 60, 80, 50), (40, 85, 0, 60, 100, 60)],
                            bounds=BOUNDS, levels=(20.0,))


def problem(**kw) -> Problem:  # type: ignore[no-untyped-def]
    # in the whole box as a band (hover points at its 20 m level): the route climbs over the
    # 50 m wall (at 20 m the 5 m gap in the wall is too narrow for a 3 m margin)
    args = dict(start=(10, 10, 0), goal=(90, 10, 0), world=box_world(), margin_m=3.0,
                time_budget_s=3.0, seed=1, airspace="band:0,60")
    args.update(kw)
    return Problem(**args)  # type: ignore[arg-type]


def _space(lo=(0, 0, 0), hi=(100, 100, 60)):  # type: ignore[no-untyped-def]
    space = ob.RealVectorStateSpace(3)
    b = ob.RealVectorBounds(3)
    for i in range(3):
        b.setLow(i, float(lo[i]))
        b.setHigh(i, float(hi[i]))
    space.setBounds(b)
    return space


# ---------------------------------------------------------------- the OMPL calls we use
def test_all_wrapped_planners_are_bound() -> None:
    names = {c.ompl_class for c in ompl_pkg.available_planners()}
    assert names == {n for n in ompl_pkg.OMPL_PLANNERS if hasattr(og, n)}
    assert {"RRTConnect", "RRTstar", "BITstar", "PRMstar", "AORRTC"} <= names
    assert [c.name for c in ompl_pkg.available_planners()] == [
        n.lower() for n in ompl_pkg.OMPL_PLANNERS if hasattr(og, n)]
    assert ompl_pkg.ompl_unavailable_reason() is None


def test_state_allocation_and_item_assignment() -> None:
    space = _space()
    st = space.allocState()
    for i, v in enumerate((1.5, -2.25, 30.0)):
        st[i] = v
    assert (st[0], st[1], st[2]) == (1.5, -2.25, 30.0)
    assert space.satisfiesBounds(st) is False  # y < 0
    st[1] = 2.25
    assert space.satisfiesBounds(st) is True
    other = space.allocState()
    other[0], other[1], other[2] = 4.5, 6.25, 30.0
    assert space.distance(st, other) == pytest.approx(5.0)


def test_plain_callable_validity_and_motion_resolution() -> None:
    space = _space()
    s = 0.5
    space.setLongestValidSegmentFraction(s / space.getMaximumExtent())
    si = ob.SpaceInformation(space)
    seen: list[tuple[float, float, float]] = []

    def valid(state) -> bool:  # type: ignore[no-untyped-def]
        seen.append((state[0], state[1], state[2]))
        return not (40 < state[0] < 41)

    si.setStateValidityChecker(valid)
    si.setup()
    a, b = space.allocState(), space.allocState()
    a[0], a[1], a[2] = 10.0, 10.0, 10.0
    b[0], b[1], b[2] = 30.0, 10.0, 10.0
    assert si.isValid(a) is True and seen == [(10.0, 10.0, 10.0)]
    seen.clear()
    assert si.checkMotion(a, b) is True
    # 20 m at 0.5 m spacing: 40 segments -> 40 checked states, spaced <= s apart.
    xs = sorted(p[0] for p in seen)
    assert len(xs) == 40
    assert max(np.diff([10.0, *xs])) <= s + 1e-9
    b[0] = 50.0
    assert si.checkMotion(a, b) is False


def test_rng_seed_reproducible() -> None:
    # Reseeding after RNGs exist makes OMPL log an error ("will not lead to deterministic
    # sampling"): that concerns RNGs created before; those created after are reseeded.
    ou.setLogLevel(ou.LOG_NONE)
    ou.RNG.setSeed(12345)
    first = [ou.RNG().uniform01() for _ in range(3)]
    ou.RNG.setSeed(12345)
    again = [ou.RNG().uniform01() for _ in range(3)]
    ou.RNG.setSeed(54321)
    other = [ou.RNG().uniform01() for _ in range(3)]
    assert first == again and first != other


# ---------------------------------------------------------------- the validity oracle
def test_field_checker_agrees_with_exact_distance() -> None:
    prob = problem()
    ex = prob.clearance
    lo, hi = np.array(BOUNDS[:3]), np.array(BOUNDS[3:])
    pad = 0.5
    fld = ompl_field.build_field(ex, lo, hi, 20_000, h_min=0.1, tau=pad)
    stats: dict = {}
    check = ompl_field.make_checker(fld, ex, pad, stats)
    rng = np.random.default_rng(0)
    P = lo + rng.random((3000, 3)) * (hi - lo)
    # Points near the wall surfaces too, where the bound is undecided.
    P[:1000, 0] = 40 - 3.5 + rng.random(1000) * 1.0
    truth = ex.excess_points(P) >= pad
    got = np.array([check(p) for p in P])
    assert np.array_equal(got, truth)
    checks, fallbacks = stats["_counts"]
    assert checks == 3000 and 0 < fallbacks < 3000  # the field decides most states


def test_field_values_exact_near_buildings_lower_bounds_elsewhere() -> None:
    ex = problem().clearance
    lo, hi = np.array(BOUNDS[:3]), np.array(BOUNDS[3:])
    tau = 2.0
    fld = ompl_field.build_field(ex, lo, hi, 30_000, h_min=0.1, tau=tau)
    nz, ny, nx = fld.shape
    Z, Y, X = np.meshgrid(*(fld.lo[i] + fld.h * np.arange(n) for i, n in
                            ((2, nz), (1, ny), (0, nx))), indexing="ij")
    exact = ex.excess_points(np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])).reshape(fld.shape)
    assert np.all(fld.values <= exact + 1e-9)  # never above the truth
    near = fld.values < tau
    assert np.allclose(fld.values[near], exact[near])  # exact wherever it can matter
    assert np.all(fld.values[~near] >= tau)
    assert 0 < near.mean() < 1  # the coarse pass skipped some vertices


def test_excess_uses_margin() -> None:
    ex = problem(margin_m=3.0).clearance
    p = np.array([[30.0, 10.0, 10.0], [40.0, 10.0, 55.0]])
    # 10 m west of the wall (3 m margin) and 5 m above its roof.
    assert ex.excess_points(p) == pytest.approx([7.0, 2.0])


def test_regulation_margins_per_building() -> None:
    # australia: 30 m from a person, 0 m (so margin_m = 1 m) from a building.
    world = World.from_boxes(
        [{"size": (2, 2, 2), "center": (100, 21, 1), "kind": "person", "name": "walker"},
         {"size": (20, 200, 50), "center": (150, 100, 25), "kind": "building"}],
        bounds=(0, 0, 0, 300, 300, 60), levels=(20.0,))
    margins = ClearanceModel.for_world(world, 1.0, "australia").margins
    assert list(margins) == [30.0, 1.0]
    r = plan(Problem(start=(20, 20, 0), goal=(280, 20, 0), world=world, margin_m=1.0,
                     regulation="australia", time_budget_s=3.0, seed=1), "rrtconnect")
    assert r.status == SOLVED, r.message
    d = world.route_building_clearance(r.path)
    assert d[0] >= 30.0 - 1e-7 and d[1] >= 1.0 - 1e-7


def test_regulation_no_fly_element_is_not_overflown() -> None:
    # germany: a crowd is a no-fly element; a 5 m tall one would otherwise be overflown.
    crowd = {"size": (20, 40, 5), "center": (110, 20, 2.5), "kind": "crowd", "name": "fair"}
    world = World.from_boxes([crowd], bounds=(0, 0, 0, 300, 200, 60), levels=(20.0,))
    base = dict(start=(20, 20, 0), goal=(200, 20, 0), world=world, margin_m=1.0,
                time_budget_s=3.0, seed=1)
    free = plan(Problem(**base), "rrtconnect")  # type: ignore[arg-type]
    reg = plan(Problem(**base, regulation="germany"), "rrtconnect")  # type: ignore[arg-type]
    assert free.solved and reg.solved, (free.message, reg.message)

    def overflies(path: np.ndarray) -> bool:
        t = np.linspace(0, 1, 200)[:, None]
        pts = np.vstack([a + t * (b - a) for a, b in zip(path[:-1], path[1:], strict=True)])
        return bool(np.any((pts[:, 0] > 100) & (pts[:, 0] < 120) & (pts[:, 1] < 40)))

    assert overflies(free.path)  # the straight way is over the fair
    assert not overflies(reg.path)


# ---------------------------------------------------------------- planning
@pytest.mark.parametrize("cls", ompl_pkg.available_planners(), ids=lambda c: c.name)
def test_each_planner_solves_box_world_certified(cls) -> None:  # type: ignore[no-untyped-def]
    r = plan(problem(), cls.name)
    assert r.status == SOLVED, r.message
    p = r.path
    # Vertical take-off and landing columns at the cruise altitude (world.levels[0]).
    assert np.allclose(p[0], (10, 10, 0)) and np.allclose(p[1], (10, 10, 20))
    assert np.allclose(p[-2], (90, 10, 20)) and np.allclose(p[-1], (90, 10, 0))
    clearance = box_world().route_clearance(p)
    assert clearance >= 3.0 - 1e-9
    assert r.min_clearance_m == pytest.approx(clearance)
    # Around the wall (to y >= 80 + 3) or over it (z >= 50 + 3): longer than straight.
    assert r.length_m > 80 + 40
    assert r.info["validity_checks"] > 0
    assert r.info["ompl_planner"] == cls.ompl_class


def test_seed_zero_reproducible_and_seeds_differ() -> None:
    a = plan(problem(seed=0), "rrt")
    b = plan(problem(seed=0), "rrt")
    c = plan(problem(seed=1), "rrt")
    assert a.solved and b.solved and c.solved
    assert a.waypoints == b.waypoints
    assert a.waypoints != c.waypoints


def test_optimising_planner_reproducible_with_work_budget() -> None:
    a = plan(problem(seed=5), "rrtstar", max_checks=20_000)
    b = plan(problem(seed=5), "rrtstar", max_checks=20_000)
    assert a.solved and a.waypoints == b.waypoints
    assert a.info["validity_checks"] == b.info["validity_checks"]
    assert a.info["stopped_by"] == "work budget"


def test_simplification_shortens() -> None:
    # OMPL's own simplifier, without the toolkit's shortening after it
    raw = plan(problem(), "rrt", simplify=False, smooth=False)
    simp = plan(problem(), "rrt", simplify=True, smooth=False)
    assert raw.solved and simp.solved
    assert simp.length_m < raw.length_m
    assert len(simp.waypoints) < len(raw.waypoints)


def test_goal_walled_in_is_proven_no_path() -> None:
    ring = [(75, 0, 0, 100, 2, 60), (75, 20, 0, 100, 22, 60), (75, 0, 0, 77, 22, 60)]
    world = World.from_boxes(ring, bounds=BOUNDS, levels=(20.0,))
    r = plan(problem(world=world), "rrtconnect")
    assert r.status == NO_PATH
    assert "connectivity" in r.info["proof"]


def test_work_budget_timeout() -> None:
    r = plan(problem(), "rrtconnect", max_checks=20)
    assert r.status == TIMEOUT
    assert "work budget" in r.message and r.info["stopped_by"] == "work budget"
    assert r.info["validity_checks"] >= 20 and not r.waypoints


def test_time_budget_timeout() -> None:
    # A 1.5 m hole in a wall across the whole world: connected, but hard to sample.
    wall = [(48, 0, 0, 52, 49, 60), (48, 51, 0, 52, 100, 60),
            (48, 49, 0, 52, 51, 29), (48, 49, 31, 52, 51, 60)]
    world = World.from_boxes(wall, bounds=BOUNDS, levels=(30.0,))
    r = plan(Problem(start=(10, 50, 30), goal=(90, 50, 30), world=world, margin_m=0.0,
                     time_budget_s=0.05, seed=2, airspace="band:0,60"), "rrt",
             resolution_m=0.2)
    assert r.status == TIMEOUT, r.message
    assert "time budget" in r.message and not r.waypoints
    assert r.info["stopped_by"] == "time budget"


def test_start_inside_margin_is_an_invalid_start() -> None:
    r = plan(problem(start=(39, 10, 0)), "rrtconnect")
    assert r.status == "invalid_start" and not r.waypoints
    assert re.search(r"start .*inside the safety margin: clearance 1\.000", r.message)
    r = plan(problem(goal=(61, 10, 0)), "rrtconnect")
    assert r.status == "invalid_goal" and "goal" in r.message


def test_bad_options() -> None:
    with pytest.raises(InputError, match="takeoff_altitude_m"):
        plan(problem(), "rrtconnect", takeoff_altitude_m=500.0)
    with pytest.raises(InputError, match="objective"):
        plan(problem(), "bitstar", objective="speed")


def test_repair_replans_clipping_segment() -> None:
    prob = problem()
    ex = prob.clearance
    space = _space()
    space.setLongestValidSegmentFraction(0.5 / space.getMaximumExtent())
    si = ob.SpaceInformation(space)
    lo, hi = np.array(BOUNDS[:3]), np.array(BOUNDS[3:])
    fld = ompl_field.build_field(ex, lo, hi, 50_000, h_min=0.1, tau=0.25)
    si.setStateValidityChecker(ompl_field.make_checker(fld, ex, 0.25, {}))
    si.setup()

    def state(p):  # type: ignore[no-untyped-def]
        st = space.allocState()
        for i in range(3):
            st[i] = float(p[i])
        return st

    ou.RNG.setSeed(3)
    pts = np.array([[10.0, 10, 20], [90.0, 10, 20]])  # straight through the wall
    assert ex.excess_segments(pts[:1], pts[1:])[0] < 0
    import time

    out, repairs, ok = ompl_planner._certify_and_repair(
        pts, ex, si, state, lambda st: [st[0], st[1], st[2]], og, ob, time.perf_counter() + 3.0)
    assert ok and repairs >= 1
    assert np.allclose(out[0], pts[0]) and np.allclose(out[-1], pts[-1])
    assert ex.excess_segments(out[:-1], out[1:]).min() >= 0


# ---------------------------------------------------------------- process-level behaviour
_SCRIPT = textwrap.dedent("""
    from utm_toolkit.geometry.world import World
    from utm_toolkit.planners.base import Problem
    from utm_toolkit.planners.run import plan
    from utm_toolkit.planners.ompl import available_planners
    w = World.from_boxes([(40, 0, 0, 60, 80, 50)], bounds=(0, 0, 0, 100, 100, 60),
                         levels=(20.0,))
    p = Problem(start=(10, 10, 0), goal=(90, 10, 0), world=w, margin_m=3,
                time_budget_s=0.5, seed=1)
    names = NAMES or [c.name for c in available_planners()]
    for n in names:
        opts = {"verbose": VERBOSE}
        if any(o.name == "max_checks" for o in type(__import__("utm_toolkit.planners.registry",
               fromlist=["x"]).make_planner(n)).options) and n not in ("prm", "prmstar"):
            opts["max_checks"] = 5000
        r = plan(p, n, **opts)
        print("RESULT", n, r.status)
        if not NAMES:  # lattice validity: a Python MotionValidator subclass inside OMPL
            r = plan(p, n, validity="lattice", cache_dir="off", **opts)
            print("LATTICE", n, r.status, r.info.get("validity"))
""")


def _run(names: list[str], verbose: bool) -> subprocess.CompletedProcess[str]:
    code = _SCRIPT.replace("NAMES", repr(names)).replace("VERBOSE", repr(verbose))
    return subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)


def test_logging_silenced_and_no_nanobind_leaks() -> None:
    out = _run([], verbose=False)
    assert out.returncode == 0, out.stderr
    results = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT")]
    assert len(results) == len(ompl_pkg.available_planners())
    lattice = [ln for ln in out.stdout.splitlines() if ln.startswith("LATTICE")]
    assert len(lattice) == len(results) and all(ln.endswith(" lattice") for ln in lattice)
    others = [ln for ln in out.stdout.splitlines()
              if not ln.startswith(("RESULT", "LATTICE"))]
    assert others == [] and out.stderr == "", (others, out.stderr[:2000])


def test_verbose_lets_ompl_log() -> None:
    out = _run(["rrtconnect"], verbose=True)
    assert out.returncode == 0, out.stderr
    assert "RRTConnect" in (out.stdout + out.stderr)  # OMPL's "Info: RRTConnect: ..." lines


def test_missing_ompl_reported_with_hint() -> None:
    code = textwrap.dedent("""
        import sys
        sys.modules["ompl"] = None  # makes `import ompl` fail like an absent package
        from utm_toolkit.planners import ompl as ompl_pkg
        print(ompl_pkg.available_planners())
        print(ompl_pkg.ompl_unavailable_reason())
    """)
    out = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[0] == "[]"
    assert "pip install ompl" in lines[1]


def test_length_includes_columns() -> None:
    r = plan(problem(), "rrtconnect")
    p = r.path
    assert r.length_m == pytest.approx(float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()))
    assert r.length_m >= math.dist((10, 10, 20), (90, 10, 20)) + 2 * 20


def test_field_cached_per_world_and_route_unchanged() -> None:
    fresh = World.from_boxes([(40, 0, 0, 60, 80, 50), (40, 85, 0, 60, 100, 60)],
                             bounds=BOUNDS, levels=(20.0,))
    a = plan(problem(world=fresh), "rrtconnect")
    b = plan(problem(world=fresh), "rrtconnect")
    assert a.info["field_reused"] is False and b.info["field_reused"] is True
    assert a.waypoints == b.waypoints
    c = plan(problem(world=fresh, margin_m=4.0), "rrtconnect")  # another margin: new field
    assert c.info["field_reused"] is False
    assert fresh.route_clearance(c.path) >= 4.0 - 1e-9


def test_crash_prone_planner_runs_isolated_and_a_crash_is_a_failed_run() -> None:
    """AORRTC (ompl 2.0.1) can segfault inside OMPL; it runs in a forked child, so a crash
    becomes a failed result. Simulated here with a real SIGSEGV in the child."""
    import os
    import signal

    cls = ompl_pkg.available_planners()
    aorrtc = next(c for c in cls if c.ompl_class == "AORRTC")

    class Crashing(aorrtc):  # type: ignore[misc, valid-type]
        def _solve(self, *args):  # type: ignore[no-untyped-def]
            os.kill(os.getpid(), signal.SIGSEGV)

    r = Crashing().plan(problem())
    assert r.status == "failed"
    assert "crashed (signal 11)" in r.message
    # the real planner, isolated the same way, still solves and certifies
    ok = plan(problem(), "aorrtc")
    assert ok.status == SOLVED and ok.min_clearance_m is not None


def _plan_in_daemon(q) -> None:  # type: ignore[no-untyped-def]
    try:
        r = plan(problem(), "aorrtc")
        q.put((r.status.value, r.min_clearance_m))
    except BaseException as exc:  # reported to the test
        q.put(("raised", repr(exc)))


def test_crash_prone_planner_runs_in_a_daemonic_process() -> None:
    """A study's Dask workers are daemonic processes, which multiprocessing refuses
    children: the isolated solve forks by itself, so AORRTC still solves there."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_plan_in_daemon, args=(q,), daemon=True)
    p.start()
    try:
        status, clearance = q.get(timeout=120)
    finally:
        p.join(10)
    assert status == "solved", clearance
    assert clearance is not None
