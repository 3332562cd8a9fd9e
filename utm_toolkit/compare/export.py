"""A comparison's files: the tidy table as CSV and Parquet, the summary and Wilcoxon tables,
the figures, OMPL benchmark logs and the database Planner Arena reads.

Every file is written to a temporary name in its folder and renamed when complete
(:mod:`utm_toolkit.io.outputs`), so a full disk or a signal never leaves a truncated table
beside complete-looking ones; :func:`save` ends by marking the folder complete in its
``manifest.json`` (see :mod:`.folder`).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import UTMError
from ..io.outputs import atomic_path, atomic_write, check_output_dir

if TYPE_CHECKING:  # pragma: no cover
    from .results import ComparisonResult


def to_csv(result: ComparisonResult, path: str | os.PathLike[str]) -> Path:
    """Write the tidy table as CSV; returns the path."""
    p = Path(path)
    with atomic_path(p, "results CSV") as tmp:
        result.to_pandas().to_csv(tmp, index=False)
    return p


def to_parquet(result: ComparisonResult, path: str | os.PathLike[str]) -> Path:
    """Write the tidy table as Parquet (pyarrow); returns the path."""
    p = Path(path)
    with atomic_path(p, "results Parquet") as tmp:
        result.to_pandas().to_parquet(tmp, index=False)
    return p


def write_figures(result: ComparisonResult, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Time-vs-length scatter and box plots as PNG files in ``out_dir``."""
    from .plots import save_figures

    return save_figures(result.to_pandas(), result.labels, Path(out_dir))


def write_ompl_logs(result: ComparisonResult, out_dir: str | os.PathLike[str]) -> list[Path]:
    """OMPL benchmark logs (one experiment per scenario) in ``out_dir``."""
    from .ompl_log import write_logs

    return write_logs(result, Path(out_dir))


def ompl_database(result: ComparisonResult, db_path: str | os.PathLike[str],
                  log_dir: str | os.PathLike[str] | None = None) -> Path:
    """Write the OMPL logs (into ``log_dir``, default ``ompl/`` beside the database) and load
    them with ``ompl_benchmark_statistics`` into an SQLite database (the one Planner Arena
    reads)."""
    from .ompl_log import build_database

    db = Path(db_path)
    logs = write_ompl_logs(result, log_dir if log_dir is not None else db.parent / "ompl")
    return build_database(logs, db)


def write_routes(result: ComparisonResult, path: str | os.PathLike[str]) -> Path:
    """``routes.jsonl``: one JSON object per run (scenario, planner, config, run, seed,
    options, airspace and the ``utm plan --json`` fields), which ``utm view --routes``
    reads."""
    p = Path(path)
    atomic_write(p, "".join(json.dumps(r, allow_nan=False) + "\n" for r in result.routes),
                 "routes.jsonl")
    return p


def _clear_stale(out: Path, keep_figures: bool, keep_ompl: bool, logs: list[Path]) -> None:
    """Remove what an earlier comparison left and this one does not rewrite (figures when
    none are drawn, logs of other scenarios, a database that could not be rebuilt), so a
    folder never mixes two runs."""
    from .manifest import DATABASE

    if not keep_figures and (out / "figures").is_dir():
        shutil.rmtree(out / "figures", ignore_errors=True)
    if (out / "ompl").is_dir():
        fresh = {p.name for p in logs} if keep_ompl else set()
        for e in os.scandir(out / "ompl"):
            if e.name.endswith(".log") and e.name not in fresh:
                os.unlink(e.path)
    if not keep_ompl and (out / DATABASE).exists():
        os.unlink(out / DATABASE)
    if not keep_ompl and (out / "ompl").is_dir() and not any(os.scandir(out / "ompl")):
        os.rmdir(out / "ompl")


def save(result: ComparisonResult, out_dir: str | os.PathLike[str], *, figures: bool = True,
         ompl: bool = True) -> dict[str, Any]:
    """Write results.csv, results.parquet, routes.jsonl, summary.csv, wilcoxon.csv, figures,
    the OMPL logs and benchmark.db into ``out_dir``, then mark the folder complete in its
    ``manifest.json``; returns what was written by kind (with ``ompl_db_error`` instead of
    ``ompl_db`` when the database could not be built).

    Raises
    ------
    OutputError
        The folder or a file cannot be written (read-only, full disk, not a folder); the
        manifest then still says incomplete.
    """
    from .manifest import DATABASE, mark_complete

    out = check_output_dir(out_dir, "comparison folder")
    written: dict[str, Any] = {
        "results_csv": to_csv(result, out / "results.csv"),
        "results_parquet": to_parquet(result, out / "results.parquet"),
        "routes_jsonl": write_routes(result, out / "routes.jsonl"),
    }
    p = out / "summary.csv"
    with atomic_path(p, "summary CSV") as tmp:
        result.summary().to_csv(tmp, index=False)
    written["summary_csv"] = p
    p = out / "wilcoxon.csv"
    with atomic_path(p, "Wilcoxon CSV") as tmp:
        result.wilcoxon().to_csv(tmp, index=False)
    written["wilcoxon_csv"] = p
    if figures:
        written["figures"] = write_figures(result, out / "figures")
    logs: list[Path] = []
    if ompl:
        from .ompl_log import build_database

        logs = write_ompl_logs(result, out / "ompl")
        written["ompl_logs"] = logs
        try:
            written["ompl_db"] = build_database(logs, out / DATABASE)
        except UTMError as exc:  # OMPL absent: the logs and everything else still stand
            written["ompl_db_error"] = str(exc)
    _clear_stale(out, figures, ompl, logs)
    if "ompl_db_error" in written and (out / DATABASE).exists():
        os.unlink(out / DATABASE)  # an older database would not match these results
    mark_complete(out, result, written)
    return written
