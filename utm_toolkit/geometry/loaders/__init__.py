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

The built-ins are entry points of the group ``utm_toolkit.world_loaders`` in our own
pyproject, read on first use like any other package's. Other loaders come after them: from
another installed package through the same group (a broken entry point is recorded in
:meth:`LoaderRegistry.problems` and skipped, never fatal), or registered in-process with
``registry.register(loader)``. A loader cannot take over a built-in's sources or name
unless it replaces it explicitly (``registry.replace(loader)`` or ``replace=True``): it
then takes the built-in's place in the order. ``README.md`` beside this file says how
to write one; ``_template.py`` is a complete example to copy.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

from ..._registry import Entry, Registry, RegistryProblem
from ...errors import InputError, WorldError

if TYPE_CHECKING:  # pragma: no cover
    from ..grid import OccupancyGrid
    from ..world import World

#: The entry-point group other packages register loaders in.
GROUP = "utm_toolkit.world_loaders"
#: The built-in loaders (entry points of our own pyproject), in matching order.
BUILTINS = ("city", "sdf", "occupancy", "osm", "geojson", "geoparquet")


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


class LoaderEntry(Entry):
    """A registered loader and where it came from (``distribution`` is ``utm-toolkit`` for
    the built-ins)."""

    @property
    def loader(self) -> WorldLoader:
        """The registered loader object."""
        return self.obj  # type: ignore[no-any-return]


#: A loader that could not be used, and why (the registries' one problem type).
LoaderProblem = RegistryProblem


def _loader_issue(obj: Any) -> str | None:
    """Why ``obj`` is not a loader instance, or None when it is one."""
    if isinstance(obj, type):
        return f"{obj.__name__} is a class; register an instance ({obj.__name__}())"
    for attr in ("name", "summary"):
        if not isinstance(getattr(obj, attr, None), str) or not getattr(obj, attr):
            return f"needs a non-empty str `{attr}`"
    for attr in ("matches", "load"):
        if not callable(getattr(obj, attr, None)):
            return f"needs a method `{attr}`"
    return None


def _instances(obj: Any) -> list[Any]:
    """An entry point names a loader class (made with no arguments) or an instance."""
    return [obj() if isinstance(obj, type) else obj]


_OPTION_NAMES = tuple(f.name for f in fields(LoadOptions))


class LoaderRegistry(Registry[LoaderEntry]):
    """Loaders by name, tried in order (see the module docstring); an instance of the
    toolkit's one registry type.

    Parameters
    ----------
    group
        Entry-point group the loaders (built-ins included) come from on first use; None
        for a registry of in-process registrations only.
    """

    def __init__(self, group: str | None = GROUP) -> None:
        super().__init__("world loader", group, LoaderEntry, check=_loader_issue,
                         expand=_instances, builtins=BUILTINS if group == GROUP else (),
                         entry_point_names=False)

    # ------------------------------------------------------------------ queries
    def loaders(self) -> tuple[WorldLoader, ...]:
        """The registered loaders, in matching order."""
        return tuple(e.loader for e in self.entries().values())

    def _entry_for(self, s: str) -> LoaderEntry:
        entries = self.entries()
        for e in entries.values():
            try:
                if e.loader.matches(s):
                    return e
            except Exception as exc:  # a plugin's bug must not hide the other loaders
                self.note(RegistryProblem(e.name, e.distribution,
                                          f"matches() raised {type(exc).__name__}: {exc}",
                                          "runtime"))
        kinds = "; ".join(e.loader.summary for e in entries.values())
        why = "no such file or directory" if not os.path.exists(s) else "not understood"
        problems = self.problems()
        skipped = (f" ({len(problems)} loader(s) skipped: "
                   + ", ".join(p.entry_point for p in problems) + ")" if problems else "")
        raise WorldError(f"world source {s!r}: {why}; expected {kinds}{skipped}")

    def loader_for(self, src: str | os.PathLike[str]) -> WorldLoader:
        """The first loader that matches ``src``.

        Raises
        ------
        WorldError
            One line naming the source and listing the kinds of source the loaders read.
        """
        return self._entry_for(os.fspath(src)).loader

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
        entry = self._entry_for(s)
        out = entry.loader.load(s, LoadOptions(**options))
        if not isinstance(out, Source):
            raise WorldError(f"world source {s!r}: loader {entry.name!r} returned "
                             f"{type(out).__name__}, expected a Source")
        if out.loader != entry.name:
            out = Source(out.world, out.grid, out.name, entry.name)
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

    Examples
    --------
    A generated 300 m city (seed 1) and the shipped extract of Helsinki:

    >>> city = load_world("city:1:300")
    >>> len(city.buildings), city.levels[:3], city.bounds[:2]
    (54, (55.0, 65.0, 75.0), (-150.0, -150.0))
    >>> helsinki = load_world("helsinki")
    >>> helsinki.georef is not None and len(helsinki.buildings) > 500
    True
    """
    return registry.load_world(src, **options)


__all__ = ["BUILTINS", "GROUP", "LoadOptions", "LoaderEntry", "LoaderProblem",
           "LoaderRegistry", "Source", "WorldLoader", "load_source", "load_world", "registry"]
