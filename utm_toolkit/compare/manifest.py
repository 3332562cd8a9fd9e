"""The manifest of a comparison's folder (``manifest.json``): its format, the names of the
files a comparison writes, and the marker that the folder is complete (see :mod:`.folder`)."""

from __future__ import annotations

import datetime as _dt
import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import OutputError
from ..io.inputs import parse_json, read_text
from ..io.outputs import atomic_write

if TYPE_CHECKING:  # pragma: no cover
    from .results import ComparisonResult

FORMAT = "utm-compare/1"
MANIFEST = "manifest.json"
RUN_LOG = "routes.jsonl"
DATABASE = "benchmark.db"
#: What a comparison writes in its folder (all that ``--overwrite`` removes).
OWNED = (MANIFEST, RUN_LOG, "results.csv", "results.parquet", "summary.csv", "wilcoxon.csv",
         DATABASE, "figures", "ompl")


def now() -> str:
    """The local time, ISO 8601 with its offset, to the second."""
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


def read_manifest(folder: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The folder's manifest, or None without one.

    Raises
    ------
    OutputError
        A manifest that is not a comparison's.
    """
    p = Path(folder) / MANIFEST
    if not p.exists():
        return None
    doc = parse_json(read_text(p, "comparison manifest"), str(p))
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise OutputError(f"{p}: not a comparison manifest (expected format {FORMAT})")
    return doc


def mark_complete(folder: Path, result: ComparisonResult, written: Mapping[str, Any]) -> None:
    """Rewrite the manifest with ``"complete": true`` (the last file a comparison writes)."""
    doc = read_manifest(folder) or {"format": FORMAT, "created": now(), "spec": None}
    doc.update(complete=True, finished=now(), runs_done=len(result.rows),
               runs_total=len(result.rows),
               files=sorted(e.name for e in os.scandir(folder)
                            if e.name in OWNED and e.name != MANIFEST)
               + [MANIFEST])
    if "ompl_db_error" in written:
        doc["ompl_db_error"] = str(written["ompl_db_error"])
    atomic_write(folder / MANIFEST, json.dumps(doc, indent=1, allow_nan=False) + "\n",
                 "comparison manifest")
