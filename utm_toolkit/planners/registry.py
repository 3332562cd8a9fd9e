"""The planner registry: an instance of the toolkit's one registry type
(:class:`utm_toolkit._registry.Registry`) for the entry-point group ``utm_toolkit.planners``.

Built-in planners register through that group in our own pyproject; a third-party package
does the same in its own. Tests and notebooks call ``registry.register(MyPlanner)`` instead
of installing anything (``replace=True`` or ``registry.replace(cls)`` to take over a name,
``unregister(name)`` to remove one). A broken entry (import error, not a planner class, a
taken name) is recorded in :meth:`PlannerRegistry.problems` and skipped; it never prevents
the others from loading.

An entry point may name a planner class, or a zero-argument callable returning a list of
planner classes (``utm_toolkit.planners.ompl:available_planners`` uses that, so OMPL
planners are registered only when ``ompl`` imports).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from .._registry import LOCAL, Entry, Registry, RegistryProblem, class_problem
from .base import Planner, PlannerSpecs

GROUP = "utm_toolkit.planners"
#: The planners our own pyproject declares one by one (OMPL's come from a provider).
BUILTINS = ("astar2d", "astar3d", "network")

__all__ = ["BUILTINS", "GROUP", "LOCAL", "PlannerEntry", "PlannerRegistry", "RegistryProblem",
           "available", "get_planner_class", "make_planner", "planner_class_problem",
           "registry", "registry_problems"]


class PlannerEntry(Entry):
    """A registered planner: its class and where it came from."""

    @property
    def cls(self) -> type[Planner]:
        """The registered planner class."""
        return self.obj  # type: ignore[no-any-return]

    @property
    def specs(self) -> PlannerSpecs:
        """The planner class's specs."""
        return self.cls.specs


def planner_class_problem(obj: Any) -> str | None:
    """Why ``obj`` is not a planner class (None when it is one)."""
    return class_problem(obj, {"options": tuple, "specs": PlannerSpecs},
                         ("prepare", "plan", "clear"))


def _planner_classes(obj: Any) -> Iterable[Any]:
    """A class stands for itself; another callable is a provider of classes."""
    if isinstance(obj, type) or not callable(obj):
        return [obj]
    return list(obj())


def _forget_derived() -> None:
    # the classes behind the names may change: what they prepared must not be reused
    from ..geometry.derived import clear

    clear()


class PlannerRegistry(Registry[PlannerEntry]):
    """Planners by name: entry points (loaded on first use) and in-process registrations.

    Parameters
    ----------
    group
        The entry-point group (another one gives a registry without the built-ins).
    """

    def __init__(self, group: str = GROUP) -> None:
        super().__init__("planner", group, PlannerEntry, check=planner_class_problem,
                         expand=_planner_classes,
                         builtins=BUILTINS if group == GROUP else (),
                         on_reload=(_forget_derived,))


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
