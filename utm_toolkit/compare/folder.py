"""A comparison's output folder, written as the comparison runs: the journalled folder of
:mod:`utm_toolkit.io.journal` with compare's files.

Format (``manifest.json`` ``"format": "utm-compare/1"``)::

    OUT/
      manifest.json     {"format", "complete": false|true, "created", "updated", "finished",
                         "spec", "runs_done", "runs_total", "files"}; written first
                         (incomplete) and rewritten last (complete), each time atomically
      routes.jsonl      the run log: one JSON object per finished run, appended and flushed
                        as each run ends; a line carries the run's key (scenario, config,
                        run), its seed and options and its route (``utm plan --json``
                        fields), so it is also the row of results.csv
      results.csv, results.parquet, summary.csv, wilcoxon.csv, figures/, ompl/, benchmark.db
                        written at the end, each through a temporary name

A folder whose manifest says ``"complete": false`` was interrupted (a signal, a crash, a
full disk): every run it finished is in ``routes.jsonl``, and ``utm compare --resume``
continues it, skipping the keys it holds, when asked for the same comparison (the manifest's
``spec``: world, pairs, planners, runs, seed, margin, regulation, budget, airspace). Resuming
a complete folder with the same spec has nothing left to do and changes nothing.
A new comparison refuses a folder holding another one unless given ``--overwrite``
(:class:`RunFolder`). The manifest and every line of the run log are checked (regular
files, size caps, bounded JSON, their shape) before anything in them is used.
"""

from __future__ import annotations

import contextlib
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import OutputError
from ..io.inputs import shown
from ..io.journal import JournalledFolder, Mode, now, read_journal, rewrite_journal
from ..io.journal import spec_difference as _difference
from .manifest import FORMAT, KIND, MANIFEST, OWNED, RUN_LOG, read_manifest
from .results import RUN_LINE

if TYPE_CHECKING:  # pragma: no cover
    from .results import ComparisonResult

__all__ = ["FORMAT", "MANIFEST", "OWNED", "RUN_LOG", "RunFolder", "read_manifest",
           "read_run_log"]

Key = tuple[str, str, int]


def read_run_log(folder: str | os.PathLike[str]) -> dict[Key, dict[str, Any]]:
    """The finished runs of a folder's ``routes.jsonl`` by key (the first line of a key is
    kept); a last line cut short by a crash is ignored (that run is not finished).

    Raises
    ------
    OutputError
        The run log is not a regular file, is over its size cap, or a line in it is not a
        run of ours (naming the line and the field).
    """
    return read_journal(Path(folder) / RUN_LOG, "run log", RUN_LINE,
                        lambda o, _n: (o["scenario"], o["config"], o["run"]),
                        line_what="a run of a comparison")


class RunFolder(JournalledFolder):
    """The output folder of one comparison: checked before any work, written run by run.

    Parameters
    ----------
    path
        The folder (created when missing).
    mode
        ``"new"``: the folder must be empty (or missing); ``"resume"``: it must hold a
        comparison, continued if :meth:`start` is given the same spec (a complete one has
        nothing left to do: :attr:`complete`); ``"overwrite"``: a comparison's files in it
        are removed first (a folder holding anything else is still refused: it is not ours
        to delete).

    Raises
    ------
    OutputError
        ``--out`` is not a writable folder, holds what ``mode`` does not allow, or holds a
        comparison that does not validate (naming the file and what is wrong).
    """

    def __init__(self, path: str | os.PathLike[str], mode: Mode = "new") -> None:
        if mode not in ("new", "resume", "overwrite"):
            raise ValueError(f"mode {mode!r}: expected new, resume or overwrite")
        super().__init__(path, KIND)
        self.mode = mode
        self.n_done = 0
        self.n_total = 0
        self.manifest: dict[str, Any] = {}
        #: Resuming a comparison that is already complete: nothing is written.
        self.complete = False
        where = self.where
        if self.foreign and (mode != "resume" or MANIFEST not in self.entries):
            raise OutputError(f"{where}: is not empty and holds files that are not a "
                              "comparison's "
                              f"({', '.join(shown(e) for e in self.foreign[:3])}); "
                              "choose an empty or new folder")
        if mode == "overwrite":
            self.remove_owned()
            return
        manifest = self.read_manifest() if MANIFEST in self.entries else None
        if mode == "resume":
            if manifest is None:
                self.discard_unstarted()
                raise OutputError(f"{where}: holds no comparison to resume (no {MANIFEST})")
            self.check_tree()
            self.manifest = manifest
            self.complete = bool(manifest["complete"])
            return
        if self.entries:
            what = ("a finished comparison" if manifest and manifest.get("complete") else
                    "an unfinished comparison" if manifest else
                    "the files of an earlier comparison")
            hint = ("--resume to continue it or --overwrite to start again"
                    if manifest and not manifest.get("complete") else
                    "--overwrite to replace it")
            raise OutputError(f"{where}: holds {what}; pass {hint}, or choose another folder")

    # ------------------------------------------------------------------ the run log
    @property
    def log_path(self) -> Path:
        """The run log file of the folder."""
        return self.path / RUN_LOG

    def start(self, spec: Mapping[str, Any], runs_total: int  # type: ignore[override]
              ) -> dict[Key, dict[str, Any]]:
        """Write the (incomplete) manifest and open the run log; returns the finished runs
        to skip (those of the interrupted comparison when resuming, every run of a complete
        one, whose folder is then left as it is).

        Raises
        ------
        OutputError
            Resuming with a spec other than the folder's (names the first difference), a
            run log that does not validate, or a complete folder missing runs.
        """
        spec = json.loads(json.dumps(dict(spec), allow_nan=False, default=str))
        done: dict[Key, dict[str, Any]] = {}
        created = now()
        if self.mode == "resume":
            old = self.manifest.get("spec")
            k = _difference(old, spec)
            if k is not None:
                there = old.get(k) if isinstance(old, dict) else None
                raise OutputError(
                    f"--out {self.path}: cannot resume: {k} differs from the "
                    f"{'' if self.complete else 'interrupted '}comparison's "
                    f"({shown(there)} there, {shown(spec.get(k))} now)")
            done = read_run_log(self.path)
            created = str(self.manifest.get("created", created))
            if self.complete:
                if len(done) != int(runs_total):
                    raise OutputError(
                        f"{self.log_path}: holds {len(done)} runs but {self.manifest_path} "
                        f"says the comparison of {runs_total} runs is complete; choose "
                        "another folder (or --overwrite)")
                self.n_done = self.n_total = len(done)
                return done
            rewrite_journal(self.log_path, done.values(), "run log")
        self.n_done, self.n_total = len(done), int(runs_total)
        self._spec, self._created_at = spec, created
        self._write_manifest()
        self.started = True
        return done

    def _write_manifest(self) -> None:
        self.write_manifest({"complete": False, "created": self._created_at, "spec": self._spec,
                             "runs_done": self.n_done, "runs_total": self.n_total})

    def record(self, line: Mapping[str, Any]) -> None:
        """Append one finished run to the run log and flush it (it survives SIGKILL)."""
        if not self.started:
            raise RuntimeError("RunFolder.record before start")
        self.journal(self.log_path, "run log").append(line)
        self.n_done += 1

    def close(self) -> None:
        """Sync and close the run log; the manifest (still incomplete unless :meth:`finish`
        follows) records how many runs are done. Idempotent. After a SIGKILL, which skips
        this, ``routes.jsonl`` alone says what was finished."""
        was_open = bool(self._journals)
        super().close()
        if was_open and self.started:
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
