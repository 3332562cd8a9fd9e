"""The OMPL planner classes: posing a problem for OMPL, solving it, certifying the route.

How a query is posed: ``band:MIN,MAX`` is a ``RealVectorStateSpace(3)`` bounded by the
world's x, y bounds and the band; ``levels`` is one ``RealVectorStateSpace(2)`` per flight
level at that level's altitude, tried from the lowest (a level is skipped once a route found
is shorter than any route at it can be; the shortest route wins). A start or goal on the
ground is joined by its vertical column to the point above it at the cruise altitude (a
level; in a band ``takeoff_altitude_m``, default the lowest flight level inside the band,
else its minimum), where OMPL plans; the columns are checked exactly. States and motions are
checked by one of the validity strategies of :mod:`.validity`. The final route is checked
exactly segment by segment; a segment below its margin (a planner that skipped a motion
check) is replanned locally with RRTConnect and spliced in, or the run is ``failed``: a
route below its margin is never ``solved``.

Seeding: ``ompl.util.RNG.setSeed(seed + 1)`` (OMPL ignores 0) before any OMPL object of the
run is made. Optimising planners stop on a work budget (``max_checks`` validity checks) by
default, so a run that ends on it is reproducible; PRM and PRMstar grow their roadmap in a
thread and are not reproducible (``specs.deterministic`` is False). Flight levels may be
solved in parallel forked processes (``level_workers``; :mod:`.fork`): each solve is seeded
on its own and the results are taken in level order with the same skipping rule, so the
route is the serial run's; a crashed level fails alone.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...errors import InputError, InvalidEndpointError
from ..base import (
    FAILED,
    NO_PATH,
    SOLVED,
    TIMEOUT,
    BasePlanner,
    Option,
    PlannerSpecs,
    PlanResult,
    Problem,
    Termination,
    route_length,
)
from .validity import FieldValidity, LatticeValidity, Posed, choose

if TYPE_CHECKING:  # pragma: no cover
    from ...geometry.clearance import ClearanceModel

Validity = FieldValidity | LatticeValidity

#: The OMPL geometric planners we wrap: class name -> optimising (uses the objective).
OMPL_PLANNERS: dict[str, bool] = {
    "RRT": False, "RRTConnect": False, "RRTstar": True, "InformedRRTstar": True,
    "SORRTstar": True, "BITstar": True, "PRM": False, "PRMstar": True, "FMT": True,
    "BFMT": True, "AORRTC": True, "KPIECE1": False, "BKPIECE1": False, "LBKPIECE1": False,
}
#: Planners that grow their roadmap in a second thread: a Python termination condition
#: deadlocked them here, and their result depends on thread timing (not reproducible).
_THREADED = frozenset({"PRM", "PRMstar"})
#: PlannerData of BITstar leaves nanobind instances alive at exit; we skip it there.
_NO_PLANNER_DATA = frozenset({"BITstar"})
#: Planners whose solve can crash the process (AORRTC in ompl 2.0.1 can segfault in
#: AOXRRTConnect::findNeighbour when no tree node lies within its neighbourhood radius, an
#: upstream bug): solved in a forked child, a crash is a failed run.
_CRASH_PRONE = frozenset({"AORRTC"})

INSTALL_HINT = "it is a dependency of utm-toolkit: reinstall it with `pip install ompl`"

#: Per-solve counters copied into each entry of ``info['levels']``.
_LEVEL_INFO = ("validity_checks", "motion_checks", "solve_ms", "simplify_ms",
               "lattice_shorten_ms", "certify_ms")
#: Default work budget of the optimising planners (validity checks): they would otherwise
#: improve until the time budget, and a time-limited run is not reproducible.
OPTIMIZING_MAX_CHECKS = 200_000
#: Planners that check lazily and spend most time in their graph get a budget lasting about
#: as long as the others' (see the benchmarks for their check rates).
_MAX_CHECKS = {"BITstar": 20_000, "AORRTC": 60_000}


def ompl_unavailable_reason() -> str | None:
    """Why the OMPL planners are not registered, or ``None`` when ``ompl`` imports."""
    try:
        import ompl.base  # noqa: F401
        import ompl.geometric  # noqa: F401
        import ompl.util  # noqa: F401
    except Exception as exc:  # any import failure (missing, ABI mismatch) disables them
        return f"ompl is not available ({type(exc).__name__}: {exc}); {INSTALL_HINT}"
    return None


def available_planners() -> list[type[OMPLPlanner]]:
    """The planner classes for every wrapped planner the installed ``ompl`` binds ([] when
    ``ompl`` is missing; see :func:`ompl_unavailable_reason`)."""
    if ompl_unavailable_reason() is not None:
        return []
    import ompl.geometric as og

    return [cls for cls in _CLASSES if hasattr(og, cls.ompl_class)]


# ============================================================================ options
_COMMON_OPTIONS: tuple[Option, ...] = (
    Option("simplify", bool, True, "shorten the route with OMPL's PathSimplifier (simplifyMax; "
           "lattice validity: then string pulling and corner relaxation on the lattice)"),
    Option("range_m", float, 0.0, "planner step range (m); 0 = OMPL's default", min=0.0),
    Option("resolution_m", float, 0.0,
           "motion-check spacing s (m); states keep margin + s/2; 0 = derived from margin and "
           "world size", min=0.0),
    Option("takeoff_altitude_m", float, 0.0,
           "band airspace: altitude (m) of the hover points above a ground start/goal; 0 = "
           "the lowest flight level in the band, else the band's minimum", min=0.0),
    Option("field_points", int, 500_000,
           "distance-field vertices (memory/precompute vs exact fallbacks)", min=1000,
           max=50_000_000),
    Option("verbose", bool, False, "let OMPL print its log messages"),
    Option("validity", str, "auto",
           "how states and motions are checked: 'field' (the excess field, exact fallback), "
           "'lattice' (the free space's lattice of each flight level; levels airspace "
           "only) or 'auto' (lattice where the field would be coarser than the margin)",
           choices=("auto", "field", "lattice")),
    Option("lattice_resolution_m", float, 0.0,
           "lattice validity: cell size (m) of the lattice (0 = the default, 1 m)",
           min=0.0, max=1000.0),
    Option("level_workers", int, 0,
           "processes solving the flight levels at once (levels airspace): 0 = auto (one "
           "per core under lattice validity, in a single-threaded process, when the first "
           "level takes longer than a process's start; else 1); the route is the same "
           "whatever the number", min=0, max=64),
    Option("cache_dir", str, "",
           "lattice validity: directory of the disk cache of large lattices, shared with the "
           "grid planners and traffic ('' = $UTM_CACHE_DIR or ~/.cache/utm-toolkit; 'off' = "
           "no cache)"),
)
#: Levels are solved in parallel processes (``level_workers`` auto) when the first level,
#: solved in this process, took at least this long (s): below it a forked process's start
#: (copying the pages of this one it touches) costs more than the levels it would solve.
PARALLEL_AFTER_S = 0.2

_OPT_OPTIONS: tuple[Option, ...] = (
    Option("objective", str, "length", "optimisation objective", choices=("length",)),
    Option("cost_threshold_factor", float, 0.0,
           "stop optimising once length <= factor x straight-line distance (0 = never)",
           min=0.0),
)


def _max_checks_option(default: int, threaded: bool) -> Option:
    doc = ("work budget in validity checks (0 = time budget only); a run that ends on it "
           "before the time budget is reproducible")
    if threaded:
        doc += " (ignored: this planner's roadmap thread only honours the time budget)"
    return Option("max_checks", int, default, doc, min=0)


# ============================================================================ the planner
class OMPLPlanner(BasePlanner):
    """Base of the OMPL planner classes; subclasses set ``name`` and ``ompl_class``."""

    ompl_class: ClassVar[str] = ""
    optimizing: ClassVar[bool] = False

    # ------------------------------------------------------------------ preparation
    def validity(self, problem: Problem) -> str:
        """``"lattice"`` or ``"field"``: the ``validity`` option resolved for ``problem``
        (:func:`.validity.choose`)."""
        return choose(self.config, problem, self.name).kind

    def prepare(self, problem: Problem) -> Any:
        """The chosen validity's per-world preparation (the excess field, or the lattice
        and its components), built once per world and settings, shared by every OMPL
        planner."""
        if problem.world is None:
            raise InputError(f"planner {self.name!r} needs a Problem with a world (buildings)")
        return choose(self.config, problem, self.name).prepare(problem)

    # ------------------------------------------------------------------ layers
    def _layers(self, problem: Problem) -> list[tuple[float, float, float]]:
        """The (cruise altitude, z low, z high) of each solve: one per flight level in
        ``levels`` (2D), one 3D band in ``band`` (cruise = its hover altitude)."""
        world = problem.world
        assert world is not None
        air = problem.space
        if air.kind == "levels":
            return [(h, h, h) for h in air.levels_within(world.levels)]
        inside = [h for h in world.levels if air.min_m <= h <= air.max_m]
        cruise = float(self.config["takeoff_altitude_m"]) or (inside[0] if inside else air.min_m)
        if not (air.min_m <= cruise <= air.max_m):
            raise InputError(
                f"option 'takeoff_altitude_m' of planner {self.name!r}: {cruise:g} m is outside "
                f"the airspace {air}")
        return [(cruise, air.min_m, air.max_m)]

    def _endpoints(self, problem: Problem, cruise: float, zlo: float, zhi: float
                   ) -> tuple[np.ndarray, np.ndarray, list[np.ndarray], list[np.ndarray]]:
        """Hover points and the vertical legs between them and the start/goal."""
        world = problem.world
        assert world is not None
        pre: list[np.ndarray] = []
        post: list[np.ndarray] = []
        out = []
        for what, pt, cols in (("start", problem.start, pre), ("goal", problem.goal, post)):
            p = np.asarray(pt, float)
            b = world.bounds
            if not (b[0] <= p[0] <= b[3] and b[1] <= p[1] <= b[4] and b[2] <= p[2] <= b[5]):
                raise InvalidEndpointError(
                    what, f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is outside the world bounds "
                    f"{b}")
            ground = p[2] <= b[2] + 1e-9
            if zlo - 1e-9 <= p[2] <= zhi + 1e-9 and zlo < zhi and not ground:
                out.append(p)  # airborne in the band: plan from the point itself
                continue
            q = np.array([p[0], p[1], cruise])
            if np.linalg.norm(q - p) > 1e-9:
                cols.extend([p, q])
            out.append(q)
        post.reverse()  # landing column goes down: cruise point first
        return out[0], out[1], pre, post

    # ------------------------------------------------------------------ plan
    def plan(self, problem: Problem, termination: Termination | None = None) -> PlanResult:
        """Plan ``problem`` (needs ``problem.world``) until ``termination`` (default: the
        problem's time budget from now; its deadline, work budget (validity checks, beside
        ``max_checks``) and stop event all end OMPL's solve); see the module docstring. An
        endpoint outside the world, inside its margin or joined to no level gives
        ``invalid_start`` / ``invalid_goal``."""
        import ompl.util as ou

        self.check_airspace(problem)
        if problem.world is None:
            raise InputError(f"planner {self.name!r} needs a Problem with a world (buildings)")
        validity = choose(self.config, problem, self.name)
        reused = validity.prepared(problem)
        prep = validity.prepare(problem)
        ou.setLogLevel(ou.LOG_INFO if self.config["verbose"] else ou.LOG_NONE)
        model = problem.clearance
        assert model is not None
        t_start = time.perf_counter()
        term = self.termination(problem, termination)
        try:
            self._check_ends(problem, model)
            return self._plan_layers(problem, validity, prep, reused, term, t_start)
        except InvalidEndpointError as e:
            return self.invalid(problem, e, time_ms=(time.perf_counter() - t_start) * 1e3)

    def _plan_layers(self, problem: Problem, validity: Validity, prep: Any, reused: bool,
                     term: Termination, t_start: float) -> PlanResult:
        deadline = term.deadline
        layers = self._layers(problem)
        flat = problem.space.kind == "levels"

        def layer(i: int, isolated: bool = False) -> tuple[PlanResult | None, str]:
            return self._layer(problem, validity, prep, reused, layers[i], flat, term,
                               isolated)

        workers = self._level_workers(validity, layers)
        done: dict[int, Any] | None = None
        first: tuple[PlanResult | None, str] | None = None
        if workers > 1 and int(self.config["level_workers"]) == 0:
            # a forked process starts by copying what it touches of this one (a city's
            # heap): the first level, solved here, says whether the others are worth it
            t = time.perf_counter()
            first = layer(0)
            if time.perf_counter() - t >= PARALLEL_AFTER_S:
                rest = self._layers_parallel(problem, lambda i, iso=True: layer(i + 1, iso),
                                             layers[1:], deadline, workers)
                done = {0: first, **{i + 1: v for i, v in rest.items()}}
        elif workers > 1:
            done = self._layers_parallel(problem, layer, layers, deadline, workers)
        best: PlanResult | None = None
        tried: list[dict[str, Any]] = []
        column_errors: list[str] = []  # "start: ..." or "goal: ..."
        outcomes: list[PlanResult] = []
        straight = math.dist(problem.start[:2], problem.goal[:2])
        for i, (cruise, _, _) in enumerate(layers):
            if flat and best is not None:
                bound = straight + abs(problem.start[2] - cruise) + abs(problem.goal[2] - cruise)
                if bound >= best.length_m - 1e-9:
                    continue  # no route at this level can be shorter than the one found
            if done is None:
                if i == 0 and first is not None:
                    res, why = first
                else:
                    if term():
                        break
                    res, why = layer(i)
            else:  # solved in parallel: taken in the same order, with the same rule
                item = done[i]
                if isinstance(item, BaseException):
                    raise item
                res, why = item
            if res is None:
                column_errors.append(why)
                continue
            outcomes.append(res)
            tried.append({"altitude_m": cruise if flat else None, "status": res.status.value,
                          "length_m": res.length_m if res.solved else None,
                          "time_ms": res.time_ms,
                          **{k: res.info[k] for k in _LEVEL_INFO if k in res.info}})
            if res.solved and (best is None or res.length_m < best.length_m - 1e-9):
                best = res
        ms = (time.perf_counter() - t_start) * 1e3
        if not outcomes and column_errors:
            which, _, why = column_errors[0].partition(": ")
            raise InvalidEndpointError(which, why if len(layers) == 1 else
                                       f"no flight level is reachable: {why}")
        return self._best(problem, best, outcomes, tried, flat, ms, term)

    @staticmethod
    def _check_ends(problem: Problem, model: ClearanceModel) -> None:
        world = problem.world
        assert world is not None
        for what, p in (("start", problem.start), ("goal", problem.goal)):
            e_p = float(model.excess_points(np.asarray([p], float))[0])
            if e_p < 0:
                d_p = float(world.distance(np.asarray([p], float))[0])
                raise InvalidEndpointError(
                    what, f"{what} ({p[0]:g}, {p[1]:g}, {p[2]:g}) is inside the safety margin: "
                    f"clearance {d_p:.3f} m is {-e_p:.3f} m short of its margin")

    def _best(self, problem: Problem, best: PlanResult | None, outcomes: list[PlanResult],
              tried: list[dict[str, Any]], flat: bool, ms: float, term: Termination
              ) -> PlanResult:
        """The query's result from its layers' outcomes."""
        expansions = sum(r.expansions or 0 for r in outcomes) or None
        if best is not None:
            info = dict(best.info, airspace=str(problem.space))
            if flat:
                info["levels"] = tried
            return dataclasses.replace(best, time_ms=ms, expansions=expansions, info=info)
        statuses = {r.status for r in outcomes}
        status = (FAILED if FAILED in statuses else TIMEOUT if TIMEOUT in statuses or not
                  outcomes else NO_PATH)
        info = dict(outcomes[-1].info if outcomes else {}, airspace=str(problem.space))
        if flat:
            info["levels"] = tried
        msg = outcomes[-1].message if outcomes else f"the {term.why} ended the query"
        if flat and len(outcomes) > 1:
            msg = f"no route on any of {len(outcomes)} flight levels: {msg}"
        return self.result(problem, status, time_ms=ms, expansions=expansions, info=info,
                           message=msg)

    def _layer(self, problem: Problem, validity: Validity, prep: Any, reused: bool,
               layer: tuple[float, float, float], flat: bool, term: Termination,
               isolated: bool = False) -> tuple[PlanResult | None, str]:
        """Pose and solve one layer (a flight level, or the band): its result, or None and
        why the level cannot be entered (``"start: ..."`` or ``"goal: ..."``: a column
        inside the margin, no certified attach). ``isolated``: already in a child process
        (no second fork for crash-prone planners)."""
        q, why = self._pose(problem, validity, prep, reused, layer, flat, term.deadline)
        if q is None:
            return None, why
        res = validity.unreachable(q, self.result)
        if res is not None:
            return res, ""
        if self.ompl_class in _CRASH_PRONE and not isolated:
            return self._solve_isolated(q, validity, term), ""
        return self._solve(q, validity, term), ""

    def _level_workers(self, validity: Validity, layers: list[tuple[float, float, float]]
                       ) -> int:
        """How many processes solve the flight levels: the ``level_workers`` option, or
        (0, auto) one per core up to the levels' count under lattice validity (each level
        a city-scale solve), in a process that may fork safely (one thread, not a daemon);
        else 1 (in this process)."""
        import multiprocessing as mp
        import os
        import threading

        n = int(self.config["level_workers"])
        if len(layers) < 2 or self.ompl_class in _THREADED:
            return 1
        if n == 0:
            # a worker of a study (daemonic, threaded) already has its cores' work
            if validity.kind != "lattice" or threading.active_count() > 1 or \
                    mp.current_process().daemon:
                return 1
            n = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else \
                (os.cpu_count() or 1)
        return max(1, min(n, len(layers)))

    def _layers_parallel(self, problem: Problem, layer: Callable[..., Any],
                         layers: list[tuple[float, float, float]], deadline: float,
                         workers: int) -> dict[int, Any]:
        """Every layer's outcome, solved by ``workers`` forked processes (:mod:`.fork`); a
        layer whose process died without an answer (a crash inside OMPL) is a failed run."""
        from .fork import map_forked

        t0 = time.perf_counter()
        out = map_forked(lambda i: layer(i, True), len(layers), workers,
                         deadline - time.perf_counter() + 60.0)
        for i in range(len(layers)):
            if i not in out:
                out[i] = (self.result(
                    problem, FAILED, time_ms=(time.perf_counter() - t0) * 1e3,
                    info={"level_workers": workers},
                    message=f"the process solving the level at {layers[i][0]:g} m ended "
                    f"without a result (a crash inside OMPL's {self.ompl_class})"), "")
        return out

    def _pose(self, problem: Problem, validity: Validity, prep: Any, reused: bool,
              layer: tuple[float, float, float], flat: bool, deadline: float
              ) -> tuple[Posed | None, str]:
        """The query of one layer, or None and why (a column inside the margin)."""
        model = problem.clearance
        assert model is not None
        cruise, zlo, zhi = layer
        s0, g0, pre, post = self._endpoints(problem, cruise, zlo, zhi)
        for what, p, col in (("start", problem.start, pre), ("goal", problem.goal, post)):
            if col:
                e_c = float(model.excess_segments(np.asarray([col[0]]), np.asarray([col[1]]))[0])
                if e_c < 0:
                    return None, (
                        f"{what}: {what}'s vertical column at ({p[0]:g}, {p[1]:g}) up to "
                        f"{max(col[0][2], col[1][2]):g} m comes {-e_c:.3f} m inside the margin")
        base = {"problem": problem, "z_fixed": cruise, "s0": s0, "g0": g0, "pre": pre,
                "post": post, "model": model, "deadline": deadline, "t0": time.perf_counter(),
                "info": {"ompl_planner": self.ompl_class}}
        return validity.pose(base, prep, flat, zlo, zhi, reused)

    def _solve_isolated(self, q: Posed, validity: Validity, term: Termination) -> PlanResult:
        """:meth:`_solve` in a forked child (:func:`.fork.run_isolated`), so a crash inside
        OMPL becomes a failed run instead of killing the caller."""
        def solve() -> PlanResult:
            try:
                return self._solve(q, validity, term)
            except Exception as exc:  # reported, never raised across the fork
                return self.result(q.problem, FAILED,
                                   time_ms=(time.perf_counter() - q.t0) * 1e3,
                                   info=dict(q.info), message=f"{type(exc).__name__}: {exc}")

        from .fork import run_isolated

        result, why = run_isolated(solve, q.deadline - time.perf_counter() + 60.0)
        if result is not None:
            return result  # type: ignore[no-any-return]
        return self.result(q.problem, FAILED, time_ms=(time.perf_counter() - q.t0) * 1e3,
                           info=dict(q.info, crashed=why),
                           message=f"OMPL's {self.ompl_class} crashed ({why}); a known "
                           "upstream bug in ompl 2.0.1, the run is recorded as failed")

    # ------------------------------------------------------------------ solve
    def _solve(self, q: Posed, validity: Validity, term: Termination) -> PlanResult:
        """Set up OMPL under ``validity``, solve until ``term``, certify and repair the
        route."""
        import ompl.base as ob
        import ompl.geometric as og

        si, state, counts, keep = _space_information(q, validity)
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(state(q.start), state(q.goal))
        pdef.setOptimizationObjective(self._objective(ob, si, q))
        planner = getattr(og, self.ompl_class)(si)
        if self.config["range_m"] > 0 and hasattr(planner, "setRange"):
            planner.setRange(float(self.config["range_m"]))
        planner.setProblemDefinition(pdef)
        planner.setup()
        info = q.info
        # ``keep`` (the motion validator OMPL calls) lives until the repair below is done
        status, expansions = self._run(ob, si, planner, q, counts, term)
        if status != ob.PlannerStatus.EXACT_SOLUTION or not pdef.hasExactSolution():
            ms = (time.perf_counter() - q.t0) * 1e3
            if status == ob.PlannerStatus.INFEASIBLE:
                return self.result(q.problem, NO_PATH, time_ms=ms, expansions=expansions,
                                   info=info, message="OMPL proved the problem infeasible")
            why = (f"time budget {q.problem.time_budget_s:g} s"
                   if info["stopped_by"] == "time budget" else info["stopped_by"])
            return self.result(q.problem, TIMEOUT, time_ms=ms, expansions=expansions,
                               info=info, message=f"no exact solution within the {why} "
                               f"({info['ompl_status']})")
        pts = self._path(og, si, pdef, q, validity)
        t_cert = time.perf_counter()
        pts, repairs, ok = _certify_and_repair(pts, q.model, si, state, q.point, og, ob,
                                               q.deadline)
        del keep  # OMPL calls the validator no more
        info["certify_ms"] = (time.perf_counter() - t_cert) * 1e3
        info["repaired_segments"] = repairs
        route = np.vstack([np.array(q.pre[:1]).reshape(-1, 3), pts,
                           np.array(q.post[-1:]).reshape(-1, 3)])
        ms = (time.perf_counter() - q.t0) * 1e3
        excess = float(q.model.excess_segments(route[:-1], route[1:]).min()) \
            if len(route) > 1 else 0.0
        info["min_excess_m"] = excess
        if not ok or excess < 0:  # never return a route inside its margin as solved
            return self.result(q.problem, FAILED, time_ms=ms, expansions=expansions, info=info,
                               message="OMPL's route comes inside the margin between motion "
                               "checks and could not be repaired")
        return self.result(q.problem, SOLVED, waypoints=tuple(map(tuple, route)),
                           length_m=route_length(route), time_ms=ms, expansions=expansions,
                           info=info)

    def _objective(self, ob: Any, si: Any, q: Posed) -> Any:
        obj = ob.PathLengthOptimizationObjective(si)
        if not self.optimizing:
            # Any solution satisfies the objective, so roadmap planners (PRM) stop at the first.
            obj.setCostThreshold(ob.Cost(math.inf))
        elif self.config["cost_threshold_factor"] > 0:
            straight = float(np.linalg.norm((q.g0 - q.s0)[:q.dim]))
            obj.setCostThreshold(ob.Cost(self.config["cost_threshold_factor"] * straight))
        return obj

    def _run(self, ob: Any, si: Any, planner: Any, q: Posed, counts: list[int],
             term: Termination) -> tuple[Any, int | None]:
        """Solve until the termination's deadline, the work budget (``max_checks``, or the
        termination's, in validity checks) or its stop event; OMPL's status code and the
        graph size, with the counters in ``q.info``."""
        info = q.info
        budget = max(q.deadline - time.perf_counter(), 1e-3)
        max_checks = int(self.config["max_checks"])
        if term.max_work > 0:
            left = max(term.max_work - term.work, 1)
            max_checks = min(max_checks, left) if max_checks > 0 else left
        ptc = ob.timedPlannerTerminationCondition(budget)
        stop = term.stop
        if self.ompl_class not in _THREADED and (max_checks > 0 or stop is not None):
            def done() -> bool:
                return bool((max_checks > 0 and counts[0] >= max_checks)
                            or (stop is not None and stop.is_set()))

            ptc = ob.plannerOrTerminationCondition(ptc, ob.PlannerTerminationCondition(done))
        t_solve = time.perf_counter()
        status = planner.solve(ptc)
        solve_s = time.perf_counter() - t_solve
        term.count(counts[0])
        info["ompl_status"] = str(status)
        info["validity_checks"] = int(counts[0])
        info["exact_fallbacks"] = int(counts[1])
        if info.get("validity") == "lattice":
            info["motion_checks"] = int(counts[0])
        info["checks_per_s"] = counts[0] / solve_s if solve_s > 0 else None
        info["solve_ms"] = solve_s * 1e3
        # What ended the solve: only "work budget" and "planner" runs are reproducible.
        info["stopped_by"] = ("work budget" if max_checks and counts[0] >= max_checks else
                              "stop" if stop is not None and stop.is_set() else
                              "time budget" if solve_s >= 0.999 * budget else "planner")
        expansions: int | None = None
        if self.ompl_class not in _NO_PLANNER_DATA:
            pd = ob.PlannerData(si)
            planner.getPlannerData(pd)
            expansions = int(pd.numVertices()) or None  # 0: the planner exports no graph
        elif hasattr(planner, "numIterations"):
            info["iterations"] = int(planner.numIterations())
            info["batches"] = int(planner.numBatches())
        return status.getStatus(), expansions

    def _path(self, og: Any, si: Any, pdef: Any, q: Posed, validity: Validity) -> np.ndarray:
        """The solution as world points, simplified, refined by the validity, its ends
        exactly the hover points (OMPL's goal test has a tiny tolerance; lattice validity:
        this splices in the attach legs, checked exactly when attached and again after)."""
        info = q.info
        path = og.PathGeometric(pdef.getSolutionPath())
        info["raw_states"] = int(path.getStateCount())
        info["raw_length_m"] = float(path.length())
        if self.config["simplify"]:
            t_simp = time.perf_counter()
            og.PathSimplifier(si).simplifyMax(path)
            info["simplify_ms"] = (time.perf_counter() - t_simp) * 1e3
        pts = np.array([q.point(path.getState(i)) for i in range(path.getStateCount())])
        if self.config["simplify"]:
            pts = validity.refine(pts, q, info)
        if np.linalg.norm(pts[0] - q.s0) > 1e-9:
            pts = np.vstack([q.s0, pts])
        if np.linalg.norm(pts[-1] - q.g0) > 1e-9:
            pts = np.vstack([pts, q.g0])
        pts[0], pts[-1] = q.s0, q.g0
        return pts


def _space_information(q: Posed, validity: Validity
                       ) -> tuple[Any, Callable[[np.ndarray], Any], list[int], Any]:
    """OMPL's space of ``q`` with ``validity`` installed: the SpaceInformation, a maker of
    states from world points, the check counters and what must stay alive while OMPL
    solves."""
    import ompl.base as ob
    import ompl.util as ou

    # Seed before any OMPL object exists: the space's default projection (KPIECE) is random
    # too. OMPL ignores seed 0.
    ou.RNG.setSeed(int(q.problem.seed) % 2_147_483_646 + 1)
    dim = q.dim
    space = ob.RealVectorStateSpace(dim)
    bounds = ob.RealVectorBounds(dim)
    for i in range(dim):
        bounds.setLow(i, float(q.lo[i]))
        bounds.setHigh(i, float(q.hi[i]))
    space.setBounds(bounds)
    space.setLongestValidSegmentFraction(q.s_res / space.getMaximumExtent())
    si = ob.SpaceInformation(space)
    counts, keep = validity.install(ob, si, q)
    si.setup()

    def state(p: np.ndarray) -> Any:
        st = space.allocState()
        for i in range(dim):
            st[i] = float(p[i])
        return st

    return si, state, counts, (keep, space)


def _certify_and_repair(pts: np.ndarray, ex: ClearanceModel, si: Any,
                        state: Callable[[np.ndarray], Any], to_point: Callable[[Any], Any],
                        og: Any, ob: Any, deadline: float, rounds: int = 4
                        ) -> tuple[np.ndarray, int, bool]:
    """Check every segment exactly; replan offending ones locally with RRTConnect.
    ``state`` makes an OMPL state of a world point, ``to_point`` a world point of a state."""
    repairs = 0
    for _ in range(rounds):
        if len(pts) < 2:
            return pts, repairs, True
        e = ex.excess_segments(pts[:-1], pts[1:])
        bad = np.flatnonzero(e < 0)
        if len(bad) == 0:
            return pts, repairs, True
        k = int(bad[0])
        left = max(deadline - time.perf_counter(), 0.2)
        sub = _local_plan(pts[k], pts[k + 1], si, state, to_point, og, ob, min(left, 2.0))
        if sub is None:
            return pts, repairs, False
        pts = np.vstack([pts[:k], sub, pts[k + 2:]])
        repairs += 1
    e = ex.excess_segments(pts[:-1], pts[1:])
    return pts, repairs, bool(np.all(e >= 0))


def _local_plan(a: np.ndarray, b: np.ndarray, si: Any, state: Callable[[np.ndarray], Any],
                to_point: Callable[[Any], Any], og: Any, ob: Any,
                budget_s: float) -> np.ndarray | None:
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(state(a), state(b))
    pl = og.RRTConnect(si)
    pl.setProblemDefinition(pdef)
    pl.setup()
    st = pl.solve(ob.timedPlannerTerminationCondition(budget_s))
    if st.getStatus() != ob.PlannerStatus.EXACT_SOLUTION:
        return None
    path = og.PathGeometric(pdef.getSolutionPath())
    og.PathSimplifier(si).reduceVertices(path)
    return np.array([to_point(path.getState(i)) for i in range(path.getStateCount())])


def _make_class(ompl_name: str, optimizing: bool) -> type[OMPLPlanner]:
    threaded = ompl_name in _THREADED
    checks = (_MAX_CHECKS.get(ompl_name, OPTIMIZING_MAX_CHECKS)
              if optimizing and not threaded else 0)
    opts = (_COMMON_OPTIONS + (_max_checks_option(checks, threaded),)
            + (_OPT_OPTIONS if optimizing else ()))
    doc = (f"OMPL's {ompl_name} ({'optimising, ' if optimizing else ''}geometric) on each "
           "flight level (2D) or in an altitude band (3D); routes certified exactly.")
    specs = PlannerSpecs(deterministic=not threaded,
                         optimal="asymptotic" if optimizing else "none",
                         complete="probabilistic", airspaces=frozenset({"levels", "band"}),
                         needs_world=True)
    return type(ompl_name, (OMPLPlanner,), {
        "name": ompl_name.lower(), "ompl_class": ompl_name, "optimizing": optimizing,
        "specs": specs, "options": opts,
        "summary": doc, "__doc__": doc, "__module__": __name__,
    })


#: One class per wrapped OMPL planner, whether or not the installed ompl binds it.
_CLASSES: tuple[type[OMPLPlanner], ...] = tuple(
    _make_class(n, o) for n, o in OMPL_PLANNERS.items())
globals().update({c.__name__: c for c in _CLASSES})
