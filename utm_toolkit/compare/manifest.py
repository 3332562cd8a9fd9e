"""The manifest of a comparison's folder (``manifest.json``): its format, the names of the
files a comparison writes, and the marker that the folder is complete (see :mod:`.folder`)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import OutputError
from ..io.journal import FolderKind, JournalledFolder, now
from ..io.limits import MAX_RUNS
from ..io.schema import Int, Map, Obj, Opt, Str

if TYPE_CHECKING:  # pragma: no cover
    from .results import ComparisonResult

__all__ = ["DATABASE", "FORMAT", "KIND", "MANIFEST", "OWNED", "RUN_LOG", "mark_complete",
           "now", "read_manifest"]

FORMAT = "utm-compare/1"
MANIFEST = "manifest.json"
RUN_LOG = "routes.jsonl"
DATABASE = "benchmark.db"
#: What a comparison writes in its folder (all that ``--overwrite`` removes).
OWNED = (MANIFEST, RUN_LOG, "results.csv", "results.parquet", "summary.csv", "wilcoxon.csv",
         DATABASE, "figures", "ompl")
#: The comparison's journalled folder.
KIND = FolderKind(
    "comparison", MANIFEST, FORMAT,
    {n: "dir" if n in ("figures", "ompl") else "file" for n in OWNED},
    Obj({"runs_done": Int(0, MAX_RUNS), "runs_total": Int(0, MAX_RUNS)},
        optional={"spec": Opt(Map()), "ompl_db_error": Str()}),
    OutputError)


def read_manifest(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The folder's manifest, or None without one.

    Raises
    ------
    OutputError
        A manifest that is not a comparison's, or not of its shape.
    """
    if not os.path.lexists(Path(folder) / MANIFEST):
        return None
    return JournalledFolder(folder, KIND).read_manifest()


def mark_complete(folder: Path, result: ComparisonResult, written: Mapping[str, Any]) -> None:
    """Rewrite the manifest with ``"complete": true`` (the last file a comparison writes)."""
    jf = JournalledFolder(folder, KIND)
    doc = jf.read_manifest() or {"created": now(), "spec": None}
    doc.update(complete=True, finished=now(), runs_done=len(result.rows),
               runs_total=len(result.rows),
               files=sorted(e for e in jf.entries if e in OWNED and e != MANIFEST)
               + [MANIFEST])
    if "ompl_db_error" in written:
        doc["ompl_db_error"] = str(written["ompl_db_error"])
    jf.write_manifest(doc)
