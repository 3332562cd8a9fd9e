"""What a worker runs: a batch of planner runs or traffic runs, each sent back as it finishes.

A batch function takes its world (shipped to the worker once, see :mod:`.engine`), the
task's spec and ``emit``, called with each finished run's row at once (the engine turns it
into a Dask event the study's process appends to its journal: a run is durable as soon as it
is finished, not when its task is). The batch also returns all its rows, so a task's result
is complete even if an event was late.

A planner run is compare's run step itself (:func:`utm_toolkit.compare.run.run_one`: the
planner's ``plan(problem)`` then :func:`utm_toolkit.planners.run.finish`, a planner's
exception recorded as a ``failed`` run, an interruption re-raised), one planner instance per
configuration per task, the first pair planned once untimed per worker (compare's warm-up);
what it sends back is the run's line, from which the row is read
(:meth:`~utm_toolkit.compare.results.RunRecord.from_line`).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..io.limits import MAX_REPETITIONS, MAX_SEED, MAX_SUMMED
from ..io.schema import Int, Num, Obj, Opt, Str

Emit = Callable[[dict[str, Any]], None]
Point3 = tuple[float, float, float]

#: Scalar traffic metrics (``TrafficResult.metrics``) kept as columns of a traffic study.
TRAFFIC_METRICS = (
    "flights_requested", "flights_accepted", "flights_rejected", "conflict_pairs",
    "los_events", "min_separation_m", "delay_mean_s", "delay_p95_s", "delay_max_s",
    "ground_delay_mean_s", "hover_mean_s", "flights_with_hover", "extra_distance_mean_m",
    "extra_distance_max_m", "throughput_per_h", "unmanaged_conflict_pairs",
    "unmanaged_los_events", "intent_conflict_pairs", "planning_time_s",
    "planning_time_per_flight_ms", "total_time_s", "network_peak_load_max",
    "network_edges_over_capacity",
    "constraint_intrusions",
    "flights_affected", "flights_replanned", "flights_diverted",
    "flights_rejected_by_constraint", "replanning_time_max_s",
)
#: Of those, the integer counts (the others are floats, null when the metric is undefined).
TRAFFIC_COUNTS = ("flights_requested", "flights_accepted", "flights_rejected",
                  "conflict_pairs", "los_events", "flights_with_hover",
                  "unmanaged_conflict_pairs", "unmanaged_los_events", "intent_conflict_pairs",
                  "network_edges_over_capacity",
                  "constraint_intrusions", "flights_affected", "flights_replanned",
                  "flights_diverted", "flights_rejected_by_constraint")
#: The shape of a traffic run's row (a task's journal line holds it), checked before any
#: field is read back.
TRAFFIC_ROW = Obj(
    {"strategy": Str(), "config": Str(), "options": Str(), "run": Int(0, MAX_REPETITIONS),
     "seed": Int(0, MAX_SEED), "status": Str(("ok", "failed")), "message": Str(),
     "metrics_json": Str(), "acceptance_rate": Opt(Num(0.0, 1.0)),
     **{k: Opt(Int(0, 2**63 - 1)) if k in TRAFFIC_COUNTS else Opt(Num(-MAX_SUMMED, MAX_SUMMED))
        for k in TRAFFIC_METRICS}})


# ----------------------------------------------------------------------------- planners
@dataclass(frozen=True)
class PlannerItem:
    """One run of a planner task."""

    i: int  # the run's index in the study plan
    scenario: str
    start: Point3
    goal: Point3
    run: int
    seed: int


@dataclass(frozen=True)
class PlannerBatch:
    """A planner task: one configuration, one cell, some (pair, run) items."""

    task: int
    config: Any  # compare.PlannerConfig (its class travels with it when unregistered)
    margin_m: float
    regulation: str | None
    airspace: str
    time_budget_s: float
    smooth: bool
    warm: tuple[str, Point3, Point3, int] | None  # (name, start, goal, seed) of compare's warm-up
    items: tuple[PlannerItem, ...]


def run_planner_batch(batch: PlannerBatch, world: Any, grid: Any, emit: Emit,
                      skip: frozenset[int] = frozenset()) -> list[dict[str, Any]]:
    """Run a planner task's items (those not in ``skip``) with compare's run step
    (:func:`~utm_toolkit.compare.run.run_one`); returns ``{"i", "line": the run's
    routes.jsonl object}`` for each, also ``emit``-ted as soon as it is finished."""
    import contextlib

    from ..compare.run import run_one
    from ..compare.scenario import Scenario
    from ..geometry.derived import derived

    cfg = batch.config
    instance = cfg.make()

    def scenario(name: str, start: Point3, goal: Point3) -> Scenario:
        return Scenario(name, start, goal, grid=grid, world=world, margin_m=batch.margin_m,
                        regulation=batch.regulation, time_budget_s=batch.time_budget_s,
                        airspace=batch.airspace)

    if batch.warm is not None:
        # compare() plans its first pair once per configuration before timing; here once
        # per worker (the key lives on the world the worker holds, like its rasters).
        name, s, g, seed = batch.warm
        key = (cfg.label, batch.margin_m, batch.regulation, batch.airspace, name, seed)

        def warm() -> bool:
            # A failure here shows up again in the timed runs, where it is recorded.
            with contextlib.suppress(Exception):
                instance.plan(scenario(name, s, g).problem(seed))
            return True

        derived(world if world is not None else grid, "studies.warmup", key, warm)
    rows = []
    for it in batch.items:
        if it.i in skip:
            continue
        _, line = run_one(instance, cfg, scenario(it.scenario, it.start, it.goal), it.run,
                          it.seed, batch.smooth)
        out = {"i": it.i, "line": line}  # plain JSON types: it travels as a msgpack event
        emit(out)
        rows.append(out)
    return rows


# ----------------------------------------------------------------------------- traffic
@dataclass(frozen=True)
class TrafficItem:
    """One run of a traffic task."""

    i: int
    strategy: str
    options: Mapping[str, Any]
    label: str
    separation: tuple[float, float]
    flights: int
    run: int
    seed: int
    constraints: str | None = None
    publish_shift_s: float = 0.0


@dataclass(frozen=True)
class TrafficBatch:
    """A traffic task: runs on one world with one margin and regulation (one traffic
    lattice)."""

    task: int
    margin_m: float
    regulation: str | None
    base_seed: int  # vertiports are placed with it, the same network for every run
    demand: Any  # spec.DemandSpec
    max_delay_s: float
    vehicle: str
    cruise_speed_m_s: float | None
    resolution_m: float
    items: tuple[TrafficItem, ...]


def _vertiports(world: Any, b: TrafficBatch) -> Any:
    from ..geometry.derived import derived

    def build() -> Any:
        from ..traffic.demand import place_vertiports, read_vertiports
        from ..traffic.lattice import build_lattice

        if isinstance(b.demand.vertiports, str):
            return read_vertiports(b.demand.vertiports)
        lattice = build_lattice(world, b.margin_m, b.resolution_m, regulation=b.regulation)
        return place_vertiports(lattice, int(b.demand.vertiports), b.base_seed,
                                b.demand.vertiport_spacing_m)

    key = (b.margin_m, b.regulation, b.resolution_m, b.demand.vertiports,
           b.demand.vertiport_spacing_m, b.base_seed)
    return derived(world, "studies.vertiports", key, build)


def _constraints(world: Any, it: TrafficItem) -> Any:
    """The run's constraints placed in ``world``, each publication shifted (None)."""
    if it.constraints is None:
        return None
    import dataclasses

    from ..geometry.constraints import read_constraints

    cs = read_constraints(it.constraints, world=world)
    if it.publish_shift_s:
        cs = dataclasses.replace(cs, constraints=tuple(
            dataclasses.replace(c, published_s=c.published_s + it.publish_shift_s)
            for c in cs.constraints))
    return cs


def run_traffic(world: Any, b: TrafficBatch, it: TrafficItem) -> dict[str, Any]:
    """One traffic run: the demand of ``it.flights`` flights (seed ``it.seed``) planned with
    the strategy; its row (metrics as columns, the whole metrics object as JSON)."""
    from ..traffic.core import _jsonable, plan_traffic
    from ..traffic.demand import generate_demand

    row: dict[str, Any] = {"strategy": it.strategy, "config": it.label,
                           "options": json.dumps(dict(it.options), sort_keys=True, default=str),
                           "run": it.run, "seed": it.seed, "status": "ok", "message": ""}
    t0 = time.perf_counter()
    try:
        ports = _vertiports(world, b)
        demand = generate_demand(ports, it.flights, b.demand.window_s, it.seed,
                                 b.demand.arrivals, dict(b.demand.priorities))
        res = plan_traffic(world, demand, it.strategy, it.separation, margin_m=b.margin_m,
                           max_delay_s=b.max_delay_s, vehicle=b.vehicle,
                           cruise_speed_m_s=b.cruise_speed_m_s, resolution_m=b.resolution_m,
                           strategy_options=dict(it.options), regulation=b.regulation,
                           constraints=_constraints(world, it))
        metrics = _jsonable(res.metrics)
    except Exception as exc:  # a strategy's failure is data, like a planner's
        first = str(exc).splitlines()[0] if str(exc) else ""
        metrics = {"total_time_s": time.perf_counter() - t0}
        row.update(status="failed", message=f"{type(exc).__name__}: {first}")
    for k in TRAFFIC_METRICS:  # null for an undefined metric: rows are finite JSON
        v = metrics.get(k)
        if k in TRAFFIC_COUNTS:
            row[k] = None if v is None else int(v)
        else:
            row[k] = None if v is None or not math.isfinite(v) else float(v)
    req = row["flights_requested"]
    row["acceptance_rate"] = (row["flights_accepted"] / req) if req else None
    row["metrics_json"] = json.dumps(metrics, sort_keys=True, allow_nan=False)
    return row


def run_traffic_batch(batch: TrafficBatch, world: Any, grid: Any, emit: Emit,
                      skip: frozenset[int] = frozenset()) -> list[dict[str, Any]]:
    """Run a traffic task's items (those not in ``skip``); rows ``{"i", "row"}``."""
    rows = []
    for it in batch.items:
        if it.i in skip:
            continue
        out = {"i": it.i, "row": run_traffic(world, batch, it)}
        emit(out)
        rows.append(out)
    return rows


# ----------------------------------------------------------------------------- on a worker
def dask_task(fn: Callable[..., list[dict[str, Any]]], batch: Any, world: Any, grid: Any,
              topic: str, skip: Sequence[int] = ()) -> dict[str, Any]:
    """The function the engine submits: announce the attempt, run the batch with each row
    sent as a Dask event on ``topic``, return every row and who ran them."""
    import secrets

    from distributed import get_worker

    worker = get_worker()
    attempt = secrets.token_hex(6)
    who = {"task": batch.task, "attempt": attempt, "worker": worker.address,
           "pid": os.getpid()}
    worker.log_event(topic, dict(who, kind="start"))

    def emit(out: dict[str, Any]) -> None:
        worker.log_event(topic, dict(out, kind="run", task=batch.task, attempt=attempt))

    t0 = time.perf_counter()
    rows = fn(batch, world, grid, emit, frozenset(skip))
    return dict(who, rows=rows, elapsed_s=time.perf_counter() - t0)
