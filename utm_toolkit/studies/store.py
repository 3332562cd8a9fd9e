"""A study's output folder: durable as it runs, resumable, never mixed with another study;
the journalled folder of :mod:`utm_toolkit.io.journal` with a study's files.

Layout::

    OUT/
      study.json        manifest: format, study name, kind, fingerprint, the study's spec,
                        the plan (digest, runs, tasks, batch), created/updated, "complete";
                        written (atomically) before any run, rewritten last with
                        "complete": true once every final file below is in place
      study.yaml        the study file as given
      runs/             the Parquet dataset of finished runs, partitioned by task:
        task=000042/part-0.parquet      all of task 42's runs (written atomically)
        task=000042/_journal.jsonl      while task 42 runs: one line per finished run,
                                        appended and flushed as each run arrives
      failures.jsonl    lost task attempts (a worker died mid-task) and failed tasks
      logs/             engine.log and each local worker's stderr
      results.parquet, results.csv, summary.csv, wilcoxon.csv, routes.jsonl, figures/
                        the final tables (written atomically once every task is done)

A run is durable when its journal line is written (flushed at once, so it survives the
study's process being killed; synced every :data:`~utm_toolkit.io.journal.SYNC_EVERY_S` for
power loss); a task is folded into its Parquet part when it finishes. ``--resume`` skips
tasks with a part and, inside the others, the runs their journal holds, so nothing is run
twice in the tables and nothing finished is lost; before that, every file it reads back (the
manifest, each journal line, each part, ``failures.jsonl``) is checked, and a folder that
does not validate is refused in one line, unchanged. Files starting with ``_`` or ``.`` are
ignored by Parquet dataset readers (``pandas.read_parquet(OUT / "runs")`` reads the finished
runs, with a ``task`` column).
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from ..compare.results import RUN_LINE
from ..errors import InputError
from ..io.inputs import read_text
from ..io.journal import FolderKind, JournalledFolder, now, read_journal, rewrite_journal
from ..io.journal import spec_difference as _difference
from ..io.limits import MAX_STUDY_RUNS
from ..io.outputs import atomic_path, atomic_write
from ..io.schema import Int, Map, Obj, Opt, Str
from .spec import FORMAT, KINDS
from .tasks import TRAFFIC_ROW

MANIFEST = "study.json"
STUDY_COPY = "study.yaml"
RUNS = "runs"
FAILURES = "failures.jsonl"
LOGS = "logs"
JOURNAL = "_journal.jsonl"
PART = "part-0.parquet"
_TASK_DIR = re.compile(r"task=(\d{6,9})")


class StudyFolderError(InputError):
    """An ``--out`` folder that cannot hold this study (another study's, not empty, ...)."""


#: The study's journalled folder.
KIND = FolderKind(
    "study", MANIFEST, FORMAT,
    {MANIFEST: "file", STUDY_COPY: "file", RUNS: "dir", FAILURES: "file", LOGS: "dir",
     "results.parquet": "file", "results.csv": "file", "summary.csv": "file",
     "wilcoxon.csv": "file", "routes.jsonl": "file", "figures": "dir"},
    Obj({"study": Str(), "kind": Str(KINDS), "fingerprint": Str(max_chars=200),
         "spec": Map(),
         "plan": Obj({"digest": Str(max_chars=200), "batch": Int(1, MAX_STUDY_RUNS),
                      "runs": Int(0, MAX_STUDY_RUNS), "tasks": Int(0, MAX_STUDY_RUNS)})},
        optional={"engine": Map(), "tasks_done": Opt(Int(0, MAX_STUDY_RUNS))}),
    StudyFolderError)

#: A line of a task's journal, by kind of study.
JOURNAL_LINE = {
    "planners": Obj({"i": Int(0, MAX_STUDY_RUNS), "line": RUN_LINE},
                    optional={"worker": Opt(Str())}),
    "traffic": Obj({"i": Int(0, MAX_STUDY_RUNS), "row": TRAFFIC_ROW},
                   optional={"worker": Opt(Str())}),
}
FAILURE_LINE = Obj({"kind": Str(), "task": Int(0, MAX_STUDY_RUNS)})


def read_task_journal(path: Path, kind: str) -> dict[int, dict[str, Any]]:
    """The runs a task's journal holds, by run index (the first arrival of a run is kept);
    a last line cut short by a kill is ignored (that run was not finished).

    Raises
    ------
    StudyFolderError
        The journal is not a regular file or has a line that is not a run of this kind.
    """
    return read_journal(path, "study journal", JOURNAL_LINE[kind], lambda o, _n: o["i"],
                        line_what=f"a run of a {kind} study", error=StudyFolderError)


def read_parts_of(folder: Path) -> list[Path]:
    """The finished tasks' Parquet parts of a study folder, in task order."""
    return sorted((folder / RUNS).glob(f"task=*/{PART}"))


class ResultStore(JournalledFolder):
    """The output folder of one study (see the module docstring).

    Use :meth:`open` (checks the folder against the study before any work), then
    :meth:`start` with the plan.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        super().__init__(path, KIND)
        self.manifest: dict[str, Any] = {}
        self.resuming = False
        #: Resuming a study that is already complete: nothing is written.
        self.complete = False
        self._kind = "planners"
        self._parts: dict[int, set[int]] = {}  # finished task -> its runs
        self._prior: dict[int, dict[int, dict[str, Any]]] = {}  # task -> journalled runs

    # ---------------------------------------------------------------- opening
    @classmethod
    def open(cls, out: str | os.PathLike[str], study: Any, resume: bool,
             overwrite: bool = False) -> ResultStore:
        """Check ``out`` for ``study``: missing or empty (a new study), holding this study
        (same fingerprint) with ``resume``, or holding only a study's files with
        ``overwrite`` (they are removed, nothing else is).

        Raises
        ------
        StudyFolderError
            ``out`` is a file, holds another study's results, holds files that are not a
            study's, holds this study without ``resume``, ``resume`` without a study, or a
            study whose files do not validate (naming the file and what is wrong).
        """
        store = cls(out)
        try:
            store._check(study, resume, overwrite)
        except BaseException:
            store.discard_unstarted()
            raise
        return store

    def _check(self, study: Any, resume: bool, overwrite: bool) -> None:
        where = self.where
        if overwrite:
            if self.foreign:
                raise self.fail(f"is not empty and holds files that are not a study's "
                                f"({', '.join(self.foreign[:3])}); choose an empty or new "
                                "folder")
            self.remove_owned()
            return
        manifest = self.read_manifest() if MANIFEST in self.entries else None
        if manifest is None:
            if resume:
                raise self.fail(f"holds no study to resume (no {MANIFEST})")
            if self.entries:
                raise self.fail("is not empty and holds no study; choose an empty or new "
                                "folder")
            return
        if manifest["fingerprint"] != study.fingerprint:
            diff = _difference(manifest["spec"], study.spec()) or "the spec"
            raise self.fail(f"holds another study's results (study {manifest['study']!r}; "
                            f"{diff} differs); choose another folder")
        if not resume:
            if manifest["complete"]:
                raise StudyFolderError(f"{where}: holds the finished results of this study; "
                                       "choose another folder (--resume has nothing left to "
                                       "run, --overwrite runs it again)")
            raise StudyFolderError(f"{where}: holds an unfinished run of this study; pass "
                                   "--resume to continue it, or choose another folder")
        self.check_tree()
        self.manifest, self.resuming = manifest, True
        self.complete = bool(manifest["complete"])
        self._kind = str(manifest["kind"])
        self._read_runs()

    def _read_runs(self) -> None:
        """Every part and journal of the interrupted study, validated."""
        from .tables import read_part

        runs = self.path / RUNS
        if not runs.is_dir():
            return
        for e in sorted(os.scandir(runs), key=lambda e: e.name):
            m = _TASK_DIR.fullmatch(e.name)
            if m is None or not e.is_dir(follow_symlinks=False):
                raise self.fail(f"{RUNS}/{e.name}: not a task's folder of a study")
            task = int(m.group(1))
            for f in sorted(os.listdir(e.path)):
                if f not in (PART, JOURNAL):
                    raise self.fail(f"{RUNS}/{e.name}/{f}: not a file of a study")
            d = Path(e.path)
            if (d / PART).exists():
                table = read_part(d / PART, self._kind, StudyFolderError)
                self._parts[task] = set(table.column("i").to_pylist())
            elif (d / JOURNAL).exists():
                self._prior[task] = read_task_journal(d / JOURNAL, self._kind)
        if (self.path / FAILURES).exists():
            read_journal(self.path / FAILURES, "failures log", FAILURE_LINE,
                         lambda _o, n: n, line_what="a failure record of a study",
                         error=StudyFolderError)

    @property
    def batch(self) -> int | None:
        """The runs per task of the interrupted run (None for a new study)."""
        plan = self.manifest.get("plan")
        return int(plan["batch"]) if plan else None

    def start(self, study: Any, plan: Any, engine: Mapping[str, Any]  # type: ignore[override]
              ) -> None:
        """Write the manifest (a new study) or check that the plan is the interrupted one's
        (then a complete study is left as it is).

        Raises
        ------
        StudyFolderError
            Resuming with a plan whose runs differ (e.g. a world file that changed), or
            parts and journals holding runs that are not their task's.
        """
        info = {"digest": plan.digest, "batch": plan.batch, "runs": len(plan.runs),
                "tasks": len(plan.tasks)}
        if self.resuming:
            old = self.manifest["plan"]
            if old["digest"] != info["digest"]:
                raise self.fail(
                    f"cannot resume: the study's runs differ from the interrupted run's "
                    f"({old['runs']} runs there, {info['runs']} now; a world or pairs file "
                    "changed?); choose another folder")
            for task, got in [*self._parts.items(),
                              *((t, set(j)) for t, j in self._prior.items())]:
                if task >= len(plan.tasks) or not got <= set(plan.tasks[task].runs):
                    raise self.fail(f"{RUNS}/task={task:06d}: holds runs that are not task "
                                    f"{task}'s; choose another folder (or --overwrite)")
            if self.complete:
                if len(self._parts) != len(plan.tasks):
                    raise self.fail(f"{MANIFEST} says the study is complete but {RUNS}/ "
                                    f"holds {len(self._parts)} of {len(plan.tasks)} tasks")
                return
        else:
            self.manifest = {"study": study.name, "kind": study.kind,
                             "fingerprint": study.fingerprint, "spec": study.spec(),
                             "plan": info, "created": now()}
            (self.path / RUNS).mkdir(exist_ok=True)
            if study.path is not None:
                text = read_text(study.path, "study file", error=StudyFolderError)
                atomic_write(self.path / STUDY_COPY, text, "study copy")
        self.manifest.update(engine=dict(engine), complete=False)
        self.manifest.pop("finished", None)
        super().start(self.manifest)

    # ---------------------------------------------------------------- tasks
    def task_dir(self, task: int) -> Path:
        """The folder of task ``task``'s part."""
        return self.path / RUNS / f"task={task:06d}"

    def task_done(self, task: int) -> bool:
        """Whether task ``task`` has its part."""
        return task in self._parts

    def journal_runs(self, task: int) -> dict[int, dict[str, Any]]:
        """The finished runs of an unfinished task (its journal, validated), by run index."""
        if task not in self._prior:
            self._prior[task] = read_task_journal(self.task_dir(task) / JOURNAL, self._kind)
        return self._prior[task]

    def reopen_journal(self, task: int) -> dict[int, dict[str, Any]]:
        """Resume a task's journal: read it, rewrite it without a line cut short (so new
        lines start on a line of their own); appended to from then on."""
        done = self.journal_runs(task)
        if done:
            rewrite_journal(self.task_dir(task) / JOURNAL, done.values(), "study journal")
        return done

    def append(self, task: int, out: Mapping[str, Any]) -> None:
        """Append one finished run to its task's journal and flush it."""
        d = self.task_dir(task)
        d.mkdir(parents=True, exist_ok=True)
        self.journal(d / JOURNAL, "study journal").append(out)

    def finish_task(self, task: int, table: Any) -> None:
        """Write a finished task's Parquet part (a ``pyarrow.Table``), then drop its
        journal."""
        import pyarrow.parquet as pq

        d = self.task_dir(task)
        self.close_journal(d / JOURNAL)
        d.mkdir(parents=True, exist_ok=True)
        with atomic_path(d / PART, "study part") as tmp:
            pq.write_table(table, tmp)
        self._parts[task] = set(table.column("i").to_pylist())
        with contextlib.suppress(FileNotFoundError):
            (d / JOURNAL).unlink()

    def parts(self) -> list[Path]:
        """The Parquet parts of the finished tasks."""
        return read_parts_of(self.path)

    # ---------------------------------------------------------------- failures
    def record_failure(self, obj: Mapping[str, Any]) -> None:
        """Append a lost attempt or a failed task to ``failures.jsonl`` (flushed)."""
        self.journal(self.path / FAILURES, "failures log").append(dict(obj, time=now()),
                                                                  default=str)

    def failures(self) -> list[dict[str, Any]]:
        """The failure records of the study, read back and checked."""
        return list(read_journal(self.path / FAILURES, "failures log", FAILURE_LINE,
                                 lambda _o, n: n, line_what="a failure record of a study",
                                 error=StudyFolderError).values())

    # ---------------------------------------------------------------- the end
    def close(self, tasks_done: int | None = None) -> None:  # type: ignore[override]
        """Sync and close every open file; record progress in the (incomplete) manifest.
        Idempotent. After a SIGKILL, which skips this, the journals say what was done."""
        super().close()
        if tasks_done is not None and self.started and not self.manifest.get("complete"):
            self.manifest.update(tasks_done=tasks_done)
            with contextlib.suppress(InputError):
                self.write_manifest(self.manifest)

    def mark_complete(self, files: Iterable[str]) -> None:
        """Rewrite the manifest with ``"complete": true`` (the last file a study writes)."""
        self.manifest.update(complete=True, finished=now(),
                             tasks_done=self.manifest["plan"]["tasks"],
                             files=sorted(set(files) | {MANIFEST}))
        self.write_manifest(self.manifest)
