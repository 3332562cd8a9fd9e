"""A comparison's results as data: one :class:`RunRecord` per run, the tidy table, its summary
and paired tests. Writing them to files is :mod:`utm_toolkit.compare.export`'s job."""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..io.limits import MAX_COORD_M, MAX_RUNS, MAX_SEED, MAX_SUMMED
from ..io.schema import Int, List, Map, Num, Obj, Opt, Str, check_shape
from ..planners.base import Status

#: The statuses a run can end with.
STATUSES = tuple(s.value for s in Status)

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from .run import PlannerConfig

#: Columns of the tidy table, in order.
COLUMNS = ("scenario", "planner", "config", "options", "run", "seed", "status", "length_m",
           "time_ms", "expansions", "min_clearance_m", "message", "airspace")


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
    airspace: str = "levels"  # the scenario's airspace, as spelt on the command line

    @property
    def key(self) -> tuple[str, str, int]:
        """``(scenario, config, run)``: what identifies a run within a comparison (a resumed
        comparison skips the keys it already has)."""
        return (self.scenario, self.config, self.run)

    @staticmethod
    def from_line(obj: Any, where: str = "run line") -> RunRecord:
        """The record of one run's line (``routes.jsonl``, a study's journal), which carries
        every field of the row: the route's ``utm plan --json`` fields plus ``scenario``,
        ``config``, ``run``, ``seed``, ``options``, ``airspace``. The one reader of a run's
        line: its shape (:data:`RUN_LINE`) is checked before any field is used; the length
        is NaN unless the run is solved, a missing clearance or expansion count is None.

        Raises
        ------
        InputError
            For a line that is not a run's (one line naming ``where`` and the field).
        """
        check_shape(obj, RUN_LINE, where)
        status = obj["status"]
        length = obj.get("length_m")
        exp = obj.get("expansions")
        clr = obj.get("min_clearance_m")
        return RunRecord(
            obj["scenario"], obj["planner"], obj["config"],
            json.dumps(obj["options"], sort_keys=True, default=str), obj["run"], obj["seed"],
            status, float(length) if status == "solved" and length is not None else math.nan,
            float(obj["time_ms"]), exp, None if clr is None else float(clr),
            obj.get("message", ""), obj.get("airspace", "levels"))


#: The shape of a run's line (``routes.jsonl``, a study's journal), checked by
#: :meth:`RunRecord.from_line` before any field is used: times, lengths and clearances
#: finite and within :data:`~utm_toolkit.io.limits.MAX_SUMMED` (they are summed over runs).
RUN_LINE = Obj(
    {"scenario": Str(max_chars=10_000), "planner": Str(max_chars=10_000),
     "config": Str(max_chars=100_000), "run": Int(0, MAX_RUNS), "seed": Int(0, MAX_SEED),
     "options": Map(), "status": Str(STATUSES), "time_ms": Num(0.0, MAX_SUMMED),
     "waypoints": List(List(Num(-MAX_COORD_M, MAX_COORD_M), size=3))},
    optional={"length_m": Opt(Num(0.0, MAX_SUMMED)), "expansions": Opt(Int(0, 2**63 - 1)),
              "min_clearance_m": Opt(Num(-MAX_SUMMED, MAX_SUMMED)),
              "margin_m": Opt(Num(0.0, MAX_SUMMED)), "message": Str(),
              "airspace": Str(max_chars=1000)})


@dataclass(frozen=True)
class ComparisonResult:
    """The runs of a comparison and everything derived from them.

    The file methods (:meth:`to_csv`, :meth:`save`, ...) are shorthands for the functions of
    :mod:`utm_toolkit.compare.export`.
    """

    rows: tuple[RunRecord, ...]
    configs: tuple[PlannerConfig, ...]
    scenarios: tuple[str, ...]
    runs: int
    seed: int
    total_time_s: float = 0.0
    time_limit_s: float = 10.0
    #: One object per run, in row order: scenario, planner, config, run, seed, options,
    #: airspace and the ``utm plan --json`` fields of its route (what ``routes.jsonl``
    #: holds; :meth:`RunRecord.from_line` reads a row back from one).
    routes: tuple[dict[str, Any], ...] = ()

    @property
    def labels(self) -> list[str]:
        """The configurations' labels, in the order they were given."""
        return [c.label for c in self.configs]

    # ------------------------------------------------------------------ tables
    def to_pandas(self) -> pd.DataFrame:
        """The tidy table: one row per run, columns :data:`COLUMNS`."""
        import pandas as pd

        df = pd.DataFrame([r.__dict__ for r in self.rows], columns=list(COLUMNS))
        df["expansions"] = df["expansions"].astype("Int64")
        df["min_clearance_m"] = df["min_clearance_m"].astype(float)
        df["length_m"] = df["length_m"].astype(float)
        return df

    def summary(self) -> pd.DataFrame:
        """Per configuration: runs, solved, success rate, median and IQR of length (solved
        runs) and planning time (all runs). See :func:`.stats.summarize`."""
        from .stats import summarize

        return summarize(self.to_pandas(), self.labels)

    def wilcoxon(self, metrics: Sequence[str] = ("length_m", "time_ms")) -> pd.DataFrame:
        """Paired Wilcoxon signed-rank tests between every two configurations on the runs
        both solved. See :func:`.stats.paired_wilcoxon`."""
        from .stats import paired_wilcoxon

        return paired_wilcoxon(self.to_pandas(), self.labels, metrics)

    # ------------------------------------------------------------------ files (see .export)
    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """:func:`.export.to_csv`."""
        from . import export

        return export.to_csv(self, path)

    def to_parquet(self, path: str | os.PathLike[str]) -> Path:
        """:func:`.export.to_parquet`."""
        from . import export

        return export.to_parquet(self, path)

    def figures(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """:func:`.export.write_figures`."""
        from . import export

        return export.write_figures(self, out_dir)

    def write_ompl_logs(self, out_dir: str | os.PathLike[str]) -> list[Path]:
        """:func:`.export.write_ompl_logs`."""
        from . import export

        return export.write_ompl_logs(self, out_dir)

    def ompl_database(self, db_path: str | os.PathLike[str],
                      log_dir: str | os.PathLike[str] | None = None) -> Path:
        """:func:`.export.ompl_database`."""
        from . import export

        return export.ompl_database(self, db_path, log_dir)

    def save(self, out_dir: str | os.PathLike[str], *, figures: bool = True,
             ompl: bool = True) -> dict[str, Any]:
        """:func:`.export.save`."""
        from . import export

        return export.save(self, out_dir, figures=figures, ompl=ompl)
