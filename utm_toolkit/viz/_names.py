"""Names of meshcat scene-tree nodes."""

from __future__ import annotations

import re


def node_name(name: str) -> str:
    """A meshcat path element: no '/', printable, non-empty."""
    s = re.sub(r"[^A-Za-z0-9_.\-]+", "_", str(name)).strip("_")
    return s or "unnamed"
