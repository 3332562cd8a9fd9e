"""A study's output folder: durable as it runs, resumable, never mixed with another study.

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
study's process being killed; synced every :data:`SYNC_EVERY_S` for power loss); a task is
folded into its Parquet part when it finishes. ``--resume`` skips tasks with a part and,
inside the others, the runs their journal holds, so nothing is run twice in the tables and
nothing finished is lost. Files starting with ``_`` or ``.`` are ignored by Parquet dataset
readers (``pandas.read_parquet(OUT / "runs")`` reads the finished runs, with a ``task``
column).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import shutil
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import IO, Any

from ..errors import InputError
from ..io.outputs import atomic_path, fsync_dir, temp_path
from ..io.outputs import atomic_write as _atomic_bytes
from .spec import FORMAT

MANIFEST = "study.json"
STUDY_COPY = "study.yaml"
RUNS = "runs"
FAILURES = "failures.jsonl"
LOGS = "logs"
JOURNAL = "_journal.jsonl"
PART = "part-0.parquet"
#: Journals are synced to disk at least this often (s); each line is flushed at once.
SYNC_EVERY_S = 2.0


class StudyFolderError(InputError):
    """An ``--out`` folder that cannot hold this study (another study's, not empty, ...)."""


def _now() -> str:
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


def atomic_write(target: Path, write: Callable[[Path], Any]) -> Path:
    """Write ``target`` through ``write(tmp_path)`` then rename it into place (the input/output
    layer's :func:`~utm_toolkit.io.outputs.atomic_path`): a reader sees the old file or the
    whole new one, never a part."""
    with atomic_path(target, "study output") as tmp:
        write(tmp)
    return target


def atomic_text(target: Path, text: str) -> Path:
    return _atomic_bytes(target, text, "study output")


def atomic_dir(target: Path, fill: Callable[[Path], Any]) -> Path:
    """Fill a fresh temporary folder with ``fill(tmp)`` and put it in place of ``target``."""
    tmp = temp_path(target)
    tmp.mkdir()
    try:
        fill(tmp)
        if target.exists():
            shutil.rmtree(target)
        os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    fsync_dir(target.parent)
    return target


def read_journal(path: Path) -> dict[int, dict[str, Any]]:
    """The runs a journal holds, by run index; a last line cut short by a kill is ignored
    (that run was not finished), and so is any line that is not a run of ours."""
    out: dict[int, dict[str, Any]] = {}
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        return out
    for line in text.split("\n"):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
            i = int(obj["i"])
        except (ValueError, KeyError, TypeError):
            continue
        out.setdefault(i, obj)  # the first arrival of a run is the one kept
    return out


class ResultStore:
    """The output folder of one study (see the module docstring).

    Use :meth:`open` (checks the folder against the study before any work), then
    :meth:`start` with the plan.
    """

    def __init__(self, path: Path, manifest: dict[str, Any] | None) -> None:
        self.path = path
        self.manifest = manifest or {}
        self.resuming = manifest is not None
        #: The folder did not exist before this study (removed if the study never starts).
        self.created = not path.exists()
        self.started = False
        self._journals: dict[int, IO[str]] = {}
        self._synced = time.monotonic()
        self._failures: IO[str] | None = None

    # ---------------------------------------------------------------- opening
    @classmethod
    def open(cls, out: str | os.PathLike[str], study: Any, resume: bool) -> ResultStore:
        """Check ``out`` for ``study``: missing or empty (a new study), or holding this
        study (same fingerprint) with ``resume``.

        Raises
        ------
        StudyFolderError
            ``out`` is a file, holds another study's results, holds files that are not a
            study's, holds this study without ``resume``, or ``resume`` without a study.
        """
        p = Path(out)
        where = f"--out {out}"
        if p.exists() and not p.is_dir():
            raise StudyFolderError(f"{where}: exists and is not a folder")
        manifest = read_manifest(p) if p.is_dir() else None
        if manifest is None:
            if resume:
                raise StudyFolderError(f"{where}: holds no study to resume (no {MANIFEST})")
            if p.is_dir() and any(not e.name.startswith(".") for e in os.scandir(p)):
                raise StudyFolderError(f"{where}: is not empty and holds no study; choose an "
                                       "empty or new folder")
            # Created by start(), once the study is sure to run: a study that fails before
            # (a world that does not load, an unreachable scheduler) leaves nothing behind.
            top = next(a for a in (p, *p.absolute().parents) if a.exists())
            if not top.is_dir() or not os.access(top, os.W_OK | os.X_OK):
                raise StudyFolderError(f"{where}: cannot be created ({top} is not a writable "
                                       "folder)")
            return cls(p, None)
        if manifest.get("fingerprint") != study.fingerprint:
            old = manifest.get("spec") or {}
            new = study.spec()
            diff = next((k for k in sorted(set(old) | set(new)) if old.get(k) != new.get(k)),
                        "the spec")
            raise StudyFolderError(
                f"{where}: holds another study's results (study {manifest.get('study')!r}; "
                f"{diff} differs); choose another folder")
        if not resume:
            if manifest.get("complete"):
                raise StudyFolderError(f"{where}: holds the finished results of this study; "
                                       "choose another folder (--resume rewrites its tables)")
            raise StudyFolderError(f"{where}: holds an unfinished run of this study; pass "
                                   "--resume to continue it, or choose another folder")
        (p / RUNS).mkdir(exist_ok=True)
        return cls(p, manifest)

    @property
    def batch(self) -> int | None:
        """The runs per task of the interrupted run (None for a new study)."""
        plan = self.manifest.get("plan") or {}
        return int(plan["batch"]) if "batch" in plan else None

    def start(self, study: Any, plan: Any, engine: Mapping[str, Any]) -> None:
        """Write the manifest (a new study) or check that the plan is the interrupted one's.

        Raises
        ------
        StudyFolderError
            Resuming with a plan whose runs differ (e.g. a world file that changed).
        """
        info = {"digest": plan.digest, "batch": plan.batch, "runs": len(plan.runs),
                "tasks": len(plan.tasks)}
        if self.resuming:
            old = self.manifest.get("plan") or {}
            if old.get("digest") != info["digest"]:
                raise StudyFolderError(
                    f"--out {self.path}: cannot resume: the study's runs differ from the "
                    f"interrupted run's ({old.get('runs')} runs there, {info['runs']} now; "
                    "a world or pairs file changed?); choose another folder")
        else:
            try:
                (self.path / RUNS).mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise StudyFolderError(f"--out {self.path}: cannot create the folder "
                                       f"({exc.strerror})") from None
            self.manifest = {"format": FORMAT, "study": study.name, "kind": study.kind,
                             "fingerprint": study.fingerprint, "spec": study.spec(),
                             "plan": info, "created": _now(), "complete": False}
            if study.path is not None:
                with contextlib.suppress(OSError):
                    atomic_text(self.path / STUDY_COPY,
                                Path(study.path).read_text(encoding="utf-8"))
        self.manifest.update(updated=_now(), engine=dict(engine), complete=False)
        self.manifest.pop("finished", None)
        self._write_manifest()
        self.started = True

    def _write_manifest(self) -> None:
        atomic_text(self.path / MANIFEST,
                    json.dumps(self.manifest, indent=1, allow_nan=False, default=str) + "\n")

    # ---------------------------------------------------------------- tasks
    def task_dir(self, task: int) -> Path:
        return self.path / RUNS / f"task={task:06d}"

    def task_done(self, task: int) -> bool:
        return (self.task_dir(task) / PART).exists()

    def journal(self, task: int) -> dict[int, dict[str, Any]]:
        """The finished runs of an unfinished task (its journal), by run index."""
        return read_journal(self.task_dir(task) / JOURNAL)

    def reopen_journal(self, task: int) -> dict[int, dict[str, Any]]:
        """Resume a task's journal: read it, rewrite it without a line cut short (so new
        lines start on a line of their own) and keep it open for appending."""
        done = self.journal(task)
        if done:
            d = self.task_dir(task)
            atomic_text(d / JOURNAL, "".join(json.dumps(v) + "\n" for v in done.values()))
        return done

    def append(self, task: int, out: Mapping[str, Any]) -> None:
        """Append one finished run to its task's journal and flush it."""
        fh = self._journals.get(task)
        if fh is None:
            d = self.task_dir(task)
            d.mkdir(parents=True, exist_ok=True)
            fh = self._journals[task] = open(d / JOURNAL, "a", encoding="utf-8")  # noqa: SIM115
        fh.write(json.dumps(out) + "\n")  # NaN allowed: the journal is ours, read by us
        fh.flush()
        if time.monotonic() - self._synced > SYNC_EVERY_S:
            self.sync()

    def sync(self) -> None:
        for fh in self._journals.values():
            with contextlib.suppress(OSError):
                os.fsync(fh.fileno())
        self._synced = time.monotonic()

    def finish_task(self, task: int, table: Any) -> None:
        """Write a finished task's Parquet part (a ``pyarrow.Table``), then drop its
        journal."""
        import pyarrow.parquet as pq

        fh = self._journals.pop(task, None)
        if fh is not None:
            fh.close()
        d = self.task_dir(task)
        d.mkdir(parents=True, exist_ok=True)
        atomic_write(d / PART, lambda p: pq.write_table(table, p))
        with contextlib.suppress(FileNotFoundError):
            (d / JOURNAL).unlink()

    def parts(self) -> list[Path]:
        return sorted((self.path / RUNS).glob(f"task=*/{PART}"))

    # ---------------------------------------------------------------- failures
    def record_failure(self, obj: Mapping[str, Any]) -> None:
        """Append a lost attempt or a failed task to ``failures.jsonl`` (flushed)."""
        if self._failures is None:
            self._failures = open(self.path / FAILURES, "a", encoding="utf-8")  # noqa: SIM115
        self._failures.write(json.dumps(dict(obj, time=_now()), default=str) + "\n")
        self._failures.flush()

    def failures(self) -> list[dict[str, Any]]:
        p = self.path / FAILURES
        if not p.exists():
            return []
        out = []
        for line in p.read_text(encoding="utf-8").splitlines():
            with contextlib.suppress(ValueError):
                out.append(json.loads(line))
        return out

    # ---------------------------------------------------------------- the end
    def close(self, tasks_done: int | None = None) -> None:
        """Sync and close every open file; record progress in the (incomplete) manifest.
        Idempotent. After a SIGKILL, which skips this, the journals say what was done."""
        for fh in self._journals.values():
            with contextlib.suppress(OSError):
                fh.flush()
                os.fsync(fh.fileno())
            fh.close()
        self._journals.clear()
        if self._failures is not None:
            self._failures.close()
            self._failures = None
        if tasks_done is not None and self.manifest:
            self.manifest.update(updated=_now(), tasks_done=tasks_done)
            with contextlib.suppress(OSError):
                self._write_manifest()

    def discard_unstarted(self) -> None:
        """Remove the folder this study created if it never started (its engine did not
        come up, a world did not load): no half-made folder for the next try to refuse."""
        if self.created and not self.started and self.path.is_dir():
            shutil.rmtree(self.path, ignore_errors=True)

    def mark_complete(self, files: Iterable[str]) -> None:
        """Rewrite the manifest with ``"complete": true`` (the last file a study writes)."""
        self.manifest.update(complete=True, finished=_now(), updated=_now(),
                             tasks_done=self.manifest.get("plan", {}).get("tasks"),
                             files=sorted(set(files) | {MANIFEST}))
        self._write_manifest()


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The folder's study manifest, or None without one.

    Raises
    ------
    StudyFolderError
        A ``study.json`` that is not a study manifest of ours.
    """
    p = folder / MANIFEST
    if not p.exists():
        return None
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StudyFolderError(f"{p}: not a readable study manifest ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise StudyFolderError(f"{p}: not a study manifest (expected format {FORMAT})")
    return doc
