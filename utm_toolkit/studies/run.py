"""Running studies on the engine: :func:`run_study` (``utm sweep``) and
:func:`run_comparison_on_engine` (``utm compare --workers/--scheduler``)."""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..io.outputs import atomic_dir, atomic_path, atomic_write
from .engine import DEFAULT_CONNECT_TIMEOUT_S, Engine, EngineError
from .executor import Job, Outcome, execute
from .plan import (
    StudyPlan,
    Task,
    auto_batch,
    plan_planner_study,
    plan_traffic_study,
    planner_cells,
    scenario_name,
    traffic_cells,
)
from .spec import PlannerStudy, Study, TrafficStudy
from .store import LOGS, ResultStore, read_parts_of
from .tasks import (
    PlannerBatch,
    PlannerItem,
    TrafficBatch,
    TrafficItem,
    run_planner_batch,
    run_traffic_batch,
)

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from ..compare.results import ComparisonResult
    from ..compare.scenario import Scenario


@dataclass(frozen=True, eq=False)
class StudyResult:
    """The outcome of :func:`run_study`.

    ``results``, ``summary`` and ``wilcoxon`` are the final tables (None unless
    ``complete``); ``failures`` the lost attempts and failed tasks of the study so far
    (``failures.jsonl``).
    """

    study: Study
    plan: StudyPlan
    out_dir: Path
    complete: bool
    runs_total: int
    runs_done: int
    results: pd.DataFrame | None
    summary: pd.DataFrame | None
    wilcoxon: pd.DataFrame | None
    failures: tuple[dict[str, Any], ...]
    files: tuple[str, ...]
    engine: Mapping[str, Any]
    outcome: Outcome
    #: A resumed study that was already complete (its folder was left as it was).
    nothing_left: bool = False

    def comparison(self, cell: int = 0) -> ComparisonResult:
        """A planner study's cell as the ComparisonResult :func:`utm_toolkit.compare.compare`
        returns (tables, statistics and files of the compare module)."""
        from .tables import comparison, read_parts

        if not isinstance(self.study, PlannerStudy):
            raise InputError("comparison() is for planner studies")
        df = read_parts(read_parts_of(self.out_dir), "planners")
        return comparison(df[df["cell"] == cell], self.study.planners, self.study.runs,
                          self.study.seed, self.study.time_budget_s)


class _StoreSink:
    """Runs into the study's result store (journals as they arrive, parts per task)."""

    def __init__(self, store: ResultStore, plan: StudyPlan, tasks: Sequence[Task]) -> None:
        self.store = store
        self.plan = plan
        self.prior = {t.id: store.reopen_journal(t.id) for t in tasks}

    def skip(self, task: int) -> frozenset[int]:
        return frozenset(self.prior.get(task, {}))

    def on_row(self, task: int, out: dict[str, Any]) -> None:
        self.store.append(task, out)

    def on_task(self, task: int, rows: list[dict[str, Any]]) -> None:
        from .tables import part_table

        merged = dict(self.prior.get(task, {}))
        for r in rows:
            merged.setdefault(int(r["i"]), r)
        self.store.finish_task(task, part_table(self.plan, list(merged.values())))

    def on_failure(self, record: dict[str, Any]) -> None:
        self.store.record_failure(record)


def _planner_batch(study: PlannerStudy, plan: StudyPlan, t: Task) -> PlannerBatch:
    runs = [plan.runs[i] for i in t.runs]
    cell = plan.cells[runs[0].cell]
    items = tuple(PlannerItem(r.i, r.scenario_name, cell.pairs[r.scenario][0],
                              cell.pairs[r.scenario][1], r.run, r.seed) for r in runs)
    warm = (scenario_name(0), cell.pairs[0][0], cell.pairs[0][1], study.seed)
    return PlannerBatch(t.id, study.planners[runs[0].config], cell.margin_m, cell.regulation,
                        cell.airspace, study.time_budget_s, study.smooth, warm, items)


def _traffic_batch(study: TrafficStudy, plan: StudyPlan, t: Task) -> TrafficBatch:
    runs = [plan.runs[i] for i in t.runs]
    items = []
    for r in runs:
        cell = plan.cells[r.cell]
        s = study.strategies[r.strategy]
        items.append(TrafficItem(r.i, s.name, dict(s.options), s.label, cell.separation,
                                 cell.flights, r.run, r.seed, cell.constraints,
                                 cell.publish_shift_s))
    first = plan.cells[runs[0].cell]
    return TrafficBatch(t.id, first.margin_m, first.regulation, study.seed, study.demand,
                        study.max_delay_s, study.vehicle, study.cruise_speed_m_s,
                        study.resolution_m, tuple(items))


def run_study(study: PlannerStudy | TrafficStudy, out: str | os.PathLike[str], *,
              workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, progress: bool = False, figures: bool = True,
              connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
              engine: Engine | None = None, overwrite: bool = False) -> StudyResult:
    """Run a study on the engine into the folder ``out`` (see :mod:`.store` for its files).

    The folder is checked first (a new study needs an empty or missing one; ``resume``
    continues the interrupted run of the same study in it, every file it reads back
    validated; ``overwrite`` removes a study's files from it first), then the worlds are
    loaded and the pairs drawn, then the engine starts (``workers`` local processes, or the
    cluster at ``scheduler``; or the given ``engine``). Each run is journalled as it
    finishes; a task whose worker died is retried elsewhere; at the end the final tables and
    figures are written and the folder is marked complete. Resuming a complete study has
    nothing left to do: its tables are read back and its folder left as it is
    (``StudyResult.nothing_left``).

    Raises
    ------
    StudyFolderError
        ``out`` holds another study, or this one without ``resume`` (before any work).
    EngineError
        The scheduler is unreachable (within ``connect_timeout_s``) or the cluster lost its
        workers.
    UTMError
        A world that does not load, pairs that cannot be drawn, ...
    """
    store = ResultStore.open(out, study, resume, overwrite)
    outcome = Outcome()
    info: Mapping[str, Any] = {"workers": 0}
    try:
        sources = [w.load() for w in study.worlds]
        if isinstance(study, PlannerStudy):
            p_cells = planner_cells(study, sources)
            n_runs = sum(len(c.pairs) for c in p_cells) * len(study.planners) * study.runs
        else:
            t_cells = traffic_cells(study)
            n_runs = len(t_cells) * len(study.strategies) * study.runs

        def make_plan(batch: int) -> StudyPlan:
            if isinstance(study, PlannerStudy):
                return plan_planner_study(study, p_cells, batch)
            return plan_traffic_study(study, t_cells, batch)

        # The interrupted run's batching (or the study's own) plans without the engine: a
        # resumed study with nothing left to run does not start one.
        known = store.batch or study.batch
        plan = make_plan(known) if known else None
        if plan is not None and all(store.task_done(t.id) for t in plan.tasks):
            store.start(study, plan, info)  # a complete study is only checked
        else:
            with _engine(engine, workers, scheduler, connect_timeout_s,
                         store.path / LOGS) as eng:
                if plan is None:
                    plan = make_plan(auto_batch(study.kind, n_runs, eng.n_workers))
                store.start(study, plan, eng.describe())
                outcome = _execute_study(study, plan, store, sources, eng, n_runs, progress)
                info = eng.describe()
    finally:
        store.close(tasks_done=len(store.parts()))
        store.discard_unstarted()
    complete = all(store.task_done(t.id) for t in plan.tasks)
    results = summary = tests = None
    files: list[str] = []
    if store.complete:  # resumed with nothing left to do: read, not rewritten
        results, summary, tests, _ = _final_tables(store, study, plan)
        files = [f for f in store.manifest.get("files", []) if f != "study.json"]
    elif complete:
        results, summary, tests, files = _write_final(store, study, plan, figures)
        store.mark_complete(files)
    done = sum(len(t.runs) for t in plan.tasks if store.task_done(t.id))
    return StudyResult(study, plan, store.path, complete, n_runs, done, results, summary,
                       tests, tuple(store.failures()), tuple(files), info, outcome,
                       store.complete)


def _execute_study(study: Study, plan: StudyPlan, store: ResultStore, sources: Sequence[Any],
                   eng: Engine, n_runs: int, progress: bool) -> Outcome:
    """Ship the worlds the unfinished tasks need and run those tasks into the store."""
    todo = [t for t in plan.tasks if not store.task_done(t.id)]
    sink = _StoreSink(store, plan, todo)
    done_runs = n_runs - sum(len(t.runs) - len(sink.prior[t.id]) for t in todo)
    planners = isinstance(study, PlannerStudy)
    shipped = {w: (eng.ship(sources[w].world), eng.ship(sources[w].grid) if planners else None)
               for w in sorted({t.world for t in todo})}
    jobs = []
    for t in todo:
        if isinstance(study, PlannerStudy):
            fn: Callable[..., Any] = run_planner_batch
            b: Any = _planner_batch(study, plan, t)
        else:
            assert isinstance(study, TrafficStudy)
            fn, b = run_traffic_batch, _traffic_batch(study, plan, t)
        jobs.append(Job(t.id, fn, b, *shipped[t.world], len(t.runs)))
    return execute(eng, jobs, sink, total_runs=n_runs, done_runs=done_runs,
                   progress=progress, desc=study.name)


class _Shared:
    """An engine given by the caller: used, not closed."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine

    def __enter__(self) -> Engine:
        return self.engine

    def __exit__(self, *exc: object) -> None:
        pass


def _engine(engine: Engine | None, workers: int | None, scheduler: str | None,
            timeout: float, log_dir: Path | None) -> Any:
    if engine is not None:
        return _Shared(engine)
    return Engine(workers, scheduler, connect_timeout_s=timeout, log_dir=log_dir)


def _final_tables(store: ResultStore, study: Study, plan: StudyPlan
                  ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame]:
    """``(rows, results, summary, wilcoxon)`` from the finished tasks' parts."""
    from . import tables as tb

    df = tb.read_parts(store.parts(), plan.kind)
    if isinstance(study, PlannerStudy):
        labels = [c.label for c in study.planners]
        return (tb.planner_results(df), *tb.planner_tables(df, plan, labels), df)
    assert isinstance(study, TrafficStudy)
    labels = [s.label for s in study.strategies]
    return (tb.traffic_results(df), *tb.traffic_tables(df, plan, labels), df)


def _write_final(store: ResultStore, study: Study, plan: StudyPlan, figures: bool
                 ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, list[str]]:
    """The final tables and figures, each file written atomically."""
    from . import tables as tb

    results, summary, tests, df = _final_tables(store, study, plan)
    out = store.path
    files = ["results.parquet", "results.csv", "summary.csv", "wilcoxon.csv"]
    if isinstance(study, PlannerStudy):
        labels = [c.label for c in study.planners]
        atomic_write(out / "routes.jsonl", tb.routes_lines(df), "routes.jsonl")
        files.append("routes.jsonl")
        draw: Callable[[Path], Any] = lambda d: tb.planner_figures(df, plan, labels, d)  # noqa: E731
    else:
        assert isinstance(study, TrafficStudy)
        labels = [s.label for s in study.strategies]
        draw = lambda d: tb.traffic_figures(df, plan, labels, d)  # noqa: E731
    for name, table in (("results.parquet", results), ("results.csv", results),
                        ("summary.csv", summary), ("wilcoxon.csv", tests)):
        with atomic_path(out / name, name) as tmp:
            if name.endswith(".parquet"):
                table.to_parquet(tmp, index=False)
            else:
                table.to_csv(tmp, index=False)
    if figures:
        atomic_dir(out / "figures", draw, "figures")
        files.append("figures")
    return results, summary, tests, files


# ----------------------------------------------------------------------------- compare
class _HookSink:
    """Runs of a comparison: handed to ``on_run`` as they arrive, kept for the result."""

    def __init__(self, skip: Mapping[int, frozenset[int]],
                 on_run: Callable[[dict[str, Any]], None] | None) -> None:
        self._skip = skip
        self.on_run = on_run
        self.rows: dict[int, dict[str, Any]] = {}

    def skip(self, task: int) -> frozenset[int]:
        return self._skip.get(task, frozenset())

    def on_row(self, task: int, out: dict[str, Any]) -> None:
        self.rows[int(out["i"])] = out
        if self.on_run is not None:
            self.on_run(dict(out["line"]))

    def on_task(self, task: int, rows: list[dict[str, Any]]) -> None:
        pass

    def on_failure(self, record: dict[str, Any]) -> None:
        pass


Key = tuple[str, str, int]


def run_comparison_on_engine(
    scenarios: Sequence[Scenario], planners: Sequence[Any], runs: int = 1, seed: int = 0, *,
    smooth: bool = True, workers: int | None = None, scheduler: str | None = None,
    progress: bool = False, warmup: bool = True,
    done: Mapping[Key, Mapping[str, Any]] | None = None,
    on_run: Callable[[dict[str, Any]], None] | None = None,
    batch: int | None = None, engine: Engine | None = None,
    connect_timeout_s: float = DEFAULT_CONNECT_TIMEOUT_S,
) -> ComparisonResult:
    """:func:`utm_toolkit.compare.compare` on the engine: the same runs (pair, planner
    configuration, run with seed ``seed + run``), each made by the same per-run step on a
    worker, the same :class:`~utm_toolkit.compare.ComparisonResult` (rows in compare's
    order; for deterministic planners equal to compare's but for the times).

    Parameters
    ----------
    scenarios, planners, runs, seed, smooth, progress, warmup
        As :func:`~utm_toolkit.compare.compare` (a planner's exception is a ``failed``
        row).
    workers, scheduler, connect_timeout_s, engine
        The engine (see :class:`.engine.Engine`); a given ``engine`` is used, not closed.
    done
        Runs already finished (a resumed comparison), by ``(scenario, config, run)``: their
        routes.jsonl lines; they are not run again and their rows are read from the lines.
    on_run
        Called in this process with each newly finished run's routes.jsonl line as it
        arrives (not in table order), e.g. a run log's ``record``.
    batch
        Runs per task (default: from the number of runs and workers).

    Raises
    ------
    InputError / UnknownNameError
        Bad planners, options, runs or scenario names (before the engine starts).
    EngineError
        The engine did not start, or a task failed after its retries (the runs finished
        before were handed to ``on_run``; a resumed comparison skips them).
    """
    from ..compare.results import ComparisonResult, RunRecord
    from ..compare.run import check_comparison

    chk = check_comparison(scenarios, planners, runs, seed)
    scenarios, configs, runs, seed = list(chk.scenarios), chk.configs, chk.runs, chk.seed
    done = dict(done or {})
    # Runs in compare's order; tasks group runs of one world, problem settings and
    # configuration (one planner instance per task).
    order: list[tuple[int, int, int]] = []  # (scenario, config, run) by run index
    groups: dict[tuple[Any, ...], list[int]] = {}
    for si, sc in enumerate(scenarios):
        for ci, c in enumerate(configs):
            for r in range(runs):
                i = len(order)
                order.append((si, ci, r))
                if (sc.name, c.label, r) in done:
                    continue
                key = (id(sc.world), id(sc.grid), sc.margin_m, str(sc.regulation),
                       str(sc.airspace), sc.time_budget_s, ci)
                groups.setdefault(key, []).append(i)
    t0 = time.perf_counter()
    sink = _HookSink({}, on_run)
    n_todo = sum(len(v) for v in groups.values())
    if n_todo:
        with _engine(engine, workers, scheduler, connect_timeout_s, None) as eng:
            b = batch or auto_batch("planners", n_todo, eng.n_workers)
            shipped: dict[tuple[int, int], tuple[Any, Any]] = {}
            jobs: list[Job] = []
            for key, idx in groups.items():
                first = scenarios[order[idx[0]][0]]
                wk = (id(first.world), id(first.grid))
                if wk not in shipped:
                    shipped[wk] = (eng.ship(first.world), eng.ship(first.grid))
                cfg = configs[key[-1]]
                warm = (first.name, first.start, first.goal, seed) if warmup else None
                for j in range(0, len(idx), b):
                    chunk = idx[j:j + b]
                    items = tuple(PlannerItem(i, scenarios[order[i][0]].name,
                                              scenarios[order[i][0]].start,
                                              scenarios[order[i][0]].goal, order[i][2],
                                              seed + order[i][2]) for i in chunk)
                    pb = PlannerBatch(len(jobs), cfg, first.margin_m,
                                      _regulation(first.regulation), str(first.airspace),
                                      first.time_budget_s, smooth, warm, items)
                    jobs.append(Job(pb.task, run_planner_batch, pb, *shipped[wk], len(chunk)))
            outcome = execute(eng, jobs, sink, total_runs=len(order),
                              done_runs=len(order) - n_todo, progress=progress,
                              desc="compare")
        if outcome.failed_tasks:
            f = outcome.failed_tasks[0]
            raise EngineError(f"{len(outcome.failed_tasks)} of {len(jobs)} tasks failed "
                              f"(task {f['task']}: {f['error']}); the runs finished before "
                              "are kept")
    rows, routes = [], []
    for i, (si, ci, r) in enumerate(order):
        key3 = (scenarios[si].name, configs[ci].label, r)
        line = dict(done[key3]) if key3 in done else dict(sink.rows[i]["line"])
        rows.append(RunRecord.from_line(line))
        routes.append(line)
    return ComparisonResult(
        rows=tuple(rows), configs=tuple(configs), scenarios=tuple(s.name for s in scenarios),
        runs=runs, seed=seed, total_time_s=time.perf_counter() - t0,
        time_limit_s=max(s.time_budget_s for s in scenarios), routes=tuple(routes))


def _regulation(reg: Any) -> str | None:
    """A scenario's regulation as the workers rebuild it (a name or file, or a resolved
    profile's name)."""
    if reg is None or isinstance(reg, str):
        return reg
    raise InputError(f"regulation {reg!r}: the engine takes regulation profiles by name or "
                     "file, not as objects")
