"""Data derived from a World or an OccupancyGrid, kept exactly as long as that object lives.

The toolkit's one cache policy: what is expensive to derive from a world or a grid (its
clearance model, a planning raster, a planner's prepared lattice, an OMPL distance field) is
stored on the object itself, under a key naming what was derived and from which settings.
Nothing else holds it, so it is freed with the object (a long-lived session does not pin
worlds it no longer uses), and a planner instance holds no grids of its own. Each object keeps
at most :data:`PER_OBJECT` entries per namespace, least recently used first out.

:func:`clear` forgets derived data (everything, one namespace, or one object's), for tests,
notebooks and :meth:`PlannerRegistry.reload`.
"""

from __future__ import annotations

import threading
import weakref
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

T = TypeVar("T")

#: Entries kept per object and namespace (LRU beyond that).
PER_OBJECT = 8

_ATTR = "_utm_derived"
#: Objects that carry derived data (weakly), so :func:`clear` can reach them.
_OWNERS: weakref.WeakSet[Any] = weakref.WeakSet()
_LOCK = threading.RLock()


def _store(obj: Any) -> dict[str, OrderedDict[Hashable, Any]]:
    store = obj.__dict__.get(_ATTR)
    if store is None:
        store = {}
        # frozen dataclasses (OccupancyGrid) refuse setattr; their __dict__ does not
        obj.__dict__[_ATTR] = store
        _OWNERS.add(obj)
    return store  # type: ignore[no-any-return]


def derived(obj: Any, namespace: str, key: Hashable, build: Callable[[], T]) -> T:
    """The value derived from ``obj`` under ``(namespace, key)``, built once by ``build()``.

    ``build`` must not depend on anything but ``obj`` and what ``key`` names; the value may
    reference ``obj`` (it lives on ``obj``, so the cycle is collected with it).
    """
    with _LOCK:
        per = _store(obj).setdefault(namespace, OrderedDict())
        if key in per:
            per.move_to_end(key)
            return per[key]  # type: ignore[no-any-return]
    value = build()
    with _LOCK:
        per = _store(obj).setdefault(namespace, OrderedDict())
        per[key] = value
        per.move_to_end(key)
        while len(per) > PER_OBJECT:
            per.popitem(last=False)
    return value


def peek(obj: Any, namespace: str, key: Hashable) -> Any | None:
    """The derived value if it exists (without building it), else None."""
    store = obj.__dict__.get(_ATTR) or {}
    return store.get(namespace, {}).get(key)


def entries(obj: Any, namespace: str) -> list[tuple[Hashable, Any]]:
    """The (key, value) pairs derived from ``obj`` in ``namespace`` (none is built)."""
    store = obj.__dict__.get(_ATTR) or {}
    with _LOCK:
        return list(store.get(namespace, {}).items())


def clear(obj: Any | None = None, namespace: str | None = None) -> None:
    """Forget derived data: of ``obj`` (or of every object), in ``namespace`` (or all)."""
    with _LOCK:
        owners = [obj] if obj is not None else list(_OWNERS)
        for o in owners:
            store = o.__dict__.get(_ATTR)
            if not store:
                continue
            if namespace is None:
                store.clear()
            else:
                store.pop(namespace, None)


def detached(obj: T) -> T:
    """A shallow copy of ``obj`` without its derived data: what to send to another process
    (a study's workers derive their own, and the copy pickles small)."""
    import copy

    out = copy.copy(obj)
    out.__dict__.pop(_ATTR, None)  # the copy's own attribute dict; obj keeps its data
    return out
