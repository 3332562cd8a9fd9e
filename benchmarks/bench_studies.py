"""Studies on the engine: runs per second against the serial compare() loop on the same
study (1 and 2 local workers), the engine's start-up, and its overhead per task; measured in
one run, medians of repeated measurements."""

from __future__ import annotations

import shutil
import statistics
import tempfile
import time
from pathlib import Path


def _study(pairs: int):
    from utm_toolkit.studies.spec import parse_study

    return parse_study({"study": "bench", "kind": "planners", "worlds": ["city:7:300"],
                        "planners": ["astar3d", "astar2d"], "grid": {"margin_m": [2]},
                        "pairs": pairs, "runs": 2, "seed": 1, "batch": "auto"})


def run(quick: bool = False) -> str:
    from utm_toolkit.compare import compare, scenarios_from_pairs
    from utm_toolkit.planners._template import DirectRoute
    from utm_toolkit.studies.engine import Engine
    from utm_toolkit.studies.plan import planner_cells
    from utm_toolkit.studies.run import run_comparison_on_engine, run_study

    pairs = 6 if quick else 24
    reps = 1 if quick else 3
    st = _study(pairs)
    specs = [(c.name, dict(c.options)) for c in st.planners]

    def serial_study() -> list:
        # the same study in this process, as `utm compare` would run it: a fresh world
        # (its rasters prepared once), the cell's pairs, compare()
        src = st.worlds[0].load()
        cell = planner_cells(st, [src])[0]
        scs = scenarios_from_pairs(cell.pairs, world=src.world, margin_m=cell.margin_m)
        compare(scs, specs, runs=st.runs, seed=st.seed)
        return scs

    import os

    import psutil

    scs = serial_study()  # warm: kernels loaded in this process, as in warm workers
    n_runs = len(scs) * len(specs) * st.runs
    c0 = time.process_time()
    serial = statistics.median(_timed(serial_study) for _ in range(reps))
    serial_cpu = (time.process_time() - c0) / reps
    tmp = Path(tempfile.mkdtemp(prefix="bench-studies-"))
    rows = [("serial compare()", "", serial, n_runs / serial, serial_cpu)]
    me = psutil.Process()

    def cpu(pids: list[int]) -> float:
        # user + system CPU seconds of this process and the workers
        total = sum(me.cpu_times()[:2])
        for pid in pids:
            total += sum(psutil.Process(pid).cpu_times()[:2])
        return total
    try:
        overhead = None
        for n in (1, 2):
            t0 = time.perf_counter()
            with Engine(n, log_dir=tmp / f"logs{n}") as eng:
                start_s = time.perf_counter() - t0

                def once(k: int, eng: Engine = eng, n: int = n) -> float:
                    out = tmp / f"w{n}-{k}"
                    t = time.perf_counter()
                    run_study(st, out, engine=eng, figures=False)
                    dt = time.perf_counter() - t
                    shutil.rmtree(out)
                    return dt

                cold = once(-1)  # the workers' first study: imports, kernels, rasters
                pids = list(eng.worker_pids().values())
                c0 = cpu(pids)
                warm = statistics.median(once(k) for k in range(reps))
                used = (cpu(pids) - c0) / reps
                rows.append((f"engine, {n} worker(s)", f"start {start_s:.1f} s, first study "
                             f"{cold:.1f} s", warm, n_runs / warm, used))
                if n == 1:
                    overhead = _overhead(eng, scs, DirectRoute, reps, run_comparison_on_engine)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    lines = [f"study: city:7:300, astar3d + astar2d, margin 2 m, {pairs} pairs x 2 runs = "
             f"{n_runs} runs; both sides load the world and draw the pairs; the engine's "
             "warm workers (second study on the cluster) prepare their own rasters, and its "
             "journals, parts and final tables are included",
             f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (other "
             "processes share them: wall-clock speed-up needs idle cores; CPU per run does "
             "not)",
             f"{'runner':<22} {'wall s':>8} {'runs/s':>8} {'x serial':>9} {'CPU ms/run':>11}"
             "  notes"]
    for name, note, wall, rate, cpu_s in rows:
        lines.append(f"{name:<22} {wall:>8.2f} {rate:>8.1f} {rate / rows[0][3]:>9.2f} "
                     f"{cpu_s / n_runs * 1e3:>11.1f}  {note}")
    if overhead is not None:
        per_task, per_run = overhead
        lines.append(f"engine overhead per task (1 worker, DirectRoute runs of ~0 ms): "
                     f"{per_task * 1e3:.1f} ms; per run inside a task {per_run * 1e3:.2f} ms")
    return "\n".join(lines)


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def _overhead(eng, scs, planner, reps: int, run_on_engine) -> tuple[float, float]:
    """Seconds per task: the same M near-free runs as M tasks and as one task; and the
    remaining cost per run inside one task (the event it sends, its row)."""
    m = 48
    runs = m // len(scs)
    one = statistics.median(_timed(lambda: run_on_engine(scs, [planner], runs=runs,
                                                         engine=eng, batch=m))
                            for _ in range(reps))
    many = statistics.median(_timed(lambda: run_on_engine(scs, [planner], runs=runs,
                                                          engine=eng, batch=1))
                             for _ in range(reps))
    n = runs * len(scs)
    return (many - one) / (n - 1), one / n
