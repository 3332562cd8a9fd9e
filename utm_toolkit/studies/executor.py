"""The study's process side of the engine: submit tasks, take in each run as it finishes,
notice lost attempts and failed tasks, show progress.

Every task announces each attempt (``start``) and each finished run (``run``) as Dask
events on one topic; the process subscribes to it and hands each run, the first time it
arrives, to a :class:`Sink` (the result store appends it to the task's journal at once).
A second ``start`` of one task means the worker of the first died mid-task and Dask retried
it on another (up to ``allowed-failures`` times): that lost attempt is recorded. A retried
task runs again the runs its lost attempt had finished; only the first result of each run
is kept, so nothing counts twice.
"""

from __future__ import annotations

import json
import queue
import secrets
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from .engine import Engine, EngineError

#: An external cluster without any worker for this long (s) stops the study (a local
#: cluster's nannies restart dead workers within seconds).
NO_WORKERS_S = 30.0


class Sink(Protocol):
    """Where the runs of a study go."""

    def skip(self, task: int) -> frozenset[int]:
        """Runs of ``task`` already finished (a resumed study), not to run again."""
        ...

    def on_row(self, task: int, out: dict[str, Any]) -> None:
        """A run's first arrival (``{"i", "row", ...}``)."""
        ...

    def on_task(self, task: int, rows: list[dict[str, Any]]) -> None:
        """``task`` finished; ``rows`` are all the runs this execution got for it."""
        ...

    def on_failure(self, record: dict[str, Any]) -> None:
        """A lost attempt or a failed task."""
        ...


@dataclass(frozen=True)
class Job:
    """A task to submit: the batch function, its batch, the shipped world and grid."""

    task: int
    fn: Callable[..., Any]
    batch: Any
    world: Any
    grid: Any
    n_runs: int


@dataclass
class Outcome:
    """What an execution did."""

    tasks_done: int = 0
    runs_new: int = 0
    runs_failed: int = 0
    lost_attempts: list[dict[str, Any]] = field(default_factory=list)
    failed_tasks: list[dict[str, Any]] = field(default_factory=list)
    elapsed_s: float = 0.0


def execute(engine: Engine, jobs: Sequence[Job], sink: Sink, *, total_runs: int,
            done_runs: int = 0, progress: bool = False, desc: str = "study") -> Outcome:
    """Run ``jobs`` on the engine's cluster, feeding ``sink``; returns when every task has
    finished or failed (a failed task is recorded, the others go on).

    Raises
    ------
    EngineError
        An external cluster that has had no worker for :data:`NO_WORKERS_S`.
    """
    from distributed import KilledWorker

    from .tasks import dask_task

    client = engine.client
    topic = f"utm-study-{secrets.token_hex(6)}"
    inbox: queue.SimpleQueue[tuple[str, Any]] = queue.SimpleQueue()
    client.subscribe_topic(topic, lambda ev: inbox.put(("event", ev[1])))
    out = Outcome()
    arrived: dict[int, dict[int, dict[str, Any]]] = {j.task: {} for j in jobs}
    by_attempt: dict[str, int] = {}  # runs each attempt delivered first
    worker_of: dict[str, str] = {}  # attempt -> the worker running it
    attempts: dict[int, list[dict[str, Any]]] = {}
    by_key: dict[str, tuple[Job, Any]] = {}
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total_runs, initial=done_runs, unit="run", desc=desc,
                   file=sys.stderr, smoothing=0.05)
    t0 = time.perf_counter()

    def take(task: int, row: dict[str, Any], attempt: str) -> None:
        got = arrived[task]
        i = int(row["i"])
        if i in got:
            return
        row["worker"] = worker_of.get(attempt)  # provenance, kept in the journal
        got[i] = row
        by_attempt[attempt] = by_attempt.get(attempt, 0) + 1
        sink.on_row(task, row)
        out.runs_new += 1
        if str((row.get("line") or row.get("row") or {}).get("status")) == "failed":
            out.runs_failed += 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(failed=out.runs_failed, retried=len(out.lost_attempts),
                            refresh=False)

    def event(msg: dict[str, Any]) -> None:
        task = int(msg["task"])
        if task not in arrived:
            return
        if msg["kind"] == "start":
            seen = attempts.setdefault(task, [])
            if seen:
                prev = seen[-1]
                rec = {"kind": "lost_attempt", "task": task, "worker": prev["worker"],
                       "pid": prev["pid"], "retried_on": msg["worker"],
                       "runs_finished": by_attempt.get(prev["attempt"], 0)}
                out.lost_attempts.append(rec)
                sink.on_failure(rec)
            seen.append(msg)
            worker_of[msg["attempt"]] = msg["worker"]
        elif msg["kind"] == "run":
            # msgpack gives lists back as tuples: the JSON types the task returns instead
            row = json.loads(json.dumps({k: v for k, v in msg.items()
                                         if k not in ("kind", "task", "attempt")}))
            take(task, row, msg["attempt"])

    def finished(fut: Any) -> None:
        job, _ = by_key.pop(fut.key)
        if fut.status in ("lost", "pending"):
            # It finished, but its result was lost with its worker before it was read here
            # (the worker died on its next task): Dask computes it again, since this client
            # still holds the future; wait for that. Its runs already taken are not taken
            # twice.
            by_key[fut.key] = (job, fut)
            fut.add_done_callback(lambda f: inbox.put(("done", f)))
            return
        if fut.status == "finished":
            res = fut.result()
            worker_of.setdefault(res["attempt"], res["worker"])
            for row in res["rows"]:
                take(job.task, row, res["attempt"])
            sink.on_task(job.task, list(arrived[job.task].values()))
            out.tasks_done += 1
            return
        exc = fut.exception() if fut.status == "error" else None
        if isinstance(exc, KilledWorker):
            why = (f"its worker died {engine.allowed_failures + 1} times while running it "
                   "(Dask KilledWorker)")
        elif exc is not None:
            first = str(exc).splitlines()[0] if str(exc) else ""
            why = f"{type(exc).__name__}: {first}"
        else:
            why = f"the task was {fut.status}"
        rec = {"kind": "task_failed", "task": job.task, "error": why,
               "runs_finished": len(arrived[job.task])}
        out.failed_tasks.append(rec)
        sink.on_failure(rec)

    futures = []
    try:
        for j in jobs:
            fut = client.submit(dask_task, j.fn, j.batch, j.world, j.grid, topic,
                                sorted(sink.skip(j.task)), key=f"{topic}-task-{j.task}",
                                pure=False)
            by_key[fut.key] = (j, fut)
            fut.add_done_callback(lambda f: inbox.put(("done", f)))
            futures.append(fut)
        futures.clear()  # by_key holds them until they are handled, then lets them go
        idle_since: float | None = None
        while by_key:
            try:
                kind, obj = inbox.get(timeout=1.0)
            except queue.Empty:
                if engine.local:
                    continue
                if engine.n_workers == 0:
                    idle_since = idle_since or time.monotonic()
                    if time.monotonic() - idle_since > NO_WORKERS_S:
                        raise EngineError(
                            f"the cluster at {engine.scheduler} has had no workers for "
                            f"{NO_WORKERS_S:g} s; the study stopped (--resume continues it)"
                            ) from None
                else:
                    idle_since = None
                continue
            if kind == "event":
                event(obj)
            elif obj.key in by_key:
                # Runs announced before the completion are taken in first.
                while True:
                    try:
                        k2, o2 = inbox.get_nowait()
                    except queue.Empty:
                        break
                    if k2 == "event":
                        event(o2)
                    else:
                        inbox.put((k2, o2))
                        break
                finished(obj)
    finally:
        for _, fut in list(by_key.values()):
            fut.cancel()
        by_key.clear()
        client.unsubscribe_topic(topic)
        if bar is not None:
            bar.close()
        out.elapsed_s = time.perf_counter() - t0
    return out
