"""The one place geodata loaders open their input files.

Every real-city loader (OpenStreetMap, GeoJSON, GeoParquet) reads its file through
:func:`read_input`, so safe reading (size caps, special files) can be added here once for all
of them.
"""

from __future__ import annotations

import os

from ...errors import WorldError


def read_input(path: str, what: str) -> bytes:
    """The bytes of ``path``; a one-line :class:`WorldError` naming the file and ``what`` it
    should be (e.g. ``"an OpenStreetMap .osm.pbf file"``) when it cannot be read."""
    if not os.path.exists(path):
        raise WorldError(f"{path}: no such file (expected {what})")
    if os.path.isdir(path):
        raise WorldError(f"{path}: is a directory (expected {what})")
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except OSError as exc:
        raise WorldError(f"{path}: cannot read ({exc.strerror or exc})") from None
