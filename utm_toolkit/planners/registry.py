"""Planner discovery through the entry-point group ``utm_toolkit.planners``.

Built-in planners register through the same group in our own pyproject. A broken entry
(import error, wrong type, duplicate name) is recorded in :func:`registry_problems` and
skipped; it never prevents the others from loading.

An entry point may name a planner class, or a zero-argument callable returning a list of
planner classes (``utm_toolkit.planners.ompl_rrt:available_planners`` uses that, so OMPL
planners are registered only when ``ompl`` imports).
"""

from __future__ import annotations

import importlib.metadata as md
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

from ..errors import unknown_name
from .base import Planner

GROUP = "utm_toolkit.planners"


@dataclass(frozen=True)
class PlannerEntry:
    """A registered planner: its class and the distribution that provided it."""

    name: str
    cls: type
    distribution: str
    version: str
    entry_point: str


@dataclass(frozen=True)
class RegistryProblem:
    """An entry point that could not be used, and why."""

    entry_point: str
    distribution: str
    reason: str


def _is_planner_class(obj: Any) -> bool:
    return (
        isinstance(obj, type)
        and isinstance(getattr(obj, "name", None), str)
        and bool(getattr(obj, "name", ""))
        and isinstance(getattr(obj, "options", None), tuple)
        and callable(getattr(obj, "plan", None))
    )


@lru_cache(maxsize=1)
def _load() -> tuple[dict[str, PlannerEntry], tuple[RegistryProblem, ...]]:
    entries: dict[str, PlannerEntry] = {}
    problems: list[RegistryProblem] = []
    eps = sorted(md.entry_points(group=GROUP),
                 key=lambda e: (e.dist.name if e.dist else "", e.name))
    # Our own distribution first, so a plugin cannot shadow a built-in name.
    eps.sort(key=lambda e: 0 if (e.dist and e.dist.name == "utm-toolkit") else 1)
    for ep in eps:
        dist = ep.dist.name if ep.dist else "?"
        version = ep.dist.version if ep.dist else "?"
        label = f"{ep.name} = {ep.value}"
        try:
            obj = ep.load()
        except Exception as exc:  # a plugin's import failure must not break the others
            problems.append(
                RegistryProblem(label, dist, f"import failed: {type(exc).__name__}: {exc}"))
            continue
        classes: list[Any]
        if _is_planner_class(obj):
            classes = [obj]
        elif callable(obj) and not isinstance(obj, type):
            try:
                classes = list(obj())
            except Exception as exc:
                problems.append(
                    RegistryProblem(label, dist, f"provider failed: {type(exc).__name__}: {exc}"))
                continue
        else:
            problems.append(RegistryProblem(
                label, dist, "not a planner class (needs str `name`, tuple `options`, `plan`)"))
            continue
        for cls in classes:
            if not _is_planner_class(cls):
                problems.append(RegistryProblem(
                    label, dist,
                    f"{cls!r} is not a planner class (needs `name`, `options`, `plan`)"))
                continue
            name = cls.name
            if name != ep.name and len(classes) == 1:
                name = ep.name  # the entry-point name is the public one
            if name in entries:
                problems.append(RegistryProblem(
                    label, dist,
                    f"duplicate planner name {name!r} (already provided by "
                    f"{entries[name].distribution}); skipped"))
                continue
            entries[name] = PlannerEntry(name, cls, dist, version, label)
    return entries, tuple(problems)


def available() -> dict[str, PlannerEntry]:
    """Registered planners by name."""
    return dict(_load()[0])


def registry_problems() -> tuple[RegistryProblem, ...]:
    """Entry points that were skipped, with the reason."""
    return _load()[1]


def reload() -> None:
    """Forget the cached registry (after installing a plugin in-process)."""
    _load.cache_clear()


def get_planner_class(name: str) -> type:
    """The class registered under ``name``; an error listing valid names otherwise."""
    entries = available()
    if name not in entries:
        raise unknown_name("planner", name, list(entries))
    return entries[name].cls


def make_planner(name: str, **options: Any) -> Planner:
    """Instantiate the planner ``name`` with validated options."""
    cls = get_planner_class(name)
    return cls(**options)  # type: ignore[no-any-return]
