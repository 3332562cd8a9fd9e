"""A study's tables: the rows of its runs as Parquet parts, the final results, summaries and
paired tests per cell (through :mod:`utm_toolkit.compare.stats`), and its figures."""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..compare.results import COLUMNS
from .tasks import TRAFFIC_COUNTS, TRAFFIC_METRICS

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd
    import pyarrow as pa

    from ..compare.results import ComparisonResult
    from .plan import StudyPlan

#: Columns a planner study adds in front of compare's tidy columns.
PLANNER_CELL_COLUMNS = ("cell", "world", "margin_m", "regulation")
#: Columns a traffic study's cell contributes.
TRAFFIC_CELL_COLUMNS = ("cell", "world", "margin_m", "regulation", "separation_h_m",
                        "separation_v_m", "flights", "constraints", "publish_shift_s")
TRAFFIC_RUN_COLUMNS = ("strategy", "config", "options", "run", "seed", "status", "message")
#: Traffic metrics the summary reports (median and quartiles over a cell's repetitions).
TRAFFIC_SUMMARY = ("conflict_pairs", "los_events", "delay_mean_s", "acceptance_rate",
                   "flights_rejected", "throughput_per_h", "planning_time_s")
#: Traffic metrics compared between strategies by paired Wilcoxon tests.
TRAFFIC_TESTS = ("conflict_pairs", "los_events", "delay_mean_s", "flights_rejected")

_INT = ("i", "cell", "run", "seed", "expansions", "flights") + TRAFFIC_COUNTS
_FLOAT = ("margin_m", "length_m", "time_ms", "min_clearance_m", "separation_h_m",
          "separation_v_m", "acceptance_rate", "publish_shift_s") + tuple(m for m in TRAFFIC_METRICS
                                                       if m not in TRAFFIC_COUNTS)


def part_columns(kind: str) -> tuple[str, ...]:
    """The columns of a task's Parquet part (``i`` is the run's index in the plan)."""
    if kind == "planners":
        return ("i", *PLANNER_CELL_COLUMNS, *COLUMNS, "line")
    return ("i", *TRAFFIC_CELL_COLUMNS, *TRAFFIC_RUN_COLUMNS, *TRAFFIC_METRICS,
            "acceptance_rate", "metrics_json")


def schema(kind: str) -> pa.Schema:
    """One explicit schema per kind, so every part of a dataset has the same one (a column
    that is null in one task's rows keeps its type)."""
    import pyarrow as pa

    def typ(c: str) -> pa.DataType:
        return pa.int64() if c in _INT else pa.float64() if c in _FLOAT else pa.string()

    return pa.schema([(c, typ(c)) for c in part_columns(kind)])


def part_table(plan: StudyPlan, rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    """Rows ``{"i", "line"}`` (planners) or ``{"i", "row"}`` (traffic) of one task -> its
    Parquet part (sorted by ``i``), with the cell's values filled in from the plan; a
    planner run's row is read from its line (:meth:`RunRecord.from_line`)."""
    import pyarrow as pa

    from ..compare.results import RunRecord

    records = []
    for out in sorted(rows, key=lambda r: int(r["i"])):
        run = plan.runs[int(out["i"])]
        cell = plan.cells[run.cell]
        rec: dict[str, Any] = {"i": run.i, "cell": cell.index, "world": cell.world_name,
                               "margin_m": cell.margin_m, "regulation": cell.regulation}
        if plan.kind == "planners":
            rec.update(RunRecord.from_line(out["line"]).__dict__)
            rec["line"] = json.dumps(out["line"], allow_nan=False)
        else:
            rec.update(separation_h_m=cell.separation[0], separation_v_m=cell.separation[1],
                       flights=cell.flights, constraints=cell.constraints,
                       publish_shift_s=cell.publish_shift_s)
            rec.update(out["row"])
        records.append(rec)
    sch = schema(plan.kind)
    cols = {c: [_cell(r.get(c), sch.field(c).type) for r in records] for c in sch.names}
    return pa.table(cols, schema=sch)


def _cell(v: Any, typ: Any) -> Any:
    import pyarrow as pa

    if v is None:
        return None
    if pa.types.is_floating(typ):
        return float(v)
    if pa.types.is_integer(typ):
        return None if isinstance(v, float) and math.isnan(v) else int(v)
    return str(v)


def read_part(path: Path, kind: str, error: Any = None) -> pa.Table:
    """One task's Parquet part, read back through the input layer: a regular file within
    its size cap, a Parquet table of the kind's schema.

    Raises
    ------
    InputError (or ``error``)
        Naming the part and what is wrong (not a regular file, truncated, other columns).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    from ..errors import InputError
    from ..io.inputs import read_bytes

    err = error or InputError
    data = read_bytes(path, "Parquet part", error=err)
    try:
        table = pq.read_table(pa.BufferReader(data))
        return table.select(list(schema(kind).names)).cast(schema(kind))
    except (pa.ArrowException, KeyError, ValueError, TypeError, OSError) as exc:
        first = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise err(f"{path}: not a Parquet part of a {kind} study ({type(exc).__name__}: "
                  f"{first})") from None


def read_parts(parts: Sequence[Path], kind: str) -> pd.DataFrame:
    """Every part's rows (:func:`read_part`), in the plan's order (by ``i``)."""
    import pandas as pd
    import pyarrow as pa

    sch = schema(kind)
    if not parts:
        return sch.empty_table().to_pandas()
    table = pa.concat_tables([read_part(p, kind) for p in parts])
    df = table.to_pandas(types_mapper={pa.int64(): pd.Int64Dtype()}.get)
    df = df.sort_values("i", kind="stable").drop_duplicates("i").reset_index(drop=True)
    for c in ("i", "cell", "run", "seed"):
        df[c] = df[c].astype("int64")
    return df


# ----------------------------------------------------------------------------- planners
def planner_results(df: pd.DataFrame) -> pd.DataFrame:
    """The final results table: the cell's columns then compare's tidy columns."""
    out = df[list(PLANNER_CELL_COLUMNS) + list(COLUMNS)].copy()
    out["expansions"] = out["expansions"].astype("Int64")
    return out


def comparison(df: pd.DataFrame, configs: Sequence[Any], runs: int, seed: int,
               time_limit_s: float) -> ComparisonResult:
    """One cell's rows (``df`` filtered to it) as the
    :class:`~utm_toolkit.compare.ComparisonResult` that :func:`utm_toolkit.compare.compare`
    returns."""
    from ..compare.results import ComparisonResult, RunRecord

    rows, routes = [], []
    for text in df["line"]:
        line = json.loads(text)
        rows.append(RunRecord.from_line(line))
        routes.append(line)
    names = list(dict.fromkeys(df["scenario"]))
    return ComparisonResult(rows=tuple(rows), configs=tuple(configs), scenarios=tuple(names),
                            runs=runs, seed=seed, time_limit_s=time_limit_s,
                            routes=tuple(routes))


def _missing(v: Any) -> bool:
    import pandas as pd

    return v is None or bool(pd.isna(v))


def planner_tables(df: pd.DataFrame, plan: StudyPlan, labels: Sequence[str]
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(summary, wilcoxon)``: :func:`~utm_toolkit.compare.stats.summarize` and
    :func:`~utm_toolkit.compare.stats.paired_wilcoxon` per cell, the cell's columns in
    front."""
    import pandas as pd

    from ..compare.stats import paired_wilcoxon, summarize

    summaries, tests = [], []
    for cell in plan.cells:
        sub = df[df["cell"] == cell.index]
        head = {"cell": cell.index, "world": cell.world_name, "margin_m": cell.margin_m,
                "airspace": cell.airspace, "regulation": cell.regulation}
        summaries.append(_prepend(summarize(sub, labels), head))
        tests.append(_prepend(paired_wilcoxon(sub, labels), head))
    return pd.concat(summaries, ignore_index=True), pd.concat(tests, ignore_index=True)


def planner_figures(df: pd.DataFrame, plan: StudyPlan, labels: Sequence[str], out_dir: Path
                    ) -> list[Path]:
    """compare's figures (time vs length, box plots) per cell, in ``out_dir/<cell>/``."""
    from ..compare.plots import save_figures

    paths: list[Path] = []
    for cell in plan.cells:
        sub = df[df["cell"] == cell.index]
        paths += save_figures(sub, labels, out_dir / slug(cell.index, cell.label))
    return paths


def routes_lines(df: pd.DataFrame) -> str:
    """``routes.jsonl``: each run's line (scenario, planner, config, run, seed, options,
    airspace, ``utm plan --json`` fields) with its cell's values."""
    out = []
    for rec in df[["line", *PLANNER_CELL_COLUMNS]].to_dict("records"):
        line = json.loads(rec.pop("line"))
        rec = {k: (None if _missing(v) else v) for k, v in rec.items()}
        rec["cell"] = int(rec["cell"])
        out.append(json.dumps({**rec, **line}, allow_nan=False) + "\n")
    return "".join(out)


# ----------------------------------------------------------------------------- traffic
def traffic_results(df: pd.DataFrame) -> pd.DataFrame:
    """The results table of a traffic study's runs (the part columns a reader wants)."""
    cols = [c for c in part_columns("traffic") if c not in ("i", "metrics_json")]
    return df[cols].copy()


def traffic_tables(df: pd.DataFrame, plan: StudyPlan, labels: Sequence[str]
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """``(summary, wilcoxon)``: per cell and strategy the median and quartiles of the
    :data:`TRAFFIC_SUMMARY` metrics over its repetitions; paired Wilcoxon tests between
    strategies on the same demands (pairs: demand level and repetition) per world, margin
    and separation."""
    import pandas as pd

    from ..compare.stats import paired_wilcoxon
    from .plots import quartiles

    rows = []
    for cell in plan.cells:
        sub = df[df["cell"] == cell.index]
        for label in labels:
            s = sub[sub["config"] == label]
            ok = s[s["status"] == "ok"]
            r: dict[str, Any] = {
                "cell": cell.index, "world": cell.world_name, "margin_m": cell.margin_m,
                "regulation": cell.regulation,
                "separation_h_m": cell.separation[0], "separation_v_m": cell.separation[1],
                "flights": cell.flights,
                **({} if cell.constraints is None else {
                    "constraints": cell.constraints, "publish_shift_s": cell.publish_shift_s}),
                "config": label,
                "strategy": s["strategy"].iloc[0] if len(s) else label.split("[")[0],
                "runs": len(s), "ok": len(ok)}
            for m in TRAFFIC_SUMMARY:
                q1, med, q3 = quartiles(ok[m].to_numpy(dtype=float, na_value=np.nan))
                r.update({f"{m}_median": med, f"{m}_q1": q1, f"{m}_q3": q3})
            rows.append(r)
    summary = pd.DataFrame(rows)
    tests = []
    for key, group in _traffic_groups(plan).items():
        sub = df[df["cell"].isin(group)].copy()
        sub["scenario"] = "flights=" + sub["flights"].astype(str)
        if sub["constraints"].notna().any():  # pairs: the same demand and the same day
            sub["scenario"] += (" " + sub["constraints"].astype(str) + " shift="
                                + sub["publish_shift_s"].astype(str))
        sub["status"] = np.where(sub["status"] == "ok", "solved", "failed")
        w = paired_wilcoxon(sub, labels, TRAFFIC_TESTS)
        world, margin, reg, (h, v) = key
        tests.append(_prepend(w, {"world": world, "margin_m": margin, "regulation": reg,
                                  "separation_h_m": h, "separation_v_m": v}))
    return summary, pd.concat(tests, ignore_index=True)


def _traffic_groups(plan: StudyPlan) -> dict[tuple[Any, ...], list[int]]:
    """Cells by (world, margin, regulation, separation): one demand axis each."""
    groups: dict[tuple[Any, ...], list[int]] = {}
    for c in plan.cells:
        groups.setdefault((c.world_name, c.margin_m, c.regulation, c.separation),
                          []).append(c.index)
    return groups


def traffic_figures(df: pd.DataFrame, plan: StudyPlan, labels: Sequence[str], out_dir: Path
                    ) -> list[Path]:
    """The capacity plot (conflicts, delay and rejections against demand, one line per
    strategy) for each world, margin and separation."""
    from .plots import capacity_figure

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for k, ((world, margin, reg, (h, v)), cells) in enumerate(_traffic_groups(plan).items()):
        sub = df[df["cell"].isin(cells)]
        rule = f"regulation {reg}" if reg else f"margin {margin:g} m"
        title = f"{world}: {rule}, separation H {h:g} m, V {v:g} m"
        name = slug(k, f"capacity {world} margin={margin:g} {reg or ''} sep={h:g},{v:g}")
        paths.append(capacity_figure(sub, labels, title, out_dir / f"{name}.png"))
    return paths


# ----------------------------------------------------------------------------- helpers
def _prepend(df: pd.DataFrame, head: Mapping[str, Any]) -> pd.DataFrame:
    df = df.copy()
    for k, (col, val) in enumerate(head.items()):
        df.insert(k, col, [val] * len(df))
    return df


def slug(index: int, label: str) -> str:
    """A file name for a cell: its index and its label's safe characters."""
    text = re.sub(r"[^A-Za-z0-9.=,+-]+", "_", label).strip("_")[:80]
    return f"{index:03d}_{text}"
