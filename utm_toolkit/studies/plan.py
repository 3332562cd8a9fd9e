"""A study expanded: its cells (one per combination of world and grid values), its runs in
one canonical order, and the tasks that group them for the workers.

The canonical order decides the row order of every final table, whatever order the tasks
finish in. A run's index ``i`` in it is its identity in the result store; :func:`digest`
hashes every run's identity so a resumed study can prove it is making the same runs.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .spec import PlannerStudy, TrafficStudy

Point3 = tuple[float, float, float]

#: Auto batching: about this many tasks per worker (balance, and a killed study loses
#: at most the runs in flight), within these bounds of runs per task.
TASKS_PER_WORKER = 8
BATCH_BOUNDS = {"planners": (1, 50), "traffic": (1, 8)}


@dataclass(frozen=True)
class PlannerCell:
    """One world with one margin, airspace and regulation, and its start/goal pairs."""

    index: int
    world: int  # index in study.worlds
    world_name: str
    margin_m: float
    airspace: str
    regulation: str | None
    pairs: tuple[tuple[Point3, Point3], ...]

    @property
    def label(self) -> str:
        """The cell in words: world, margin, airspace and regulation."""
        reg = f" regulation={self.regulation}" if self.regulation else ""
        return f"{self.world_name} margin={self.margin_m:g} airspace={self.airspace}{reg}"


@dataclass(frozen=True)
class TrafficCell:
    """One world with one margin, regulation, separation and demand level."""

    index: int
    world: int
    world_name: str
    margin_m: float
    separation: tuple[float, float]
    flights: int
    regulation: str | None = None
    constraints: str | None = None
    publish_shift_s: float = 0.0

    @property
    def label(self) -> str:
        """The cell in words: world, margin, regulation, separation and demand."""
        reg = f" regulation={self.regulation}" if self.regulation else ""
        day = "" if self.constraints is None else (
            f" constraints={Path(self.constraints).name} shift={self.publish_shift_s:g}")
        return (f"{self.world_name} margin={self.margin_m:g}{reg} "
                f"separation={self.separation[0]:g},{self.separation[1]:g} "
                f"flights={self.flights}{day}")


@dataclass(frozen=True)
class PlannerRun:
    """Run ``run`` (seed ``seed``) of configuration ``config`` on pair ``scenario``."""

    i: int
    cell: int
    scenario: int  # index in the cell's pairs; named pair001, ...
    config: int  # index in study.planners
    run: int
    seed: int

    @property
    def scenario_name(self) -> str:
        """The name of the run's pair (:func:`scenario_name`)."""
        return scenario_name(self.scenario)


@dataclass(frozen=True)
class TrafficRun:
    """Repetition ``run`` (demand seed ``seed``) of strategy ``strategy`` in a cell."""

    i: int
    cell: int
    strategy: int  # index in study.strategies
    run: int
    seed: int


@dataclass(frozen=True)
class Task:
    """Runs that one worker makes in one call: indices into the plan's runs, all of one
    world (and for planner studies one configuration, whose instance they share)."""

    id: int
    world: int
    runs: tuple[int, ...]


@dataclass(frozen=True)
class StudyPlan:
    """A study's cells, runs (canonical order: ``runs[i].i == i``) and tasks."""

    kind: str
    cells: tuple[Any, ...]
    runs: tuple[Any, ...]
    tasks: tuple[Task, ...]
    batch: int

    @property
    def digest(self) -> str:
        """SHA-256 of every run's identity (cell values, pair coordinates, config, run,
        seed) in order, and of the task grouping."""
        h = hashlib.sha256()
        for c in self.cells:
            h.update(json.dumps(_jsonable(c.__dict__), sort_keys=True).encode())
        for r in self.runs:
            h.update(json.dumps(r.__dict__, sort_keys=True).encode())
        for t in self.tasks:
            h.update(json.dumps([t.id, t.world, list(t.runs)]).encode())
        return h.hexdigest()


def scenario_name(k: int) -> str:
    """The name of a cell's ``k``-th pair, as
    :func:`~utm_toolkit.compare.scenarios_from_pairs` names it."""
    return f"pair{k + 1:03d}"


def auto_batch(kind: str, n_runs: int, workers: int) -> int:
    """Runs per task for a study of ``n_runs`` runs on ``workers`` workers."""
    lo, hi = BATCH_BOUNDS[kind]
    return max(lo, min(hi, math.ceil(n_runs / (TASKS_PER_WORKER * max(workers, 1)))))


def planner_cells(study: PlannerStudy, sources: Sequence[Any]) -> list[PlannerCell]:
    """The cells of a planner study, drawing (or checking) each cell's pairs on its world
    exactly as ``utm compare`` does (seed ``study.seed``)."""
    from ..compare.scenario import check_pairs, load_pairs_file, random_pairs

    fixed = load_pairs_file(study.pairs_file) if study.pairs_file else None
    cells = []
    combos = itertools.product(range(len(study.worlds)), study.margins_m, study.airspaces,
                               study.regulations)
    for k, (w, margin, air, reg) in enumerate(combos):
        src = sources[w]
        space = src.grid if src.grid is not None else src.world
        if fixed is not None:
            check_pairs(space, fixed, margin, reg, what=f"{study.pairs_file} pair",
                        airspace=air)
            pairs = fixed
        else:
            assert study.pairs is not None
            pairs = random_pairs(space, study.pairs, study.seed, margin, regulation=reg,
                                 airspace=air)
        pts = tuple((_point(s), _point(g)) for s, g in pairs)
        cells.append(PlannerCell(k, w, study.worlds[w].name, margin, air, reg, pts))
    return cells


def traffic_cells(study: TrafficStudy) -> list[TrafficCell]:
    """Every cell of a traffic study, in the canonical order."""
    combos = itertools.product(range(len(study.worlds)), study.margins_m, study.regulations,
                               study.separations, study.flights, study.constraints,
                               study.publish_shifts_s)
    return [TrafficCell(k, w, study.worlds[w].name, m, s, f, reg, c, sh)
            for k, (w, m, reg, s, f, c, sh) in enumerate(combos)]


def plan_planner_study(study: PlannerStudy, cells: Sequence[PlannerCell], batch: int
                       ) -> StudyPlan:
    """Runs in the order of :func:`utm_toolkit.compare.compare` within each cell (pair,
    configuration, run); tasks group one cell's runs of one configuration."""
    runs: list[PlannerRun] = []
    groups: dict[tuple[int, int], list[int]] = {}
    for c in cells:
        for s in range(len(c.pairs)):
            for k in range(len(study.planners)):
                for r in range(study.runs):
                    run = PlannerRun(len(runs), c.index, s, k, r, study.seed + r)
                    runs.append(run)
                    groups.setdefault((c.index, k), []).append(run.i)
    tasks = _chunk([(cells[c].world, idx) for (c, _), idx in groups.items()], batch)
    return StudyPlan("planners", tuple(cells), tuple(runs), tasks, batch)


def plan_traffic_study(study: TrafficStudy, cells: Sequence[TrafficCell], batch: int
                       ) -> StudyPlan:
    """Runs per cell, repetition, strategy (every strategy on one demand in a row); tasks
    group runs of one world, margin and regulation (one traffic lattice)."""
    runs: list[TrafficRun] = []
    groups: dict[tuple[int, float, str | None], list[int]] = {}
    for c in cells:
        for r in range(study.runs):
            for k in range(len(study.strategies)):
                run = TrafficRun(len(runs), c.index, k, r, study.seed + r)
                runs.append(run)
                groups.setdefault((c.world, c.margin_m, c.regulation), []).append(run.i)
    tasks = _chunk([(w, idx) for (w, _, _), idx in groups.items()], batch)
    return StudyPlan("traffic", tuple(cells), tuple(runs), tasks, batch)


def _chunk(groups: Sequence[tuple[int, list[int]]], batch: int) -> tuple[Task, ...]:
    tasks: list[Task] = []
    for world, idx in groups:
        for j in range(0, len(idx), batch):
            tasks.append(Task(len(tasks), world, tuple(idx[j:j + batch])))
    return tuple(tasks)


def _point(p: Sequence[float]) -> Point3:
    return (float(p[0]), float(p[1]), float(p[2]))


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    return obj
