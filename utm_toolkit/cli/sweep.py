"""`utm sweep`: run a study file on the study engine; the work is in
:mod:`utm_toolkit.studies`."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from ._common import add_engine_arguments, check_arg


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm sweep`."""
    p = sub.add_parser(
        "sweep", help="run a study (planners or traffic over a parameter grid) on Dask",
        description="Run a study file: every combination of its parameter grid, on a Dask "
                    "cluster on 127.0.0.1 (or --scheduler). Each finished run is kept in "
                    "DIR/runs/ as it finishes; --resume continues a killed study; at the end "
                    "DIR holds results.parquet/.csv, summary.csv, wilcoxon.csv, figures/ "
                    "(and routes.jsonl for planners). See utm_toolkit/studies/README.md.")
    p.add_argument("study", metavar="STUDY.yaml", help="the study file")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output folder (new or empty; or the interrupted study's with "
                        "--resume)")
    add_engine_arguments(p)
    from .compare import add_folder_arguments

    add_folder_arguments(p, "study", "the same study file's worlds, grid, seeds...")
    p.set_defaults(func=_cmd_sweep)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from ..errors import InputError
    from ..studies.engine import check_address, check_workers
    from ..studies.run import run_study
    from ..studies.spec import load_study

    if args.resume and args.overwrite:
        raise InputError("give --resume or --overwrite, not both")
    check_workers(args.workers)
    if args.scheduler is not None:
        check_address(args.scheduler)
    check_arg(args, "connect_timeout", 0.0, 600.0, lo_open=True, unit="s")
    study = load_study(args.study)
    try:
        res = run_study(study, args.out, workers=args.workers, scheduler=args.scheduler,
                        resume=args.resume, progress=not args.no_progress,
                        figures=not args.no_figures, connect_timeout_s=args.connect_timeout,
                        overwrite=args.overwrite)
    except KeyboardInterrupt:
        print(f"utm sweep: interrupted; the finished runs are kept in {args.out}/runs "
              "(--resume continues)", file=sys.stderr)
        return 130
    lost = [f for f in res.failures if f.get("kind") == "lost_attempt"]
    if lost:
        print(f"utm sweep: warning: {len(lost)} task attempt(s) lost with their worker and "
              f"retried (see {args.out}/failures.jsonl)", file=sys.stderr)
    if not res.complete:
        failed = res.outcome.failed_tasks
        why = f" (task {failed[0]['task']}: {failed[0]['error']})" if failed else ""
        print(f"utm sweep: error: {len(failed)} task(s) failed after their retries{why}; "
              f"{res.runs_done} of {res.runs_total} runs are kept in {args.out}/runs; "
              "--resume runs the others", file=sys.stderr)
        return 1
    print(format_study(res))
    if res.nothing_left:
        print(f"nothing left to run: the {res.runs_total} runs in {args.out}/ were all "
              "finished before; its files are unchanged")
        return 0
    print(f"wrote {args.out}/: " + " ".join(f + ("/" if f == "figures" else "")
                                            for f in res.files) + " runs/ study.json")
    return 0


def format_study(res: Any) -> str:
    """The summary tables as text: per cell for planners, per demand axis for traffic."""
    from ..studies.spec import PlannerStudy
    from .compare import format_summary

    s = res.summary
    w = res.engine.get("workers")
    lines = [f"study {res.study.name}: {res.runs_total} runs"
             + (f" on {w} worker(s)" if w else ", every one finished before")]
    if isinstance(res.study, PlannerStudy):
        for cell in res.plan.cells:
            lines += ["", f"cell {cell.index:03d}: {cell.label}",
                      format_summary(s[s["cell"] == cell.index])]
        return "\n".join(lines)
    head = (f"{'strategy':<28} {'flights':>7} {'runs':>5} {'conflicts':>9} {'LoS':>6} "
            f"{'delay s':>8} {'accepted':>8}")
    for (world, margin, h, v), g in s.groupby(["world", "margin_m", "separation_h_m",
                                                "separation_v_m"], sort=False):
        lines += ["", f"{world}: margin {margin:g} m, separation H {h:g} m, V {v:g} m",
                  head, "-" * len(head)]
        for r in g.itertuples():
            lines.append(f"{r.config:<28} {r.flights:>7d} {r.runs:>5d} "
                         f"{_f(r.conflict_pairs_median, 9, 1)} {_f(r.los_events_median, 6, 1)} "
                         f"{_f(r.delay_mean_s_median, 8, 1)} "
                         f"{_f(r.acceptance_rate_median * 100, 7, 1)}%")
    return "\n".join(lines)


def _f(v: float, w: int, nd: int) -> str:
    return f"{'n/a':>{w}}" if v != v else f"{v:>{w}.{nd}f}"
