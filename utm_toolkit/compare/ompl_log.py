"""OMPL's benchmark log format, and the SQLite database ``ompl_benchmark_statistics`` makes.

One log per scenario (an OMPL "experiment"), one planner block per configuration, one line
per run; Planner Arena (plannerarena.org) reads the resulting database.
"""

from __future__ import annotations

import datetime as _dt
import math
import os
import platform
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import UTMError
from ..io.outputs import atomic_path, atomic_write, check_output_dir

if TYPE_CHECKING:  # pragma: no cover
    from .results import ComparisonResult

#: OMPL's ompl::base::PlannerStatus names, in enum order.
OMPL_STATUS = ("unknown status", "invalid start", "invalid goal", "unrecognized goal type",
               "timeout", "approximate solution", "exact solution", "crash", "abort",
               "infeasible")
#: ompl::base::PlannerStatus codes of our statuses.
_STATUS_CODE = {"solved": 6, "timeout": 4, "no_path": 9, "failed": 7, "invalid_start": 1,
                "invalid_goal": 2}

#: Run properties written per run: (OMPL property name, type).
RUN_PROPERTIES = (("time", "REAL"), ("solved", "BOOLEAN"), ("status", "ENUM"),
                  ("solution length", "REAL"), ("solution clearance", "REAL"),
                  ("graph states", "INTEGER"), ("seed", "INTEGER"))


def _fmt(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else repr(v)
    return str(v)


def _token(s: str) -> str:
    # The reader takes the last whitespace token of some lines: keep names one token.
    return "".join(c if (c.isalnum() or c in "-_.[]=,") else "_" for c in s) or "_"


def write_logs(result: ComparisonResult, out_dir: Path) -> list[Path]:
    """Write ``<scenario>.log`` files in OMPL's benchmark log format (each through a
    temporary name); returns their paths."""
    check_output_dir(out_dir, "OMPL log folder")
    from .. import __version__

    by_key: dict[tuple[str, str], list[Any]] = {}
    for r in result.rows:
        by_key.setdefault((r.scenario, r.config), []).append(r)
    paths = []
    now = _dt.datetime.now().strftime("%Y-%m-%d %H:%M:%S")
    host = _token(platform.node() or "localhost")
    for sc in result.scenarios:
        rows_sc = [r for r in result.rows if r.scenario == sc]
        lines = [
            f"utm-toolkit version {__version__}",
            f"Experiment {_token(sc)}",
            "0 experiment properties",
            f"Running on {host}",
            f"Starting at {now}",
            "<<<|",
            f"utm-toolkit comparison, scenario {sc}, {result.runs} runs per planner, "
            f"base seed {result.seed}",
            "|>>>",
            "<<<|",
            f"{platform.processor() or platform.machine()}",
            "|>>>",
            f"{result.seed} is the random seed",
            f"{result.time_limit_s!r} seconds per run",
            "0 MB per run",
            f"{result.runs} runs per planner",
            f"{sum(r.time_ms for r in rows_sc) / 1e3!r} seconds spent to collect the data",
            "1 enum types",
            "status|" + "|".join(OMPL_STATUS),
            f"{len(result.configs)} planners",
        ]
        for cfg in result.configs:
            runs = by_key.get((sc, cfg.label), [])
            lines.append(f"geometric_{_token(cfg.label)}")
            opts = dict(cfg.options)
            lines.append(f"{len(opts)} common properties")
            lines += [f"{cfg.name}.{k} = {opts[k]}" for k in sorted(opts)]
            lines.append(f"{len(RUN_PROPERTIES)} properties for each run")
            lines += [f"{n} {t}" for n, t in RUN_PROPERTIES]
            lines.append(f"{len(runs)} runs")
            for r in runs:
                vals = [r.time_ms / 1e3, int(r.status == "solved"), _STATUS_CODE[r.status],
                        r.length_m, r.min_clearance_m, r.expansions, r.seed]
                lines.append("".join(f"{_fmt(v)}; " for v in vals))
            lines.append(".")
        p = out_dir / f"{_token(sc)}.log"
        atomic_write(p, "\n".join(lines) + "\n", "OMPL log")
        paths.append(p)
    return paths


def find_benchmark_statistics() -> list[str] | None:
    """The command running OMPL's ``ompl_benchmark_statistics`` (the script beside this
    interpreter, on PATH, or the module in the ``ompl`` package); None when absent."""
    here = Path(sys.executable).parent / "ompl_benchmark_statistics"
    if here.exists():
        return [sys.executable, str(here)]
    found = shutil.which("ompl_benchmark_statistics")
    if found:
        return [found]
    import importlib.util

    try:
        spec = importlib.util.find_spec("ompl.ompl_benchmark_statistics")
    except (ImportError, ValueError):
        spec = None
    if spec is not None:
        return [sys.executable, "-m", "ompl.ompl_benchmark_statistics"]
    return None


def build_database(logs: Sequence[Path], db_path: Path) -> Path:
    """Run ``ompl_benchmark_statistics -d db_path logs...`` (overwrites the database).

    Raises
    ------
    UTMError
        When the tool is not installed (``pip install ompl``) or rejects the logs.
    """
    cmd = find_benchmark_statistics()
    if cmd is None:
        raise UTMError("ompl_benchmark_statistics not found; OMPL's Python package (a "
                       "dependency: pip install 'ompl>=2.0') provides it")
    # Absolute paths: a name starting with '-' must not read as an option of the tool. The
    # database is built under a temporary name and renamed, like every other file.
    with atomic_path(db_path, "benchmark database") as tmp:
        proc = subprocess.run([*cmd, "-d", os.path.abspath(tmp),
                               *(os.path.abspath(p) for p in logs)],
                              capture_output=True, text=True, stdin=subprocess.DEVNULL)
        if proc.returncode != 0 or not tmp.exists():
            tail = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
            raise UTMError(f"ompl_benchmark_statistics failed on {len(logs)} logs: "
                           f"{tail[:200]}")
    return db_path
