"""What the contract tests of the extension points share: templates registered for a test,
an independent clearance reference (python-fcl objects built here, no toolkit geometry
code) and the values a typed option must refuse."""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from utm_toolkit._registry import Registry
from utm_toolkit.options import Option


def registered(registry: Registry[Any], templates: Iterable[Any]) -> Iterator[None]:
    """Register the ``templates`` not registered yet in ``registry`` for the time of one
    yield (a fixture's body), then unregister them."""
    added = [t for t in templates if t.name not in registry]
    for t in added:
        registry.register(t)
    yield
    for t in added:
        registry.unregister(t.name)


def fcl_clearance(boxes: list[tuple[float, ...]], route: np.ndarray) -> float:
    """Minimum distance (m) of a polyline to axis-aligned boxes (xmin, ymin, zmin, xmax, ymax,
    zmax), with python-fcl objects made here: each segment a capsule of radius ~0."""
    import fcl

    objs = []
    for b in boxes:
        lo, hi = np.asarray(b[:3], float), np.asarray(b[3:], float)
        objs.append(fcl.CollisionObject(fcl.Box(*(hi - lo)), fcl.Transform((lo + hi) / 2)))
    best = math.inf
    for a, c in zip(route[:-1], route[1:], strict=True):
        d = c - a
        length = float(np.linalg.norm(d))
        if length < 1e-12:
            seg = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform(a))
        else:
            z = d / length
            h = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
            x = np.cross(h, z)
            x /= np.linalg.norm(x)
            rot = np.stack([x, np.cross(z, x), z], axis=1)
            seg = fcl.CollisionObject(fcl.Capsule(1e-9, length), fcl.Transform(rot, (a + c) / 2))
        for o in objs:
            best = min(best, fcl.distance(o, seg, fcl.DistanceRequest(), fcl.DistanceResult()))
    return best


def bad_values(opt: Option) -> list[object]:
    """Values option ``opt`` must refuse (wrong type, out of range, not a choice)."""
    bad: list[object] = []
    if opt.type is bool:
        bad.append("perhaps")
    elif opt.type in (int, float):
        bad.append("not-a-number")
        if opt.min is not None:
            bad.append(opt.min - 1)
        if opt.max is not None:
            bad.append(opt.max + 1)
        if opt.type is int:
            bad.append(1.5)
    elif opt.type is str:
        bad.append(12)
        if opt.choices:
            bad.append("no-such-choice")
    return bad
