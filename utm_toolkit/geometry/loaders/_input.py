"""The one place geodata loaders open their input files.

Every real-city loader (OpenStreetMap, GeoJSON, GeoParquet) reads its file through
:func:`read_input`, which reads through the input layer (:mod:`utm_toolkit.io`): regular
files only (a FIFO or ``/dev/zero`` is refused, never read forever), a size cap per format,
one-line errors naming the file and what it should be.
"""

from __future__ import annotations

import os

from ...errors import WorldError
from ...io.inputs import read_bytes


def read_input(path: str, what: str, kind: str = "geodata file") -> bytes:
    """The bytes of ``path``; a one-line :class:`WorldError` naming the file and ``what`` it
    should be (e.g. ``"an OpenStreetMap .osm.pbf file"``) when it cannot be read, is not a
    regular file or is larger than ``kind``'s cap (:data:`utm_toolkit.io.MAX_BYTES`)."""
    if not os.path.lexists(path):
        raise WorldError(f"{path}: no such file (expected {what})")
    return read_bytes(path, kind, error=lambda m: WorldError(f"{m} (expected {what})"))
