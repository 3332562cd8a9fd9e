"""Run planners over scenarios: one tidy row per run, with exports, statistics and figures."""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..errors import InputError
from ..planners.base import FAILED, SOLVED
from .scenario import Scenario

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

#: Columns of the tidy table, in order.
COLUMNS = ("scenario", "planner", "config", "options", "run", "seed", "status", "length_m",
           "time_ms", "expansions", "min_clearance_m", "message")

#: A registered name, a planner class (not registered, e.g. from a notebook), or either
#: with its options.
PlannerSpec = str | type | tuple[str | type, Mapping[str, Any]]


@dataclass(frozen=True)
class PlannerConfig:
    """A planner name with its options and the label the tables use for the pair."""

    name: str
    options: Mapping[str, Any] = field(default_factory=dict)
    #: The planner class when given directly instead of by registered name.
    cls: type | None = field(default=None, compare=False)

    def make(self) -> Any:
        """A validated planner instance."""
        from ..planners.registry import make_planner

        if self.cls is not None:
            return self.cls(**self.options)
        return make_planner(self.name, **self.options)

    @property
    def label(self) -> str:
        """``name`` or ``name[k=v,...]`` (options sorted), unique per configuration."""
        if not self.options:
            return self.name
        inner = ",".join(f"{k}={self.options[k]}" for k in sorted(self.options))
        return f"{self.name}[{inner}]"


@dataclass(frozen=True)
class RunRecord:
    """One planner run on one scenario (a row of the tidy table)."""

    scenario: str
    planner: str
    config: str
    options: str  # JSON of the options given
    run: int
    seed: int
    status: str
    length_m: float  # nan unless solved
    time_ms: float
    expansions: int | None
    min_clearance_m: float | None
    message: str


def normalize_planners(planners: Sequence[PlannerSpec]) -> list[PlannerConfig]:
    """Planner specs -> configurations, validated against the registry.

    Raises
    ------
    UnknownNameError
        An unknown planner or option (the message lists the valid ones).
    InputError
        An option of the wrong type or out of range, an empty list or a duplicate.
    """
    if isinstance(planners, str) or not planners:
        raise InputError("planners must be a non-empty list of names or (name, options) pairs")
    out: list[PlannerConfig] = []
    for spec in planners:
        target, opts = spec, {}
        if isinstance(spec, tuple | list) and len(spec) == 2 and isinstance(spec[1], Mapping):
            target, opts = spec[0], dict(spec[1])
        if isinstance(target, str):
            cfg = PlannerConfig(target, opts)
        elif isinstance(target, type) and isinstance(getattr(target, "name", None), str) \
                and callable(getattr(target, "plan", None)):
            cfg = PlannerConfig(str(getattr(target, "name")), opts, cls=target)  # noqa: B009
        else:
            raise InputError(f"planner spec {spec!r}: expected a name, a planner class, or "
                             "(name or class, {options})")
        cfg.make()  # validates name and options now, not mid-run
        if any(c.label == cfg.label for c in out):
            raise InputError(f"planner {cfg.label!r} is listed twice")
        out.append(cfg)
    return out


def _num(v: Any) -> float | None:
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def compare(scenarios: Sequence[Scenario], planners: Sequence[PlannerSpec], runs: int = 1,
            seed: int = 0, progress: bool = False, warmup: bool = True) -> ComparisonResult:
    """Run every planner configuration ``runs`` times on every scenario.

    Run ``r`` of every planner on every scenario uses seed ``seed + r``, so the runs are
    paired across planners. Each route is certified like :func:`utm_toolkit.plan` does (its
    FCL clearance measured when the scenario has a World). A planner that raises inside
    ``plan`` gets a ``failed`` row carrying the exception's message; the comparison goes on.

    Parameters
    ----------
    scenarios
        The queries (names must be unique).
    planners
        Names, or ``(name, options)`` pairs; one planner may appear with several options.
    runs
        Runs per planner and scenario (>= 1); deterministic planners repeat identically.
    seed
        Base seed.
    progress
        Show a tqdm progress bar on stderr.
    warmup
        Plan the first scenario once per configuration before timing (untimed, result
        dropped), so JIT compilation and grid preparation do not land in the first run.

    Raises
    ------
    InputError / UnknownNameError
        Bad planners, options, runs or scenario names (before anything runs).
    """
    from ..planners.run import certify_result

    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InputError(f"runs {runs!r} must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise InputError(f"seed {seed!r} must be an integer")
    scenarios = list(scenarios)
    if not scenarios:
        raise InputError("compare needs at least one scenario")
    names = [s.name for s in scenarios]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise InputError(f"scenario names must be unique; repeated: {', '.join(sorted(dup))}")
    configs = normalize_planners(planners)
    # One instance per configuration, reused over scenarios (planners cache prepared grids).
    instances = {c.label: c.make() for c in configs}

    if warmup:
        for inst in instances.values():
            # A failure here shows up again in the timed runs, where it is recorded.
            with contextlib.suppress(Exception):
                inst.plan(scenarios[0].problem(seed))
    total = len(scenarios) * len(configs) * runs
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, file=sys.stderr, unit="run", desc="compare")
    rows: list[RunRecord] = []
    t_start = time.perf_counter()
    try:
        for sc in scenarios:
            for cfg in configs:
                opts_json = json.dumps(dict(cfg.options), sort_keys=True, default=str)
                for r in range(runs):
                    run_seed = seed + r
                    problem = sc.problem(run_seed)
                    t0 = time.perf_counter()
                    try:
                        res = certify_result(instances[cfg.label].plan(problem), problem)
                    except Exception as exc:  # a planner's failure is data, not a crash
                        msg = str(exc).splitlines()[0] if str(exc) else ""
                        rows.append(RunRecord(
                            sc.name, cfg.name, cfg.label, opts_json, r, run_seed, FAILED,
                            math.nan, (time.perf_counter() - t0) * 1e3, None, None,
                            f"{type(exc).__name__}: {msg}"))
                    else:
                        length = res.length_m if res.status == SOLVED else math.nan
                        rows.append(RunRecord(
                            sc.name, cfg.name, cfg.label, opts_json, r, run_seed, res.status,
                            float(length), float(res.time_ms),
                            None if res.expansions is None else int(res.expansions),
                            _num(res.min_clearance_m), res.message))
                    if bar is not None:
                        bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return ComparisonResult(
        rows=tuple(rows), configs=tuple(configs), scenarios=tuple(s.name for s in scenarios),
        runs=runs, seed=seed, total_time_s=time.perf_counter() - t_start,
        time_limit_s=max(s.time_budget_s for s in scenarios),
    )


@dataclass(frozen=True)
class ComparisonResult:
    """The runs of a comparison and everything derived from them."""

    rows: tuple[RunRecord, ...]
    configs: tuple[PlannerConfig, ...]
    scenarios: tuple[str, ...]
    runs: int
    seed: int
    total_time_s: float = 0.0
    time_limit_s: float = 10.0

    # ------------------------------------------------------------------ tables
    def to_pandas(self) -> pd.DataFrame:
        """The tidy table: one row per run, columns :data:`COLUMNS`."""
        import pandas as pd

        df = pd.DataFrame([r.__dict__ for r in self.rows], columns=list(COLUMNS))
        df["expansions"] = df["expansions"].astype("Int64")
        df["min_clearance_m"] = df["min_clearance_m"].astype(float)
        df["length_m"] = df["length_m"].astype(float)
        return df

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write the tidy table as CSV; returns the path."""
        p = Path(path)
        self.to_pandas().to_csv(p, index=False)
        return p

    def to_parquet(self, path: str | os.PathLike[str]) -> Path:
        """Write the tidy table as Parquet (pyarrow); returns the path."""
        p = Path(path)
        self.to_pandas().to_parquet(p, index=False)
        return p

    def summary(self) -> pd.DataFrame:
        """Per configuration: runs, solved, success rate, median and IQR of length (solved
        runs) and planning time (all runs). See :func:`.stats.summarize`."""
        from .stats import summarize

        return summarize(self.to_pandas(), [c.label for c in self.configs])

    def wilcoxon(self, metrics: Sequence[str] = ("length_m", "time_ms")) -> pd.DataFrame:
        """Paired Wilcoxon signed-rank tests between every two configurations on the runs
        both solved. See :func:`.stats.paired_wilcoxon`."""
        from .stats import paired_wilcoxon

        return paired_wilcoxon(self.to_pandas(), [c.label for c in self.configs], metrics)

    # ------------------------------------------------------------------ files
    def figures(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """Time-vs-length scatter and box plots as PNG files in ``out_dir``."""
        from .plots import save_figures

        return save_figures(self.to_pandas(), [c.label for c in self.configs], Path(out_dir))

    def write_ompl_logs(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """OMPL benchmark logs (one experiment per scenario) in ``out_dir``."""
        from .ompl_log import write_logs

        return write_logs(self, Path(out_dir))

    def ompl_database(self, db_path: str | os.PathLike[str],
                      log_dir: str | os.PathLike[str] | None = None) -> Path:
        """Write the OMPL logs and load them with ``ompl_benchmark_statistics`` into an
        SQLite database (the one Planner Arena reads)."""
        from .ompl_log import build_database

        db = Path(db_path)
        logs = self.write_ompl_logs(log_dir if log_dir is not None else db.parent / "ompl")
        return build_database(logs, db)

    def save(self, out_dir: str | os.PathLike[str], *, figures: bool = True,
             ompl: bool = True) -> dict[str, Any]:
        """Write results.csv, results.parquet, summary.csv, wilcoxon.csv, figures, the OMPL
        logs and benchmark.db into ``out_dir``; returns what was written by kind (with
        ``ompl_db_error`` instead of ``ompl_db`` when the database could not be built)."""
        out = Path(out_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"--out {out}: cannot create directory ({exc.strerror})") from None
        written: dict[str, Any] = {
            "results_csv": self.to_csv(out / "results.csv"),
            "results_parquet": self.to_parquet(out / "results.parquet"),
        }
        p = out / "summary.csv"
        self.summary().to_csv(p, index=False)
        written["summary_csv"] = p
        p = out / "wilcoxon.csv"
        self.wilcoxon().to_csv(p, index=False)
        written["wilcoxon_csv"] = p
        if figures:
            written["figures"] = self.figures(out / "figures")
        if ompl:
            logs = self.write_ompl_logs(out / "ompl")
            written["ompl_logs"] = logs
            from ..errors import UTMError
            from .ompl_log import build_database

            try:
                written["ompl_db"] = build_database(logs, out / "benchmark.db")
            except UTMError as exc:  # OMPL absent: the logs and everything else still stand
                written["ompl_db_error"] = str(exc)
        return written
