"""Run planners over scenarios: the comparison loop, one :class:`~.results.RunRecord` per run."""

from __future__ import annotations

import contextlib
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from ..errors import InputError, interruption
from ..io.inputs import shown
from ..io.limits import MAX_CONFIGS, MAX_RUNS, MAX_SEED
from ..planners.base import FAILED
from .results import ComparisonResult, RunRecord
from .scenario import Scenario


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


#: A registered name, a planner class (not registered, e.g. from a notebook), or either
#: with its options; or a configuration already made.
PlannerSpec = str | type | tuple[str | type, Mapping[str, Any]] | PlannerConfig


def normalize_planners(planners: Sequence[PlannerSpec]) -> list[PlannerConfig]:
    """Planner specs -> configurations, validated against the registry.

    Raises
    ------
    UnknownNameError
        An unknown planner or option (the message lists the valid ones).
    InputError
        An option of the wrong type or out of range, an empty list, a duplicate or more
        than :data:`~utm_toolkit.io.limits.MAX_CONFIGS` of them.
    """
    if isinstance(planners, str) or not planners:
        raise InputError("planners must be a non-empty list of names or (name, options) pairs")
    if len(planners) > MAX_CONFIGS:
        raise InputError(f"{len(planners)} planner configurations; at most {MAX_CONFIGS} "
                         "may be compared at once")
    out: list[PlannerConfig] = []
    labels: set[str] = set()
    for spec in planners:
        target, opts = spec, {}
        if isinstance(spec, PlannerConfig):
            target, opts = spec.cls or spec.name, dict(spec.options)
        elif isinstance(spec, tuple | list) and len(spec) == 2 and isinstance(spec[1], Mapping):
            target, opts = spec[0], dict(spec[1])
        if isinstance(target, str):
            cfg = PlannerConfig(target, opts)
        elif isinstance(target, type) and isinstance(getattr(target, "name", None), str) \
                and callable(getattr(target, "plan", None)):
            cfg = PlannerConfig(str(getattr(target, "name")), opts, cls=target)  # noqa: B009
        else:
            raise InputError(f"planner spec {shown(spec)}: expected a name, a planner class, "
                             "or (name or class, {options})")
        cfg.make()  # validates name and options now, not mid-run
        if cfg.label in labels:
            raise InputError(f"planner {shown(cfg.label)} is listed twice")
        labels.add(cfg.label)
        out.append(cfg)
    return out


@dataclass(frozen=True)
class Checked:
    """A comparison that :func:`check_comparison` accepted."""

    scenarios: tuple[Scenario, ...]
    configs: tuple[PlannerConfig, ...]
    #: One validated instance per configuration (by label), reused over scenarios.
    instances: Mapping[str, Any]
    runs: int
    seed: int

    @property
    def total(self) -> int:
        """Runs of the comparison (scenarios x configurations x runs)."""
        return len(self.scenarios) * len(self.configs) * self.runs


def check_comparison(scenarios: Sequence[Scenario], planners: Sequence[PlannerSpec],
                     runs: int, seed: int) -> Checked:
    """The one validation of a comparison, before any run, wherever it runs (here or on
    the study engine): ``runs`` in [1, MAX_RUNS], seeds ``seed`` to ``seed + runs - 1`` in
    [0, MAX_SEED], unique scenario names, planners validated against the registry, at most
    :data:`~utm_toolkit.io.limits.MAX_RUNS` runs, every planner able to honour every
    scenario's airspace.

    Raises
    ------
    InputError / UnknownNameError
        Naming the first thing that is wrong.
    """
    runs = _integer(runs, "runs", 1, MAX_RUNS)
    seed = _integer(seed, "seed", 0, MAX_SEED - runs + 1)
    scenarios = tuple(scenarios)
    if not scenarios:
        raise InputError("compare needs at least one scenario")
    names = [s.name for s in scenarios]
    if len(set(names)) < len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise InputError(f"scenario names must be unique; repeated: {shown(', '.join(dup))}")
    configs = tuple(normalize_planners(planners))
    total = len(scenarios) * len(configs) * runs
    if total > MAX_RUNS:
        raise InputError(f"{len(scenarios)} scenarios x {len(configs)} planners x {runs} runs "
                         f"= {total} runs, more than the {MAX_RUNS} a comparison may have")
    instances = {c.label: c.make() for c in configs}
    # Every planner in the scenarios' airspaces, or the comparison would compare problems.
    for sc in scenarios:
        for c in configs:
            why = instances[c.label].specs.refuses(c.label, sc.airspace,
                                                   f"scenario {sc.name!r}")
            if why is not None:
                raise InputError(f"{why}; compare planners in one airspace they all support")
    return Checked(scenarios, configs, instances, runs, seed)


def _integer(value: Any, what: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise InputError(f"{what} {shown(value)} must be an integer from {lo} to {hi}")
    return value


#: A finished run as ``routes.jsonl`` holds it, by its key ``(scenario, config, run)``.
RunLines = Mapping[tuple[str, str, int], Mapping[str, Any]]

#: The ``utm plan --json`` fields a run's line carries (its contract).
ROUTE_FIELDS = ("planner", "status", "length_m", "time_ms", "expansions", "waypoints",
                "margin_m", "min_clearance_m", "message")


def run_one(instance: Any, config: PlannerConfig, scenario: Scenario, run: int, seed: int,
            smooth: bool = True, on_error: Literal["record", "raise"] = "record"
            ) -> tuple[RunRecord, dict[str, Any]]:
    """The one run step of every comparison and study: ``plan(problem)`` then
    :func:`~utm_toolkit.planners.run.finish` (shortening, certification).

    Returns ``(row, line)``: the run's line (what ``routes.jsonl`` holds: scenario,
    planner, config, run, seed, options, airspace and the ``utm plan --json`` fields) and
    its tidy row, read from the line by :meth:`RunRecord.from_line` (so a row made now and
    one read back from a run log are the same). A planner's exception is data, a ``failed``
    run carrying its first line (``on_error="record"``), or propagates (``"raise"``); an
    interruption (SIGINT/SIGTERM, even wrapped by native code) always propagates.
    """
    from ..planners.run import finish

    problem = scenario.problem(seed)
    head = {"scenario": scenario.name, "planner": config.name, "config": config.label,
            "run": run, "seed": seed,
            "options": json.loads(json.dumps(dict(config.options), default=str)),
            "airspace": str(problem.space)}
    t0 = time.perf_counter()
    try:
        res = finish(instance.plan(problem), problem,
                     smooth and getattr(instance.specs, "shortens", True))
    except Exception as exc:  # a planner's failure is data, not a crash
        intr = interruption(exc)
        if intr is not None:  # a signal that native code wrapped
            raise intr from None
        if on_error == "raise":
            raise
        first = str(exc).splitlines()[0] if str(exc) else ""
        return _failed(head, t0, problem, f"{type(exc).__name__}: {first}")
    obj = res.to_json()
    line = dict(head, **{k: obj[k] for k in ROUTE_FIELDS})
    try:
        line = json.loads(json.dumps(line, allow_nan=False, default=_plain))
        return RunRecord.from_line(line, "the planner's result"), line
    except (ValueError, TypeError) as exc:  # a route that is not one (NaN, out of bounds)
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return _failed(head, t0, problem, f"InvalidResult: {first}")


def _failed(head: Mapping[str, Any], t0: float, problem: Any, message: str
            ) -> tuple[RunRecord, dict[str, Any]]:
    line: dict[str, Any] = dict(
        head, status=FAILED.value, length_m=None, time_ms=(time.perf_counter() - t0) * 1e3,
        expansions=None, waypoints=[], margin_m=float(problem.max_margin_m),
        min_clearance_m=None, message=message)
    return RunRecord.from_line(line, "a failed run"), line


def _plain(v: Any) -> Any:
    """numpy scalars (an expansion count, a coordinate) as the JSON numbers they are."""
    item = getattr(v, "item", None)
    if callable(item):
        return item()
    raise TypeError(f"{type(v).__name__} is not JSON")


def compare(scenarios: Sequence[Scenario], planners: Sequence[PlannerSpec], runs: int = 1,
            seed: int = 0, progress: bool = False, warmup: bool = True,
            on_error: Literal["record", "raise"] = "record", smooth: bool = True, *,
            done: RunLines | None = None,
            on_run: Callable[[dict[str, Any]], None] | None = None) -> ComparisonResult:
    """Run every planner configuration ``runs`` times on every scenario.

    Run ``r`` of every planner on every scenario uses seed ``seed + r``, so the runs are
    paired across planners. Each route is certified like :func:`utm_toolkit.plan` does (its
    FCL clearance measured when the scenario has a World). A planner that raises inside
    ``plan`` gets a ``failed`` row carrying the exception's message and the comparison goes
    on (``on_error="record"``), or the exception propagates (``on_error="raise"``). Each run
    is :func:`run_one`, the study engine's step too.

    Parameters
    ----------
    scenarios
        The queries (names must be unique).
    planners
        Names, or ``(name, options)`` pairs; one planner may appear with several options.
    runs
        Runs per planner and scenario (>= 1); deterministic planners repeat identically.
    seed
        Base seed (>= 0; ``seed + runs - 1`` at most ``MAX_SEED``).
    progress
        Show a tqdm progress bar on stderr.
    warmup
        Plan the first scenario once per configuration before timing (untimed, result
        dropped), so JIT compilation and grid preparation do not land in the first run.
    on_error
        ``"record"`` (default) or ``"raise"``: what a planner's exception does.
    smooth
        Shorten every solved route the same way (:func:`utm_toolkit.planners.run.finish`)
        before it is certified; the planners' own routes with False.
    done
        Runs already finished (a resumed comparison): their lines, by ``(scenario, config,
        run)``; those runs are not planned again and their rows are read from the lines.
    on_run
        Called with each newly finished run's line (the ``routes.jsonl`` object) as soon as
        it is finished, e.g. to append it to a run log.

    Raises
    ------
    InputError / UnknownNameError
        Bad planners, options, runs or scenario names (before anything runs).
    """
    if on_error not in ("record", "raise"):
        raise InputError(f"on_error {on_error!r}: expected 'record' or 'raise'")
    chk = check_comparison(scenarios, planners, runs, seed)
    scs, configs, instances = chk.scenarios, chk.configs, chk.instances
    done = done or {}
    if warmup:
        for c in configs:
            if all((sc.name, c.label, r) in done for sc in scs for r in range(chk.runs)):
                continue  # nothing left to time
            # A failure here shows up again in the timed runs, where it is recorded.
            with contextlib.suppress(Exception):
                instances[c.label].plan(scs[0].problem(chk.seed))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=chk.total, file=sys.stderr, unit="run", desc="compare")
    rows: list[RunRecord] = []
    routes: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    try:
        for sc in scs:
            for cfg in configs:
                for r in range(chk.runs):
                    old = done.get((sc.name, cfg.label, r))
                    line: dict[str, Any]
                    if old is not None:
                        line = dict(old)
                        row = RunRecord.from_line(line)
                    else:
                        row, line = run_one(instances[cfg.label], cfg, sc, r, chk.seed + r,
                                            smooth, on_error)
                        if on_run is not None:
                            on_run(line)
                    rows.append(row)
                    routes.append(line)
                    if bar is not None:
                        bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return ComparisonResult(
        rows=tuple(rows), configs=configs, scenarios=tuple(s.name for s in scs),
        runs=chk.runs, seed=chk.seed, total_time_s=time.perf_counter() - t_start,
        time_limit_s=max(s.time_budget_s for s in scs), routes=tuple(routes),
    )
