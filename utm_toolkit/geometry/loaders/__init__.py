"""World loaders: one registry through which every world source is loaded.

A *source* is a string: a path (``city2.world``, ``maps/``, ``grid.npy``) or a spec
(``city:7:300``). A *loader* says whether it understands a source (:meth:`WorldLoader.matches`)
and loads it into a :class:`Source`: the World of buildings and, for occupancy sources, the
grid as given. :func:`load_world`, :func:`load_source`, the ``utm`` commands and everything
else load through :data:`registry`, so a new kind of source is one new loader.

Built-in loaders, tried in this order (the first whose ``matches`` is true loads):

- ``city``: ``city:SEED[:SIZE_M]``, a generated city (:mod:`.city`);
- ``sdf``: a Gazebo ``.world``/``.sdf`` file (:mod:`.sdf`);
- ``occupancy``: a map_server maps directory, a map ``.yaml``/``.pgm``, a ``.npy`` stack
  (:mod:`.occupancy`);
- ``osm``: an OpenStreetMap ``.osm.pbf``/``.osm`` file, or the name of a city shipped with
  the package (``helsinki``) (:mod:`.osm`);
- ``geojson``: a GeoJSON file of footprints (:mod:`.geojson`);
- ``geoparquet``: a GeoParquet file in the Overture Maps buildings schema
  (:mod:`.geoparquet`).

Other loaders come after them: registered in-process with ``registry.register(loader)``,
or from another installed package through the entry-point group ``utm_toolkit.world_loaders``
(loaded on first use; a broken entry point is recorded in :meth:`LoaderRegistry.problems`
and skipped, never fatal). A loader cannot take over a built-in's sources or name unless it
is registered with ``replace=True`` under that name. ``README.md`` beside this file says how
to write one; ``_template.py`` is a complete example to copy.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass, fields
from importlib import import_module
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from ...errors import InputError, WorldError

if TYPE_CHECKING:  # pragma: no cover
    from ..grid import OccupancyGrid
    from ..world import World

#: The entry-point group other packages register loaders in.
GROUP = "utm_toolkit.world_loaders"
#: The built-in loaders (``module:class`` in this package), in matching order.
BUILTINS = ("city:CityLoader", "sdf:SdfLoader", "occupancy:OccupancyLoader", "osm:OsmLoader",
            "geojson:GeoJsonLoader", "geoparquet:GeoParquetLoader")


@dataclass(frozen=True)
class LoadOptions:
    """What the CLI and the API pass to every loader; a loader ignores what does not apply.

    Parameters
    ----------
    resolution_m
        Cell size (m) of a grid source that does not state it (a bare ``.npy`` stack).
    origin
        ``(x, y)``: world position (m) of cell (0, 0)'s lower-left corner, for such grids (a
        map_server ``(x, y, yaw)`` is accepted; the loader checks it).
    levels
        Level altitudes (m): ``"55:115:10"``, ``"55,65"`` or a sequence, for such grids and
        for geodata worlds (default: the paper's 55..115 m).
    bbox
        ``(lon_min, lat_min, lon_max, lat_max)`` (WGS84 degrees, or that text): geodata
        sources are clipped to it, and it sets the world's bounds and origin.
    level_height_m
        Storey height (m) for ``building:levels`` (default 3 m, see
        :mod:`._tags`).
    default_height_m
        Height (m) of buildings without a height or levels tag (default 20 m).
    """

    resolution_m: float | None = None
    origin: tuple[float, ...] | None = None
    levels: str | tuple[float, ...] | None = None
    bbox: str | tuple[float, float, float, float] | None = None
    level_height_m: float | None = None
    default_height_m: float | None = None


@dataclass(frozen=True, eq=False)
class Source:
    """What a loader returns.

    Parameters
    ----------
    world
        The buildings (for grid sources ``world_from_grid(grid)``); None only for a loader
        that has nothing but a grid.
    grid
        The occupancy grid as the source gives it (maps, ``.npy``), else None.
    name
        The source as given (a path or spec), for messages and tables.
    loader
        The name of the loader that produced it (the registry fills it in).
    """

    world: World | None
    grid: OccupancyGrid | None
    name: str
    loader: str = ""

    def __post_init__(self) -> None:
        if self.world is None and self.grid is None:
            raise WorldError(f"world source {self.name!r}: the loader returned neither a "
                             "world nor a grid")


@runtime_checkable
class WorldLoader(Protocol):
    """A loader: a unique ``name``, a one-line ``summary`` of the sources it reads (used in
    the 'not understood' message, so say what a user would type), and two methods."""

    name: ClassVar[str]
    summary: ClassVar[str]

    def matches(self, src: str) -> bool:
        """Whether this loader reads ``src`` (cheap: look at the string, not the file)."""
        ...

    def load(self, src: str, options: LoadOptions) -> Source:
        """Load ``src``; raise a :class:`~utm_toolkit.errors.WorldError` (or another
        ``InputError``) naming the source and what was expected."""
        ...


@dataclass(frozen=True)
class LoaderEntry:
    """A registered loader and where it came from."""

    loader: WorldLoader
    distribution: str  # "utm-toolkit" for the built-ins, "(in-process)" for register()


@dataclass(frozen=True)
class LoaderProblem:
    """A loader that could not be used, and why."""

    entry_point: str
    distribution: str
    reason: str


def _loader_issue(obj: Any) -> str | None:
    """Why ``obj`` is not a loader instance, or None when it is one."""
    for attr in ("name", "summary"):
        if not isinstance(getattr(obj, attr, None), str) or not getattr(obj, attr):
            return f"needs a non-empty str `{attr}`"
    for attr in ("matches", "load"):
        if not callable(getattr(obj, attr, None)):
            return f"needs a method `{attr}`"
    return None


_OPTION_NAMES = tuple(f.name for f in fields(LoadOptions))


class LoaderRegistry:
    """Loaders by name, tried in registration order; see the module docstring.

    Parameters
    ----------
    builtins
        ``module:class`` of the built-in loaders in this package (instantiated on first use).
    group
        Entry-point group to load plugins from on first use; None for none.
    """

    def __init__(self, builtins: Sequence[str] = BUILTINS, group: str | None = GROUP) -> None:
        self._builtins = tuple(builtins)
        self._group = group
        self._entries: list[LoaderEntry] = []
        self._problems: list[LoaderProblem] = []
        self._ready = False

    # ------------------------------------------------------------------ registration
    def _ensure(self) -> None:
        # Built-ins and plugins import on first use, so importing the registry stays light.
        if self._ready:
            return
        self._ready = True
        for spec in self._builtins:
            mod, _, attr = spec.partition(":")
            cls = getattr(import_module(f"{__name__}.{mod}"), attr)
            self._add(LoaderEntry(cls(), "utm-toolkit"), replace=False)
        if self._group is not None:
            self._load_entry_points(self._group)

    def _load_entry_points(self, group: str) -> None:
        from ..._plugins import entry_points

        for ep in entry_points(group):
            if ep.error is not None:
                self._problems.append(LoaderProblem(ep.label, ep.distribution, ep.error))
                continue
            try:
                # An entry point names a loader class (made with no arguments) or an instance.
                loader = ep.obj() if isinstance(ep.obj, type) else ep.obj
            except Exception as exc:  # a plugin's failure must not break the others
                self._problems.append(LoaderProblem(
                    ep.label, ep.distribution, f"construction failed: {type(exc).__name__}: "
                    f"{exc}"))
                continue
            issue = _loader_issue(loader)
            if issue is not None:
                self._problems.append(LoaderProblem(ep.label, ep.distribution,
                                                    f"not a world loader ({issue})"))
                continue
            try:
                self._add(LoaderEntry(loader, ep.distribution), replace=False)
            except InputError as exc:
                self._problems.append(LoaderProblem(ep.label, ep.distribution,
                                                    f"{exc}; skipped"))

    def _add(self, entry: LoaderEntry, replace: bool) -> None:
        name = entry.loader.name
        for i, e in enumerate(self._entries):
            if e.loader.name == name:
                if not replace:
                    raise InputError(f"world loader {name!r} is already registered (by "
                                     f"{e.distribution}); pass replace=True to replace it")
                self._entries[i] = entry  # same place in the matching order
                return
        self._entries.append(entry)

    def register(self, loader: WorldLoader, replace: bool = False) -> WorldLoader:
        """Add ``loader`` (an instance) after the loaders already registered; returns it.

        Raises
        ------
        InputError
            ``loader`` lacks ``name``/``summary``/``matches``/``load``, or its name is taken
            and ``replace`` is false.
        """
        issue = _loader_issue(loader)
        if issue is not None:
            raise InputError(f"{loader!r} is not a world loader ({issue})")
        self._ensure()
        self._add(LoaderEntry(loader, "(in-process)"), replace)
        return loader

    def unregister(self, name: str) -> None:
        """Remove the loader called ``name`` (an error naming the known ones otherwise)."""
        self._ensure()
        for i, e in enumerate(self._entries):
            if e.loader.name == name:
                del self._entries[i]
                return
        from ...errors import unknown_name

        raise unknown_name("world loader", name, [e.loader.name for e in self._entries])

    # ------------------------------------------------------------------ queries
    def entries(self) -> tuple[LoaderEntry, ...]:
        """The registered loaders with their distributions, in matching order."""
        self._ensure()
        return tuple(self._entries)

    def loaders(self) -> tuple[WorldLoader, ...]:
        """The registered loaders, in matching order."""
        return tuple(e.loader for e in self.entries())

    def problems(self) -> tuple[LoaderProblem, ...]:
        """Entry points (and loaders whose ``matches`` raised) that were skipped, and why."""
        self._ensure()
        return tuple(self._problems)

    def loader_for(self, src: str | os.PathLike[str]) -> WorldLoader:
        """The first loader that matches ``src``.

        Raises
        ------
        WorldError
            One line naming the source and listing the kinds of source the loaders read.
        """
        s = os.fspath(src)
        for e in self.entries():
            try:
                if e.loader.matches(s):
                    return e.loader
            except Exception as exc:  # a plugin's bug must not hide the other loaders
                problem = LoaderProblem(e.loader.name, e.distribution,
                                        f"matches() raised {type(exc).__name__}: {exc}")
                if problem not in self._problems:
                    self._problems.append(problem)
        kinds = "; ".join(e.loader.summary for e in self._entries)
        why = "no such file or directory" if not os.path.exists(s) else "not understood"
        skipped = (f" ({len(self._problems)} loader(s) skipped: "
                   + ", ".join(p.entry_point for p in self._problems) + ")"
                   if self._problems else "")
        raise WorldError(f"world source {s!r}: {why}; expected {kinds}{skipped}")

    def load_source(self, src: str | os.PathLike[str], **options: Any) -> Source:
        """Load ``src`` with the loader that matches it.

        Parameters
        ----------
        src
            A path or spec.
        **options
            Fields of :class:`LoadOptions` (``resolution_m``, ``origin``, ``levels``).

        Raises
        ------
        InputError
            An unknown option, an unknown source, or the loader's own error.
        """
        unknown = sorted(set(options) - set(_OPTION_NAMES))
        if unknown:
            raise InputError(f"world load option {unknown[0]!r} unknown; expected one of: "
                             + ", ".join(_OPTION_NAMES))
        s = os.fspath(src)
        loader = self.loader_for(s)
        out = loader.load(s, LoadOptions(**options))
        if not isinstance(out, Source):
            raise WorldError(f"world source {s!r}: loader {loader.name!r} returned "
                             f"{type(out).__name__}, expected a Source")
        if out.loader != loader.name:
            out = Source(out.world, out.grid, out.name, loader.name)
        return out

    def load_world(self, src: str | os.PathLike[str], **options: Any) -> World:
        """The World of ``src`` (see :meth:`load_source`)."""
        out = self.load_source(src, **options)
        if out.world is None:
            raise WorldError(f"world source {out.name!r}: loader {out.loader!r} gives only an "
                             "occupancy grid, no world")
        return out.world


#: The registry everything loads through.
registry = LoaderRegistry()


def load_source(src: str | os.PathLike[str], **options: Any) -> Source:
    """Load ``src`` through :data:`registry`: its World and, for grid sources, its grid.

    ``options`` are the fields of :class:`LoadOptions`. Raises an ``InputError`` (usually a
    :class:`~utm_toolkit.errors.WorldError`) naming the source and what was expected.
    """
    return registry.load_source(src, **options)


def load_world(src: str | os.PathLike[str], **options: Any) -> World:
    """Load a World from ``*.world``/``*.sdf`` (Gazebo), ``city:SEED[:SIZE_M]`` (generated),
    a maps directory or map ``.yaml``/``.pgm`` (map_server), a ``.npy`` occupancy stack, or
    any source a registered loader reads (through :data:`registry`).

    Raises
    ------
    WorldError / InputError
        Naming the source and what was expected.
    """
    return registry.load_world(src, **options)


__all__ = ["BUILTINS", "GROUP", "LoadOptions", "LoaderEntry", "LoaderProblem",
           "LoaderRegistry", "Source", "WorldLoader", "load_source", "load_world", "registry"]
