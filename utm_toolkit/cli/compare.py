"""`utm compare`: run planners over start/goal pairs, write the result files, print the summary;
the work is in :mod:`utm_toolkit.compare`."""

from __future__ import annotations

import argparse
import math
from typing import Any

from ..errors import InputError
from ..io.limits import (
    MAX_MARGIN_M,
    MAX_PAIRS,
    MAX_RESOLUTION_M,
    MAX_RUNS,
    MAX_SEED,
    MAX_TIME_BUDGET_S,
    MIN_RESOLUTION_M,
)
from ._common import (
    WORLD_HELP,
    add_airspace_argument,
    add_engine_arguments,
    check_arg,
    check_grid_resolution,
    load_source,
    resolution_option,
    split_option,
)


def parse_planner_list(text: str) -> list[tuple[str, dict[str, Any]]]:
    """``"astar3d,astar2d:heuristic=manhattan:reduce=5,rrtconnect"`` -> planner specs.

    Option values stay strings; the planner's option specs coerce and validate them.
    """
    specs: list[tuple[str, dict[str, Any]]] = []
    for item in text.split(","):
        item = item.strip()
        if not item:
            raise InputError(f"--planners {text!r}: empty planner name (expected NAME[:K=V...],"
                             " comma-separated)")
        name, *opts = item.split(":")
        options: dict[str, Any] = {}
        for o in opts:
            kv = split_option(o)
            if kv is None:
                raise InputError(f"--planners: option {o!r} of {name!r} is not KEY=VALUE")
            options[kv[0]] = kv[1]
        specs.append((name.strip(), options))
    return specs


def _cmd_compare(args: argparse.Namespace) -> int:
    import functools
    import sys

    from ..compare import load_pairs_file
    from ..compare.pipeline import run_comparison

    if args.margin is not None and args.regulation is not None:
        raise InputError("give --margin or --regulation, not both")
    if args.resume and args.overwrite:
        raise InputError("give --resume or --overwrite, not both")
    runner = None
    if args.workers is not None or args.scheduler is not None:
        from ..studies.engine import check_address, check_workers
        from ..studies.run import run_comparison_on_engine

        check_workers(args.workers)
        if args.scheduler is not None:
            check_address(args.scheduler)
        check_arg(args, "connect_timeout", 0.0, 600.0, lo_open=True, unit="s")
        runner = functools.partial(run_comparison_on_engine, workers=args.workers,
                                   scheduler=args.scheduler,
                                   connect_timeout_s=args.connect_timeout)
    margin = check_arg(args, "margin", 0.0, MAX_MARGIN_M, unit="m") or 0.0
    check_arg(args, "time_budget", 0.0, MAX_TIME_BUDGET_S, lo_open=True, unit="s")
    runs = check_arg(args, "runs", 1, MAX_RUNS, integer=True)
    if args.pairs_file is None:
        check_arg(args, "pairs", 1, MAX_PAIRS, integer=True)
    check_arg(args, "seed", 0, MAX_SEED - runs + 1, integer=True)
    # Planners first: a typo should not wait for a world to load.
    specs = parse_planner_list(args.planners)
    res = check_arg(args, "resolution", MIN_RESOLUTION_M, MAX_RESOLUTION_M, unit="m")
    if res is not None:  # the grid planners' (and OMPL's lattice) cell size, unless a
        for name, opts in specs:  # planner's own option says
            option = resolution_option(name)
            if option is not None:
                opts.setdefault(option, res)
    pairs: Any = args.pairs
    if args.pairs_file is not None:
        pairs = load_pairs_file(args.pairs_file)

    def world() -> Any:
        source = load_source(args)
        check_grid_resolution(source, res)
        return source

    run = run_comparison(
        world, specs, args.out, pairs=pairs, runs=runs, seed=args.seed, margin_m=margin,
        regulation=args.regulation, time_budget_s=args.time_budget, airspace=args.airspace,
        smooth=args.smooth, mode="resume" if args.resume else
        "overwrite" if args.overwrite else "new", runner=runner,
        progress=not args.no_progress, figures=not args.no_figures,
        pairs_name=f"{args.pairs_file} pair")
    print(f"airspace {run.airspace}" + ("" if args.smooth else
                                         ", routes as planned (--no-smooth)"))
    print(format_summary(run.result.summary()))
    if run.nothing_left:
        print(f"nothing left to run: the {run.runs_total} runs in {args.out}/ were all "
              "finished before; its files are unchanged")
        return 0
    written = run.written
    print(f"wrote {args.out}/: results.csv results.parquet routes.jsonl summary.csv wilcoxon.csv"
          + (" figures/" if not args.no_figures else "") + " ompl/"
          + (" benchmark.db" if "ompl_db" in written else "") + " manifest.json")
    if "ompl_db_error" in written:
        print(f"utm compare: warning: {written['ompl_db_error']}", file=sys.stderr)
    return 0


def format_summary(df: Any) -> str:
    """The summary table as fixed-width text."""
    head = (f"{'planner':<34} {'runs':>5} {'ok':>5} {'success':>8} {'length m':>10} "
            f"{'IQR':>8} {'time ms':>10} {'IQR':>9}")
    lines = [head, "-" * len(head)]

    def f(v: float, w: int, d: int) -> str:
        return f"{v:>{w}.{d}f}" if math.isfinite(v) else f"{'-':>{w}}"

    for r in df.itertuples():
        lines.append(
            f"{r.config:<34} {r.runs:>5d} {r.solved:>5d} {f(r.success_rate * 100, 7, 1)}% "
            f"{f(r.length_median_m, 10, 1)} {f(r.length_iqr_m, 8, 1)} "
            f"{f(r.time_median_ms, 10, 2)} {f(r.time_iqr_ms, 9, 2)}")
    return "\n".join(lines)


def add(sub: argparse._SubParsersAction) -> None:
    """Register `utm compare`."""
    p = sub.add_parser(
        "compare", help="compare planners over random or given start/goal pairs",
        description="Run planners over start/goal pairs and write the tidy results table "
                    "(CSV, Parquet), a summary, paired Wilcoxon tests, figures and an OMPL "
                    "benchmark database.")
    p.add_argument("--world", metavar="SRC", help=WORLD_HELP)
    add_airspace_argument(p)
    p.add_argument("--planners", required=True, metavar="LIST",
                   help="comma-separated planners, each NAME or NAME:KEY=VALUE[:KEY=VALUE], "
                        "e.g. astar3d,astar2d:heuristic=manhattan,rrtconnect")
    p.add_argument("--pairs", type=int, default=10, metavar="N",
                   help="random valid ground start/goal pairs (default 10)")
    p.add_argument("--pairs-file", metavar="F",
                   help="start/goal pairs: JSON [[[sx,sy,sz],[gx,gy,gz]],...] or lines "
                        "sx,sy,sz,gx,gy,gz (replaces --pairs)")
    p.add_argument("--runs", type=int, default=1, metavar="R",
                   help="runs per planner and pair (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed for pairs and runs (default 0)")
    p.add_argument("--margin", type=float, default=None, metavar="M",
                   help="minimum clearance from buildings (m, default 0)")
    p.add_argument("--resolution", type=float, metavar="M",
                   help="cell size (m) of the grid planners' raster and of the OMPL "
                        "planners' lattice validity (default 1; a map stack keeps its own)")
    p.add_argument("--regulation", metavar="NAME",
                   help="regulation profile giving per-building margins")
    p.add_argument("--time-budget", type=float, default=10.0, metavar="S",
                   help="planning time budget per run (s, default 10)")
    p.add_argument("--out", required=True, metavar="DIR",
                   help="output directory: empty or new (see --resume, --overwrite); each "
                        "finished run is appended to DIR/routes.jsonl as it ends and "
                        "DIR/manifest.json says whether the comparison completed")
    add_engine_arguments(p, default="in this process, one run at a time (the cleanest "
                            "timing); with --workers N or --scheduler the runs go to the "
                            "study engine (Dask on 127.0.0.1), like utm sweep")
    add_folder_arguments(p, "comparison", "same world, pairs, planners, runs, seed...")
    p.set_defaults(func=_cmd_compare)


def add_folder_arguments(p: argparse.ArgumentParser, what: str, same: str) -> None:
    """What `utm compare` and `utm sweep` share about their journalled --out folder and the
    engine: --resume, --overwrite, --connect-timeout, --no-figures, --no-progress."""
    p.add_argument("--resume", action="store_true",
                   help=f"continue the unfinished {what} in --out ({same}), skipping the "
                        f"runs it holds; a finished {what} has nothing left to run (exit 0)")
    p.add_argument("--overwrite", action="store_true",
                   help=f"replace the {what} in --out (only a {what}'s own files are "
                        "removed)")
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="how long to wait for --scheduler and its handshake (s, default 5)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
