"""A comparison's output folder, written as the comparison runs.

Format (``manifest.json`` ``"format": "utm-compare/1"``)::

    OUT/
      manifest.json     {"format", "complete": false|true, "created", "finished", "spec",
                         "runs_done", "runs_total", "files"}; written first (incomplete)
                         and rewritten last (complete), each time atomically
      routes.jsonl      the run log: one JSON object per finished run, appended and flushed
                        as each run ends; a line carries the run's key (scenario, config,
                        run), its seed and options and its route (``utm plan --json``
                        fields), so it is also the row of results.csv
      results.csv, results.parquet, summary.csv, wilcoxon.csv, figures/, ompl/, benchmark.db
                        written at the end, each through a temporary name

A folder whose manifest says ``"complete": false`` was interrupted (a signal, a crash, a
full disk): every run it finished is in ``routes.jsonl``, and ``utm compare --resume``
continues it, skipping the keys it holds, when asked for the same comparison (the manifest's
``spec``: world, pairs, planners, runs, seed, margin, regulation, budget, airspace).
A new comparison refuses a folder holding another one unless given ``--overwrite``
(:class:`RunFolder`).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import time
from collections.abc import Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, Literal

from ..errors import OutputError
from ..io.inputs import read_text, shown
from ..io.outputs import TMP_MARK, atomic_write, check_output_dir, remove_temp_files
from .manifest import FORMAT, MANIFEST, OWNED, RUN_LOG, now, read_manifest

if TYPE_CHECKING:  # pragma: no cover
    from .results import ComparisonResult

__all__ = ["FORMAT", "MANIFEST", "OWNED", "RUN_LOG", "RunFolder", "read_manifest",
           "read_run_log"]

#: The run log is synced to disk at least this often (s); every line is flushed at once,
#: which is what survives SIGKILL (fsync is for power loss).
SYNC_EVERY_S = 2.0

Key = tuple[str, str, int]


def read_run_log(folder: str | os.PathLike[str]) -> dict[Key, dict[str, Any]]:
    """The finished runs of a folder's ``routes.jsonl`` by key; a last line cut short by a
    crash is ignored (that run is not finished).

    Raises
    ------
    OutputError
        A line in the middle that is not a run of ours.
    """
    p = Path(folder) / RUN_LOG
    if not p.exists():
        return {}
    lines = read_text(p, "run log", max_bytes=1 << 40).split("\n")
    out: dict[Key, dict[str, Any]] = {}
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            obj = json.loads(line)
            key = (str(obj["scenario"]), str(obj["config"]), int(obj["run"]))
        except (ValueError, KeyError, TypeError, RecursionError):
            if n == len(lines) or (n == len(lines) - 1 and not lines[-1]):
                break  # the run being written when the process died
            raise OutputError(f"{p} line {n}: not a run of a comparison") from None
        out[key] = obj
    return out


def _entries(folder: Path) -> list[str]:
    return sorted(e.name for e in os.scandir(folder) if TMP_MARK not in e.name)


class RunFolder:
    """The output folder of one comparison: checked before any work, written run by run.

    Parameters
    ----------
    path
        The folder (created when missing).
    mode
        ``"new"``: the folder must be empty (or missing); ``"resume"``: it must hold an
        unfinished comparison, continued if :meth:`start` is given the same spec;
        ``"overwrite"``: a comparison's files in it are removed first (a folder holding
        anything else is still refused: it is not ours to delete).

    Raises
    ------
    OutputError
        ``--out`` is not a writable folder, or holds what ``mode`` does not allow.
    """

    def __init__(self, path: str | os.PathLike[str],
                 mode: Literal["new", "resume", "overwrite"] = "new") -> None:
        if mode not in ("new", "resume", "overwrite"):
            raise ValueError(f"mode {mode!r}: expected new, resume or overwrite")
        self.path = check_output_dir(path, "--out")
        self.mode = mode
        self._log: IO[str] | None = None
        self._synced = 0.0
        self.n_done = 0
        self.n_total = 0
        remove_temp_files(self.path)
        entries = _entries(self.path)
        foreign = [e for e in entries if e not in OWNED]
        manifest = read_manifest(self.path) if MANIFEST in entries else None
        where = f"--out {shown(str(path), 200)}"
        if mode == "resume":
            if manifest is None:
                raise OutputError(f"{where}: holds no comparison to resume (no {MANIFEST})")
            if manifest.get("complete"):
                raise OutputError(f"{where}: its comparison is complete; nothing to resume "
                                  "(--overwrite runs it again)")
            self.manifest = manifest
            return
        if entries and foreign:
            raise OutputError(f"{where}: is not empty and holds files that are not a "
                              f"comparison's ({', '.join(shown(e) for e in foreign[:3])}); "
                              "choose an empty or new folder")
        if entries and mode == "new":
            what = ("a finished comparison" if manifest and manifest.get("complete") else
                    "an unfinished comparison" if manifest else
                    "the files of an earlier comparison")
            hint = ("--resume to continue it or --overwrite to start again"
                    if manifest and not manifest.get("complete") else
                    "--overwrite to replace it")
            raise OutputError(f"{where}: holds {what}; pass {hint}, or choose another folder")
        for e in entries:  # overwrite: only our own files are here
            target = self.path / e
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            else:
                target.unlink()
        self.manifest = {}

    # ------------------------------------------------------------------ the run log
    def start(self, spec: Mapping[str, Any], runs_total: int) -> dict[Key, dict[str, Any]]:
        """Write the (incomplete) manifest and open the run log; returns the finished runs
        to skip (those of the interrupted comparison when resuming).

        Raises
        ------
        OutputError
            Resuming with a spec other than the folder's (names the first difference).
        """
        spec = json.loads(json.dumps(dict(spec), allow_nan=False, default=str))
        done: dict[Key, dict[str, Any]] = {}
        created = now()
        if self.mode == "resume":
            old = self.manifest.get("spec") or {}
            for k in sorted(set(old) | set(spec)):
                if old.get(k) != spec.get(k):
                    raise OutputError(
                        f"--out {self.path}: cannot resume: {k} differs from the interrupted "
                        f"comparison's ({shown(old.get(k))} there, {shown(spec.get(k))} now)")
            done = read_run_log(self.path)
            created = str(self.manifest.get("created", created))
            self._rewrite_log(done)
        self.n_done, self.n_total = len(done), int(runs_total)
        self._spec, self._created = spec, created
        self._write_manifest()
        self._log = open(self.path / RUN_LOG, "a", encoding="utf-8")  # noqa: SIM115
        self._synced = time.monotonic()
        return done

    def _rewrite_log(self, done: Mapping[Key, Mapping[str, Any]]) -> None:
        # Drops a line cut short by the crash, so appended lines start on a line of their own.
        atomic_write(self.path / RUN_LOG, "".join(json.dumps(v, allow_nan=False) + "\n"
                                                  for v in done.values()), "run log")

    def _write_manifest(self, **extra: Any) -> None:
        doc = {"format": FORMAT, "complete": False, "created": self._created,
               "updated": now(), "spec": self._spec, "runs_done": self.n_done,
               "runs_total": self.n_total, **extra}
        atomic_write(self.path / MANIFEST, json.dumps(doc, indent=1, allow_nan=False) + "\n",
                     "comparison manifest")

    def record(self, line: Mapping[str, Any]) -> None:
        """Append one finished run to the run log and flush it (it survives SIGKILL)."""
        if self._log is None:
            raise RuntimeError("RunFolder.record before start")
        try:
            self._log.write(json.dumps(line, allow_nan=False) + "\n")
            self._log.flush()
            if time.monotonic() - self._synced > SYNC_EVERY_S:
                os.fsync(self._log.fileno())
                self._synced = time.monotonic()
        except OSError as exc:
            raise OutputError(f"--out {self.path}: cannot write {RUN_LOG} "
                              f"({exc.strerror})") from None
        self.n_done += 1

    def close(self) -> None:
        """Sync and close the run log; the manifest (still incomplete unless :meth:`finish`
        follows) records how many runs are done. Idempotent. After a SIGKILL, which skips
        this, ``routes.jsonl`` alone says what was finished."""
        if self._log is not None:
            with contextlib.suppress(OSError):
                self._log.flush()
                os.fsync(self._log.fileno())
            with contextlib.suppress(OSError):
                self._log.close()
            self._log = None
            with contextlib.suppress(OutputError):
                self._write_manifest()

    def finish(self, result: ComparisonResult, *, figures: bool = True,
               ompl: bool = True) -> dict[str, Any]:
        """Close the run log, write every result file and mark the folder complete."""
        from .export import save

        self.close()
        return save(result, self.path, figures=figures, ompl=ompl)

    def __enter__(self) -> RunFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
