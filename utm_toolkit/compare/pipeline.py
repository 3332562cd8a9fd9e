"""A whole comparison into its folder (``utm compare --out``): the API the command calls.

:func:`run_comparison` checks the planners and the size of the comparison, then the output
folder (before any world is loaded), loads the world, draws or checks the pairs, and runs
every run through a *runner* (:func:`~.run.compare` in this process by default; the study
engine's ``run_comparison_on_engine`` on Dask) that hands each finished run to the folder's
run log as it ends; at the end it writes the result files and marks the folder complete.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from ..errors import InputError, Terminated, UTMError
from ..io.journal import Mode
from ..io.limits import MAX_RUNS
from .folder import RUN_LOG, RunFolder
from .results import ComparisonResult
from .run import PlannerSpec, RunLines, normalize_planners
from .scenario import Point3, check_pairs, random_pairs, scenarios_from_pairs


class Runner(Protocol):
    """What runs a comparison's runs: :func:`~.run.compare`'s signature."""

    def __call__(self, scenarios: Sequence[Any], planners: Sequence[Any], *, runs: int,
                 seed: int, smooth: bool, progress: bool, done: RunLines,
                 on_run: Callable[[dict[str, Any]], None]) -> ComparisonResult: ...


@dataclass(frozen=True)
class ComparisonRun:
    """What :func:`run_comparison` did."""

    result: ComparisonResult
    out: Path
    #: The files written by kind (:func:`~.export.save`); empty when nothing was left.
    written: dict[str, Any]
    airspace: str
    runs_total: int
    #: Runs planned now (0 when a complete folder was resumed: nothing was left to do).
    runs_new: int

    @property
    def nothing_left(self) -> bool:
        """A resumed folder that was already complete (its files were left as they were)."""
        return not self.written


def run_comparison(
    world: Any, planners: Sequence[PlannerSpec], out: str | os.PathLike[str], *,
    pairs: int | Sequence[tuple[Point3, Point3]] = 10, runs: int = 1, seed: int = 0,
    margin_m: float = 0.0, regulation: str | None = None, time_budget_s: float = 10.0,
    airspace: str = "levels", smooth: bool = True, mode: Mode = "new",
    runner: Runner | None = None, progress: bool = False, figures: bool = True,
    pairs_name: str = "pair",
) -> ComparisonRun:
    """Run a comparison into the folder ``out`` (see :mod:`.folder` for its files).

    Parameters
    ----------
    world
        A ``Source`` (world and/or grid), or a function returning one, called once the
        folder has been checked (a bad ``out`` is found before a slow world loads).
    planners
        As :func:`~.run.compare`.
    pairs
        How many random valid ground pairs to draw (seed ``seed``), or the pairs.
    runs, seed, margin_m, regulation, time_budget_s, airspace, smooth
        The comparison (recorded in the manifest's ``spec``; a resume must ask for the
        same).
    mode
        ``"new"``, ``"resume"`` or ``"overwrite"`` (:class:`~.folder.RunFolder`).
    runner
        What runs the runs (default :func:`~.run.compare`, here, one at a time).
    progress, figures
        A progress bar on stderr; the PNG figures.
    pairs_name
        What a pair is called in messages (e.g. the pairs file's name).

    Raises
    ------
    UTMError
        Bad planners, a comparison of more than ``MAX_RUNS`` runs, a folder that cannot
        hold it, a world or pairs that do not load or validate; before any run.
    KeyboardInterrupt, Terminated
        With a note saying how many runs are kept in the run log.
    """
    from ..planners.base import Airspace
    from .run import compare

    configs = normalize_planners(planners)
    air = Airspace.parse(airspace)
    n_pairs = pairs if isinstance(pairs, int) else len(pairs)
    if isinstance(n_pairs, bool) or n_pairs < 1:
        raise InputError(f"pairs {n_pairs!r}: expected at least one pair")
    if n_pairs * len(configs) * runs > MAX_RUNS:
        raise InputError(f"{n_pairs} pairs x {len(configs)} planners x {runs} runs is more "
                         f"than the {MAX_RUNS} runs a comparison may have")
    folder = RunFolder(out, mode)
    try:
        source = world() if callable(world) else world
        space = source.grid if source.grid is not None else source.world
        if isinstance(pairs, int):
            drawn = random_pairs(space, pairs, seed, margin_m, regulation=regulation)
        else:
            drawn = list(pairs)
            check_pairs(space, drawn, margin_m, regulation, what=pairs_name)
        scenarios = scenarios_from_pairs(drawn, grid=source.grid, world=source.world,
                                         margin_m=margin_m, regulation=regulation,
                                         time_budget_s=time_budget_s, airspace=air)
        spec = {"world": source.name, "pairs": [list(map(list, p)) for p in drawn],
                "planners": [[c.name, dict(c.options)] for c in configs], "runs": runs,
                "seed": seed, "margin_m": margin_m, "regulation": regulation,
                "time_budget_s": time_budget_s, "airspace": str(air), "smooth": bool(smooth)}
        total = len(scenarios) * len(configs) * runs
        with folder:
            done = folder.start(spec, total)
            if folder.complete:
                keys = {(s.name, c.label, r) for s in scenarios for c in configs
                        for r in range(runs)}
                if set(done) != keys:
                    raise InputError(f"{folder.log_path}: its runs are not those of this "
                                     "comparison; choose another folder (or --overwrite)")
                result = compare(scenarios, configs, runs=runs, seed=seed, warmup=False,
                                 done=done)
                return ComparisonRun(result, folder.path, {}, str(air), total, 0)
            try:
                result = (runner or compare)(
                    scenarios, configs, runs=runs, seed=seed, smooth=smooth,
                    progress=progress, done=done, on_run=folder.record)
            except (KeyboardInterrupt, Terminated) as exc:
                exc.add_note(f"{folder.n_done} of {total} runs kept in "
                             f"{folder.path / RUN_LOG}; the folder is marked incomplete "
                             "(--resume continues it)")
                raise
            except UTMError:
                if mode != "resume" and folder.n_done == 0:
                    folder.abandon()  # nothing ran (an unreachable engine): nothing to keep
                raise
            written = folder.finish(result, figures=figures)
        return ComparisonRun(result, folder.path, written, str(air), total,
                             total - len(done))
    finally:
        folder.discard_unstarted()
