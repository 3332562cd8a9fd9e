"""The planner registry: entry points of group ``utm_toolkit.planners`` plus in-process
registrations (pluggy's registry-object idea).

Built-in planners register through the same entry-point group in our own pyproject; a
third-party package does the same in its own. Tests and notebooks call
``registry.register(MyPlanner)`` instead of installing anything. A broken entry (import
error, not a planner class, duplicate name) is recorded in :meth:`PlannerRegistry.problems`
and skipped; it never prevents the others from loading.

An entry point may name a planner class, or a zero-argument callable returning a list of
planner classes (``utm_toolkit.planners.ompl_rrt:available_planners`` uses that, so OMPL
planners are registered only when ``ompl`` imports).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

from ..errors import InputError, unknown_name
from .base import Planner, PlannerSpecs

GROUP = "utm_toolkit.planners"
#: The distribution name shown for planners registered in-process.
LOCAL = "(registered in-process)"


@dataclass(frozen=True)
class PlannerEntry:
    """A registered planner: its class and where it came from."""

    name: str
    cls: type[Planner]
    distribution: str
    version: str
    entry_point: str

    @property
    def specs(self) -> PlannerSpecs:
        return self.cls.specs


@dataclass(frozen=True)
class RegistryProblem:
    """An entry point that could not be used, and why."""

    entry_point: str
    distribution: str
    reason: str


def planner_class_problem(obj: Any) -> str | None:
    """Why ``obj`` is not a planner class (None when it is one)."""
    if not isinstance(obj, type):
        return f"{obj!r} is not a class"
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name:
        return f"{obj.__name__} has no str `name`"
    if not isinstance(getattr(obj, "options", None), tuple):
        return f"{obj.__name__} has no tuple `options`"
    if not isinstance(getattr(obj, "specs", None), PlannerSpecs):
        return f"{obj.__name__} declares no `specs` (a PlannerSpecs)"
    for meth in ("prepare", "plan", "clear"):
        if not callable(getattr(obj, meth, None)):
            return f"{obj.__name__} has no `{meth}` method"
    return None


class PlannerRegistry:
    """Planners by name: entry points (loaded on first use) and in-process registrations."""

    def __init__(self, group: str = GROUP) -> None:
        self.group = group
        self._lock = threading.RLock()
        self._entries: dict[str, PlannerEntry] | None = None
        self._problems: list[RegistryProblem] = []
        self._local: dict[str, PlannerEntry] = {}

    # ------------------------------------------------------------------ registering
    def register(self, cls: type, name: str | None = None, *, replace: bool = False) -> type:
        """Register ``cls`` (a planner class) under ``name`` (default ``cls.name``).

        Usable as a decorator. Raises InputError for a class that is not a planner or a
        name already taken (unless ``replace``).
        """
        why = planner_class_problem(cls)
        if why is not None:
            raise InputError(f"cannot register planner: {why}")
        key = name or cls.name  # type: ignore[attr-defined]
        with self._lock:
            if not replace and key in self._all():
                raise InputError(f"planner name {key!r} is already registered (by "
                                 f"{self._all()[key].distribution}); pass replace=True")
            self._local[key] = PlannerEntry(key, cls, LOCAL, "",
                                            f"{cls.__module__}.{cls.__qualname__}")
        return cls

    def unregister(self, name: str) -> None:
        """Remove an in-process registration (entry points stay)."""
        with self._lock:
            if name not in self._local:
                raise unknown_name("in-process planner", name, list(self._local))
            del self._local[name]

    def reload(self) -> None:
        """Read the entry points again (after installing a plugin in-process) and forget
        every planner's prepared data, since the classes behind the names may change."""
        from ..geometry.derived import clear

        with self._lock:
            self._entries = None
            self._problems = []
        clear()

    # ------------------------------------------------------------------ queries
    def entries(self) -> dict[str, PlannerEntry]:
        """Registered planners by name (entry points first, then in-process ones)."""
        return dict(self._all())

    def problems(self) -> tuple[RegistryProblem, ...]:
        """Entry points that were skipped, with the reason."""
        self._all()
        return tuple(self._problems)

    def get(self, name: str) -> PlannerEntry:
        """The entry registered under ``name``; an error listing valid names otherwise."""
        entries = self._all()
        if name not in entries:
            raise unknown_name("planner", name, list(entries))
        return entries[name]

    def make(self, name: str, **options: Any) -> Planner:
        """A new instance of planner ``name`` with validated options."""
        return self.get(name).cls(**options)

    def __contains__(self, name: object) -> bool:
        return name in self._all()

    # ------------------------------------------------------------------ loading
    def _all(self) -> dict[str, PlannerEntry]:
        with self._lock:
            if self._entries is None:
                self._entries, self._problems = self._load_entry_points()
            out = dict(self._entries)
            for k, e in self._local.items():
                out[k] = e  # an in-process registration may replace a name on purpose
            return out

    def _load_entry_points(self) -> tuple[dict[str, PlannerEntry], list[RegistryProblem]]:
        from .._plugins import entry_points

        entries: dict[str, PlannerEntry] = {}
        problems: list[RegistryProblem] = []
        for ep in entry_points(self.group):
            if ep.error is not None:
                problems.append(RegistryProblem(ep.label, ep.distribution, ep.error))
                continue
            classes: list[Any]
            if isinstance(ep.obj, type):
                classes = [ep.obj]
            elif callable(ep.obj):
                try:
                    classes = list(ep.obj())
                except Exception as exc:
                    problems.append(RegistryProblem(
                        ep.label, ep.distribution,
                        f"provider failed: {type(exc).__name__}: {exc}"))
                    continue
            else:
                problems.append(RegistryProblem(ep.label, ep.distribution,
                                                f"{ep.obj!r} is not a planner class"))
                continue
            for cls in classes:
                why = planner_class_problem(cls)
                if why is not None:
                    problems.append(RegistryProblem(ep.label, ep.distribution,
                                                    f"not a planner: {why}"))
                    continue
                name = cls.name
                if name != ep.name and len(classes) == 1:
                    name = ep.name  # the entry-point name is the public one
                if name in entries:
                    problems.append(RegistryProblem(
                        ep.label, ep.distribution, f"duplicate planner name {name!r} (already "
                        f"provided by {entries[name].distribution}); skipped"))
                    continue
                entries[name] = PlannerEntry(name, cls, ep.distribution, ep.version, ep.label)
        return entries, problems


#: The process-wide registry the CLI, :func:`utm_toolkit.plan` and ``compare`` use.
registry = PlannerRegistry()


def available() -> dict[str, PlannerEntry]:
    """Registered planners by name."""
    return registry.entries()


def registry_problems() -> tuple[RegistryProblem, ...]:
    """Entry points that were skipped, with the reason."""
    return registry.problems()


def get_planner_class(name: str) -> type[Planner]:
    """The class registered under ``name``; an error listing valid names otherwise."""
    return registry.get(name).cls


def make_planner(name: str, **options: Any) -> Planner:
    """A new instance of the planner ``name`` with validated options."""
    return registry.make(name, **options)
