"""A complete world loader to copy: box buildings from a small CSV file (``*.boxes.csv``).

Copy this file into your own package, rename the class, change ``name``, ``summary``,
``matches`` and ``load``, and register it (see ``README.md`` beside this file)::

    from utm_toolkit.geometry.loaders import registry
    registry.register(BoxesCsvLoader())            # in-process

or, from another package's ``pyproject.toml``::

    [project.entry-points."utm_toolkit.world_loaders"]
    boxes-csv = "my_package.my_loader:BoxesCsvLoader"

The file format read here (one building per line, ``#`` starts a comment, the header line
is required)::

    name,kind,xmin,ymin,xmax,ymax,height_m
    hall,building,-10,-5,10,5,30
    pad,helipad,20,20,30,30,2

Every box stands on the ground (z = 0) and rises ``height_m`` metres; ``kind`` is the tag
the regulation profiles refer to (``building``, ``helipad``, ...). It imports only the
public API (absolute imports), so it works unchanged outside the toolkit.
"""

from __future__ import annotations

import csv

from utm_toolkit.errors import WorldError
from utm_toolkit.geometry.building import Building
from utm_toolkit.geometry.loaders import LoadOptions, Source
from utm_toolkit.geometry.raster import parse_levels
from utm_toolkit.geometry.world import CEILING_M, PAPER_LEVELS, World, default_bounds
from utm_toolkit.io import check_number, read_text, shown
from utm_toolkit.io.limits import MAX_COORD_M, MAX_SIZE_M

#: The header the file must start with (after comments).
COLUMNS = ("name", "kind", "xmin", "ymin", "xmax", "ymax", "height_m")


class BoxesCsvLoader:
    """Box buildings from a ``*.boxes.csv`` file."""

    # The registry keys loaders by `name` (unique) and lists every `summary` when a source is
    # not understood, so the summary says what a user would type.
    name = "boxes-csv"
    summary = "a .boxes.csv file of box buildings (name,kind,xmin,ymin,xmax,ymax,height_m)"

    def matches(self, src: str) -> bool:
        # Look at the string only: the registry asks every loader in turn, and a loader that
        # opened files here would slow down (or break) every other source.
        return src.lower().endswith(".boxes.csv")

    def load(self, src: str, options: LoadOptions) -> Source:
        # Errors are WorldError (a UTMError): one line naming the file, the line and what
        # was expected. The CLI prints it and exits with status 2, without a traceback.
        # Read through the input layer (utm_toolkit/io/README.md): regular files only (a
        # FIFO or /dev/zero is refused, not read forever), a size cap, strict UTF-8.
        text = read_text(src, "boxes file", max_bytes=64 << 20, error=WorldError)
        entries: list[tuple[int, list[str]]] = []  # (line number, cells), comments dropped
        for ln, line in enumerate(text.splitlines(), start=1):
            body = line.split("#", 1)[0].strip()
            if body:
                entries.append((ln, next(csv.reader([body]))))
        if not entries or tuple(c.strip() for c in entries[0][1]) != COLUMNS:
            raise WorldError(f"{src}: the first line must be the header {','.join(COLUMNS)}")
        buildings: list[Building] = []
        for ln, row in entries[1:]:
            if len(row) != len(COLUMNS):
                raise WorldError(f"{src} line {ln}: expected {len(COLUMNS)} values "
                                 f"({','.join(COLUMNS)}), got {len(row)}")
            name, kind = row[0].strip(), row[1].strip() or "building"
            # Numbers within the documented limits (utm_toolkit.io.limits) before anything is
            # built: a coordinate of 1e300 m never reaches FCL.
            def bad(m: str, ln: int = ln, row: list[str] = row) -> WorldError:
                return WorldError(f"{src} line {ln}: xmin..height_m must be numbers (m) "
                                  f"within +-{MAX_COORD_M:g}, got {shown(row[2:])}")

            x0, y0, x1, y1 = (check_number(v, "x", -MAX_COORD_M, MAX_COORD_M, error=bad)
                              for v in row[2:6])
            h = check_number(row[6], "height_m", error=bad)
            if not (x1 > x0 and y1 > y0):
                raise WorldError(f"{src} line {ln}: expected xmin < xmax and ymin < ymax")
            if not (0 < h <= MAX_SIZE_M):
                raise WorldError(f"{src} line {ln}: height_m must be > 0 m, got {h:g}")
            buildings.append(Building.box(name or f"box_{ln}", (x1 - x0, y1 - y0, h),
                                          ((x0 + x1) / 2, (y0 + y1) / 2, h / 2), kind=kind))
        if not buildings:
            raise WorldError(f"{src}: no buildings after the header")
        # Options a format has no use for are ignored (resolution_m, origin); `levels`
        # applies to every world: its flight levels, the paper's by default.
        levels = PAPER_LEVELS if options.levels is None else parse_levels(options.levels)
        # A 10 m free border around the buildings, up to the 400 ft ceiling (or the tallest
        # building when it is higher).
        top = max(CEILING_M, max(b.top_m for b in buildings))
        world = World(buildings, default_bounds(buildings, pad_m=10.0, zmax=top), levels,
                      source=src)
        # A building source has no occupancy grid of its own: planners that need one
        # rasterise the world.
        return Source(world, None, src)
