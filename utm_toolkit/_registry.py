"""One registry type for every extension point: planners, world loaders, traffic strategies.

A :class:`Registry` holds named plugin objects of one kind (in the spirit of pluggy's
``PluginManager``). Objects come from two sources, through one path:

1. the entry points of the registry's group, read on first use through
   :func:`._plugins.entry_points`: the toolkit's own distribution first (its built-ins, in
   the order the registry names them), then other distributions by name and entry point;
2. in-process calls: :meth:`Registry.register`, :meth:`Registry.replace`, after them in
   the order they were made.

Every object passes the kind's validator before it is registered. Nothing is overridden
silently: an entry point whose name is taken is a :class:`RegistryProblem` and skipped, an
in-process registration of a taken name raises unless it asks to replace it (and a
replacement keeps the name's place in the order: a plugin cannot move ahead of a built-in).
A broken entry point (import error, a provider that raises, an object that is not a valid
plugin) is recorded and skipped; it never stops the others from loading.

:meth:`Registry.reload` reads the entry points again and runs the kind's reload hooks (the
planner registry forgets derived data, since the classes behind names may change); the
in-process registrations and removals are kept.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from ._plugins import OWN, entry_points
from .errors import InputError, unknown_name

#: The distribution shown for objects registered in-process.
LOCAL = "(in-process)"

#: What a problem is about: the entry point failed to import (``import``), its provider or
#: constructor raised (``load``), its object is not a valid plugin (``invalid``), its name
#: was taken (``duplicate``), a built-in is missing from our own entry points (``missing``),
#: or a plugin failed while being used (``runtime``).
CAUSES = ("import", "load", "invalid", "duplicate", "missing", "runtime")


@dataclass(frozen=True)
class Entry:
    """A registered object and where it came from.

    Parameters
    ----------
    name
        The name it is registered under.
    obj
        The plugin object (a class, or an instance for world loaders).
    distribution
        The distribution whose entry point provided it, or :data:`LOCAL`.
    version
        That distribution's version ("" in-process).
    entry_point
        ``name = module:attr`` of the entry point, or ``module.Qualname`` in-process.
    """

    name: str
    obj: Any
    distribution: str
    version: str = ""
    entry_point: str = ""

    @property
    def builtin(self) -> bool:
        """Provided by the toolkit's own distribution."""
        return self.distribution == OWN


@dataclass(frozen=True)
class RegistryProblem:
    """Something a registry skipped or noticed, and why.

    Parameters
    ----------
    entry_point
        ``name = module:attr`` of the entry point (the registered name for a problem found
        while a plugin was used).
    distribution
        The distribution that provided it.
    reason
        One line saying what went wrong.
    cause
        One of :data:`CAUSES`.
    """

    entry_point: str
    distribution: str
    reason: str
    cause: str = "invalid"

    def __str__(self) -> str:
        return f"{self.entry_point} ({self.distribution}): {self.reason}"


E = TypeVar("E", bound=Entry)


def class_problem(obj: Any, attributes: Mapping[str, type], methods: Sequence[str]
                  ) -> str | None:
    """Why ``obj`` is not a plugin class with a non-empty str ``name``, the ``attributes``
    (name -> type) and the callable ``methods``; None when it is one."""
    if not isinstance(obj, type):
        return f"{obj!r} is not a class"
    name = getattr(obj, "name", None)
    if not isinstance(name, str) or not name:
        return f"{obj.__name__} has no str `name`"
    for attr, typ in attributes.items():
        if not isinstance(getattr(obj, attr, None), typ):
            return f"{obj.__name__} declares no `{attr}` (a {typ.__name__})"
    for meth in methods:
        if not callable(getattr(obj, meth, None)):
            return f"{obj.__name__} has no `{meth}` method"
    return None


def _single(obj: Any) -> list[Any]:
    return [obj]


def _described(obj: Any) -> str:
    cls = obj if isinstance(obj, type) else type(obj)
    return f"{cls.__module__}.{cls.__qualname__}" + ("" if isinstance(obj, type) else "()")


class Registry(Generic[E]):
    """Plugin objects of one kind by name (see the module docstring).

    Parameters
    ----------
    kind
        What the objects are, for messages (``"planner"``, ``"world loader"``).
    group
        The entry-point group read on first use; None for a registry of in-process
        registrations only.
    entry_type
        The :class:`Entry` subclass the registry returns.
    check
        ``check(obj)``: why ``obj`` is not a valid plugin of this kind, or None.
    expand
        ``expand(ep_obj)``: the plugin objects an entry point's object stands for (default
        itself; a provider returning several classes, a class to instantiate). An exception
        is recorded as the entry point's problem.
    builtins
        Names the toolkit's own distribution provides, in the order they come first; a
        missing one is recorded (the package is installed without its entry points).
    entry_point_names
        An entry point that stands for one object registers it under the entry point's
        name (planners, strategies); otherwise under the object's ``name`` (loaders).
    on_reload
        Called by :meth:`reload` after the entry points are forgotten.
    """

    def __init__(self, kind: str, group: str | None, entry_type: type[E], *,
                 check: Callable[[Any], str | None],
                 expand: Callable[[Any], Iterable[Any]] = _single,
                 builtins: Sequence[str] = (), entry_point_names: bool = True,
                 on_reload: Sequence[Callable[[], None]] = ()) -> None:
        self.kind = kind
        self.group = group
        self._entry_type = entry_type
        self._check = check
        self._expand = expand
        self._builtins = tuple(builtins)
        self._entry_point_names = entry_point_names
        self._on_reload = tuple(on_reload)
        self._lock = threading.RLock()
        self._loaded: dict[str, E] | None = None  # from entry points, in order
        self._reading: dict[str, E] | None = None  # while they are read
        self._problems: list[RegistryProblem] = []  # found reading the entry points
        self._noted: list[RegistryProblem] = []  # found while plugins were used
        self._local: dict[str, E] = {}  # in-process registrations, in order
        self._hidden: set[str] = set()  # entry-point names unregistered in-process

    # ------------------------------------------------------------------ registering
    def register(self, obj: Any, name: str | None = None, *, replace: bool = False) -> Any:
        """Register ``obj`` under ``name`` (default ``obj.name``); returns ``obj``, so it
        works as a class decorator.

        Raises
        ------
        InputError
            ``obj`` is not a valid plugin of this kind, or the name is taken and
            ``replace`` is false.
        """
        why = self._check(obj)
        if why is not None:
            raise InputError(f"cannot register {obj!r} as a {self.kind}: {why}")
        key = name or str(obj.name)
        with self._lock:
            current = self._view()
            if key in current and not replace:
                raise InputError(f"{self.kind} name {key!r} is already registered (by "
                                 f"{current[key].distribution}); pass replace=True to "
                                 "replace it")
            self._local[key] = self._entry_type(key, obj, LOCAL, "", _described(obj))
        return obj

    def replace(self, obj: Any, name: str | None = None) -> Any:
        """Put ``obj`` in place of the object registered under ``name`` (default
        ``obj.name``), keeping its place in the order; returns ``obj``.

        Raises
        ------
        UnknownNameError
            Nothing is registered under that name.
        """
        key = name or str(getattr(obj, "name", ""))
        with self._lock:
            if key not in self._view():
                raise unknown_name(self.kind, key, list(self._view()))
            return self.register(obj, key, replace=True)

    def unregister(self, name: str) -> None:
        """Remove ``name``: its in-process registration if it has one (an entry point's
        object it replaced comes back), else the entry point's object (until the
        in-process state is reset with :meth:`reset`).

        Raises
        ------
        UnknownNameError
            Nothing is registered under ``name``.
        """
        with self._lock:
            if name in self._local:
                del self._local[name]
            elif name in self._load() and name not in self._hidden:
                self._hidden.add(name)
            else:
                raise unknown_name(self.kind, name, list(self._view()))

    def reload(self) -> None:
        """Read the entry points again on next use (after a plugin was installed in this
        process), forget the problems found so far and run the reload hooks."""
        importlib.invalidate_caches()  # a distribution installed since start-up is seen
        with self._lock:
            self._loaded = None
            self._problems = []
            self._noted = []
        for hook in self._on_reload:
            hook()

    def reset(self) -> None:
        """Drop every in-process registration and removal, then :meth:`reload`."""
        with self._lock:
            self._local.clear()
            self._hidden.clear()
        self.reload()

    def note(self, problem: RegistryProblem) -> None:
        """Record a problem found while a plugin was used (once)."""
        with self._lock:
            if problem not in self._noted:
                self._noted.append(problem)

    # ------------------------------------------------------------------ queries
    def entries(self) -> dict[str, E]:
        """Registered objects by name, in order: entry points (ours first), then in-process
        registrations."""
        with self._lock:
            return self._view()

    def names(self) -> tuple[str, ...]:
        """Registered names, in order."""
        return tuple(self.entries())

    def get(self, name: str) -> E:
        """The entry registered under ``name``.

        Raises
        ------
        UnknownNameError
            Listing the registered names.
        """
        entries = self.entries()
        if name not in entries:
            raise unknown_name(self.kind, name, list(entries))
        return entries[name]

    def make(self, name: str, **options: Any) -> Any:
        """A new instance of the class registered under ``name``, made with ``options``
        (for the registries of classes: planners, strategies)."""
        return self.get(name).obj(**options)

    def problems(self) -> tuple[RegistryProblem, ...]:
        """Entry points that were skipped, and problems noted while plugins were used."""
        with self._lock:
            self._load()
            return (*self._problems, *self._noted)

    def __contains__(self, name: object) -> bool:
        return name in self.entries()

    def __iter__(self) -> Iterator[str]:
        return iter(self.names())

    def __len__(self) -> int:
        return len(self.entries())

    def __repr__(self) -> str:
        return f"<{type(self).__name__} {self.kind!r} group={self.group!r}>"

    # ------------------------------------------------------------------ loading
    def _view(self) -> dict[str, E]:
        out: dict[str, E] = {}
        for name, e in self._load().items():
            if name in self._local:
                out[name] = self._local[name]  # a replacement keeps the built-in's place
            elif name not in self._hidden:
                out[name] = e
        for name, e in self._local.items():
            out.setdefault(name, e)
        return out

    def _load(self) -> dict[str, E]:
        if self._loaded is None:
            if self._reading is not None:
                # a plugin module registering in-process while it is imported: it sees the
                # entry points read so far (ours come first), so it cannot take a built-in's
                # name either
                return self._reading
            self._reading = {}
            try:
                self._loaded, self._problems = self._read_entry_points(self._reading)
            finally:
                self._reading = None
        return self._loaded

    def _read_entry_points(self, found: dict[str, E]
                           ) -> tuple[dict[str, E], list[RegistryProblem]]:
        problems: list[RegistryProblem] = []
        for ep in entry_points(self.group) if self.group else []:
            if ep.error is not None:
                problems.append(RegistryProblem(ep.label, ep.distribution, ep.error, "import"))
                continue
            try:
                objs = list(self._expand(ep.obj))
            except Exception as exc:  # a plugin's failure must not break the others
                problems.append(RegistryProblem(
                    ep.label, ep.distribution, f"loading failed: {type(exc).__name__}: {exc}",
                    "load"))
                continue
            for obj in objs:
                why = self._check(obj)
                if why is not None:
                    problems.append(RegistryProblem(ep.label, ep.distribution,
                                                    f"not a {self.kind}: {why}", "invalid"))
                    continue
                name = ep.name if self._entry_point_names and len(objs) == 1 else str(obj.name)
                if name in found:
                    problems.append(RegistryProblem(
                        ep.label, ep.distribution,
                        f"{self.kind} name {name!r} is already registered (by "
                        f"{found[name].distribution}); skipped", "duplicate"))
                    continue
                found[name] = self._entry_type(name, obj, ep.distribution, ep.version,
                                               ep.label)
        rank = {n: i for i, n in enumerate(self._builtins)}
        ordered = sorted(found.values(), key=lambda e: (
            not e.builtin, rank.get(e.name, len(rank)) if e.builtin else 0))  # stable
        missing = [n for n in self._builtins if n not in found or not found[n].builtin]
        problems += [RegistryProblem(
            n, OWN, f"built-in {self.kind} {n!r} is not among the {self.group} entry points "
            "of the installed toolkit; reinstall it (pip install -e .)", "missing")
            for n in missing]
        return {e.name: e for e in ordered}, problems
