"""Entry-point plugins, loaded safely: the reading half of :mod:`._registry`, the one
registry type of planners, world loaders and traffic strategies. A plugin that fails to
import is reported, never fatal."""

from __future__ import annotations

import importlib.metadata as md
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

#: Our own distribution: its entry points come first, so a plugin cannot shadow a built-in.
OWN = "utm-toolkit"


@dataclass(frozen=True)
class Plugin:
    """One entry point of a group: the object it names, or why it could not be loaded."""

    name: str
    value: str
    distribution: str
    version: str
    obj: Any = None
    error: str | None = None

    @property
    def label(self) -> str:
        return f"{self.name} = {self.value}"


def entry_points(group: str) -> Iterator[Plugin]:
    """Every entry point of ``group``, ours first, then by distribution and name; each is
    loaded when the iteration reaches it, so what a plugin's import does sees the ones
    before it already handled."""
    eps = sorted(md.entry_points(group=group),
                 key=lambda e: (0 if e.dist and e.dist.name == OWN else 1,
                                e.dist.name if e.dist else "", e.name))
    for ep in eps:
        dist = ep.dist.name if ep.dist else "?"
        version = ep.dist.version if ep.dist else "?"
        try:
            obj = ep.load()
        except Exception as exc:  # a plugin's import failure must not break the others
            yield Plugin(ep.name, ep.value, dist, version,
                         error=f"import failed: {type(exc).__name__}: {exc}")
        else:
            yield Plugin(ep.name, ep.value, dist, version, obj=obj)
