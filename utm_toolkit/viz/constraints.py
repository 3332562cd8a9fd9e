"""Constraint volumes in meshcat: semi-transparent prisms and cylinders between their limits,
coloured by restriction, with the times each should be visible.

:func:`constraint_meshes` is what any scene draws: the static views (``utm view
--constraints``, ``--html``) add every mesh (or those active at a time), and an animated scene
(traffic) shows each mesh over its :attr:`ConstraintMesh.visible` intervals: from its
publication, while it is active.

Scene tree::

    /constraints/<id>/<k>    volume k of constraint <id>
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..geometry.constraints import ConstraintSet, ConstraintVolume
from ..geometry.constraints.timeutil import DAY_S, Interval, clip

RGB = tuple[float, float, float]

#: Colour of each restriction: prohibited red, authorisation orange, conditional yellow,
#: none grey.
RESTRICTION_COLORS: dict[str, RGB] = {
    "prohibited": (0.88, 0.12, 0.12), "authorisation": (1.0, 0.55, 0.05),
    "conditional": (0.95, 0.85, 0.10), "none": (0.60, 0.60, 0.60)}
#: Opacity of the volumes.
OPACITY = 0.35
#: Sides of a drawn cylinder.
CYLINDER_SECTIONS = 48


@dataclass(frozen=True, eq=False)
class ConstraintMesh:
    """One volume's mesh: scene ``path``, ``vertices`` (n, 3) m, ``faces`` (m, 3), colour and
    opacity, and ``visible``: the intervals (s from the epoch) it should be shown, from its
    publication while it is active."""

    path: str
    constraint_id: str
    restriction: str
    volume: int
    vertices: np.ndarray
    faces: np.ndarray
    rgb: RGB
    opacity: float
    visible: tuple[Interval, ...]


def constraint_meshes(constraints: ConstraintSet, t0: float = 0.0, t1: float = DAY_S,
                      ceiling_m: float | None = None) -> list[ConstraintMesh]:
    """The meshes of every volume of the placed ``constraints``, upper limits above
    ``ceiling_m`` (m; default the highest finite limit, else 120 m) drawn at it, with their
    visible intervals within ``[t0, t1)`` (s)."""
    from ._names import node_name

    tops = [v.upper_m for c in constraints for v in c.volumes if math.isfinite(v.upper_m)]
    cap = float(ceiling_m) if ceiling_m is not None else (max(tops) if tops else 120.0)
    out: list[ConstraintMesh] = []
    used: set[str] = set()
    for c in constraints:
        name = node_name(c.id)
        while name in used:
            name += "_"
        used.add(name)
        for k, v in enumerate(c.volumes):
            mesh = volume_mesh(v, cap)
            if mesh is None:
                continue
            vis = [iv for iv in clip(c.volume_intervals(k, t0, t1), max(t0, c.published_s), t1)]
            out.append(ConstraintMesh(f"/constraints/{name}/{k}", c.id, c.restriction.value, k,
                                      mesh[0], mesh[1], RESTRICTION_COLORS[c.restriction.value],
                                      OPACITY, tuple(vis)))
    return out


def volume_mesh(v: ConstraintVolume, ceiling_m: float) -> tuple[np.ndarray, np.ndarray] | None:
    """A closed triangle mesh (vertices m, faces) of a placed volume between its limits
    (clipped to ``[0, ceiling_m]``); None when nothing is left."""
    import trimesh

    lo = max(0.0, v.lower_m)
    hi = min(v.upper_m, ceiling_m)
    if not hi - lo > 1e-6:
        return None
    s = v.shape
    assert s is not None
    if s.center is not None:
        m = trimesh.creation.cylinder(radius=s.radius_m, height=hi - lo,
                                      sections=CYLINDER_SECTIONS)
        m.apply_translation((s.center[0], s.center[1], 0.5 * (lo + hi)))
    else:
        m = trimesh.creation.extrude_polygon(v.geometry, hi - lo)
        m.apply_translation((0.0, 0.0, lo))
    return np.asarray(m.vertices, float), np.asarray(m.faces, np.int64)
