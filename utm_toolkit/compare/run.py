"""Run planners over scenarios: the comparison loop, one :class:`~.results.RunRecord` per run."""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from ..errors import InputError, interruption
from ..io.limits import MAX_RUNS
from ..planners.base import FAILED, SOLVED, Airspace
from .results import ComparisonResult, RunRecord
from .scenario import Scenario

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


#: A finished run as ``routes.jsonl`` holds it, by its key ``(scenario, config, run)``.
RunLines = Mapping[tuple[str, str, int], Mapping[str, Any]]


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
    on (``on_error="record"``), or the exception propagates (``on_error="raise"``).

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
    from ..planners.run import finish

    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InputError(f"runs {runs!r} must be an integer >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"seed {seed!r} must be an integer >= 0")
    if runs > MAX_RUNS:
        raise InputError(f"runs {runs} is more than the {MAX_RUNS} runs a comparison may have")
    if on_error not in ("record", "raise"):
        raise InputError(f"on_error {on_error!r}: expected 'record' or 'raise'")
    scenarios = list(scenarios)
    if not scenarios:
        raise InputError("compare needs at least one scenario")
    names = [s.name for s in scenarios]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise InputError(f"scenario names must be unique; repeated: {', '.join(sorted(dup))}")
    configs = normalize_planners(planners)
    total = len(scenarios) * len(configs) * runs
    if total > MAX_RUNS:
        raise InputError(f"{len(scenarios)} scenarios x {len(configs)} planners x {runs} runs "
                         f"= {total} runs, more than the {MAX_RUNS} a comparison may have")
    done = done or {}
    # One instance per configuration, reused over scenarios (preparation is cached on the
    # worlds and grids anyway).
    instances = {c.label: c.make() for c in configs}
    # Every planner in the scenarios' airspaces, or the comparison would compare problems.
    for sc in scenarios:
        air = Airspace.parse(sc.airspace)
        for c in configs:
            if air.kind not in instances[c.label].specs.airspaces:
                raise InputError(f"planner {c.label!r} cannot honour airspace {air} of "
                                 f"scenario {sc.name!r}; compare planners in one airspace "
                                 "they all support")

    if warmup:
        for c in configs:
            if all((sc.name, c.label, r) in done for sc in scenarios for r in range(runs)):
                continue  # nothing left to time
            # A failure here shows up again in the timed runs, where it is recorded.
            with contextlib.suppress(Exception):
                instances[c.label].plan(scenarios[0].problem(seed))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, file=sys.stderr, unit="run", desc="compare")
    rows: list[RunRecord] = []
    routes: list[dict[str, Any]] = []
    t_start = time.perf_counter()
    try:
        for sc in scenarios:
            for cfg in configs:
                opts_json = json.dumps(dict(cfg.options), sort_keys=True, default=str)
                for r in range(runs):
                    old = done.get((sc.name, cfg.label, r))
                    if old is not None:
                        routes.append(dict(old))
                        rows.append(RunRecord.from_line(routes[-1]))
                        if bar is not None:
                            bar.update(1)
                        continue
                    run_seed = seed + r
                    problem = sc.problem(run_seed)
                    air_text = str(problem.space)
                    head = {"scenario": sc.name, "planner": cfg.name, "config": cfg.label,
                            "run": r, "seed": run_seed, "options": json.loads(opts_json),
                            "airspace": air_text}
                    t0 = time.perf_counter()
                    try:
                        res = finish(instances[cfg.label].plan(problem), problem, smooth)
                    except Exception as exc:  # a planner's failure is data, not a crash
                        intr = interruption(exc)
                        if intr is not None:  # a signal that native code wrapped
                            raise intr from None
                        if on_error == "raise":
                            raise
                        msg = str(exc).splitlines()[0] if str(exc) else ""
                        ms = (time.perf_counter() - t0) * 1e3
                        rows.append(RunRecord(
                            sc.name, cfg.name, cfg.label, opts_json, r, run_seed, FAILED,
                            math.nan, ms, None, None, f"{type(exc).__name__}: {msg}", air_text))
                        routes.append(dict(head, **_failed_json(cfg.name, ms, rows[-1].message,
                                                                problem.max_margin_m)))
                    else:
                        length = res.length_m if res.status == SOLVED else math.nan
                        rows.append(RunRecord(
                            sc.name, cfg.name, cfg.label, opts_json, r, run_seed, res.status,
                            float(length), float(res.time_ms),
                            None if res.expansions is None else int(res.expansions),
                            _num(res.min_clearance_m), res.message, air_text))
                        routes.append(dict(head, **_route_json(res)))
                    if on_run is not None:
                        on_run(routes[-1])
                    if bar is not None:
                        bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return ComparisonResult(
        rows=tuple(rows), configs=tuple(configs), scenarios=tuple(s.name for s in scenarios),
        runs=runs, seed=seed, total_time_s=time.perf_counter() - t_start,
        time_limit_s=max(s.time_budget_s for s in scenarios), routes=tuple(routes),
    )


#: The ``utm plan --json`` fields a routes.jsonl line carries (DESIGN.md contract).
ROUTE_FIELDS = ("planner", "status", "length_m", "time_ms", "expansions", "waypoints",
                "margin_m", "min_clearance_m", "message")


def _route_json(res: Any) -> dict[str, Any]:
    obj = res.to_json()
    return {k: obj[k] for k in ROUTE_FIELDS}


def _failed_json(planner: str, time_ms: float, message: str, margin_m: float
                 ) -> dict[str, Any]:
    return {"planner": planner, "status": FAILED.value, "length_m": None, "time_ms": time_ms,
            "expansions": None, "waypoints": [], "margin_m": margin_m,
            "min_clearance_m": None, "message": message}
