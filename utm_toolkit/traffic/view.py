"""Traffic in meshcat and in a figure.

:func:`traffic_scene` extends the world's scene (:func:`utm_toolkit.viz.build_scene`) with
every accepted flight as an animated marker (keyframes at its 4D trajectory rows, or at the
flown tracks after :func:`.fly.fly_traffic`; hidden before take-off and after landing), a
flown drone coloured red while it is outside its operational intent (its excursions), the
losses of separation as red markers while they last, and optionally some flights'
intents as translucent volumes visible during their time windows. The animation runs
``speedup`` times faster than real time. :func:`save_traffic_figure` plots losses of
separation and delays over time.

Scene tree additions::

    /traffic/drones/<flight_id>      animated marker, coloured by priority class
    /traffic/drones/<flight_id>/outside  red over the marker while outside its intent
    /traffic/conflicts/<k>           a loss-of-separation event, shown while it lasts
    /traffic/intents/<flight_id>/<k> a Volume4D prism, shown over its time window
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.outputs import atomic_path, check_output_file

PRIORITY_COLORS = ((0.12, 0.47, 0.71), (1.00, 0.50, 0.05), (0.84, 0.15, 0.16),
                   (0.58, 0.40, 0.74), (0.17, 0.63, 0.17))
#: Loss-of-separation markers drawn at most.
MAX_CONFLICT_MARKERS = 500


def _scene_shift(scene: Any) -> np.ndarray:
    """The translation the world scene applied to its top-level nodes (its camera centring),
    read back from its own ``set_transform`` of ``/ground``."""
    import umsgpack

    for blob in scene.commands:
        cmd = umsgpack.unpackb(blob)
        if cmd.get("type") == "set_transform" and cmd.get("path") == "/ground":
            m = np.asarray(cmd["matrix"], dtype=float)
            return m[12:15]
    return np.zeros(3)


class _Commands:
    def __init__(self) -> None:
        self.blobs: list[bytes] = []
        self.paths: list[str] = []

    def send(self, cmd: Any) -> None:
        import umsgpack

        self.blobs.append(umsgpack.packb(cmd.lower()))

    @staticmethod
    def path(p: str) -> Any:
        from meshcat.path import Path as MPath

        return MPath(tuple(e for e in p.split("/") if e))


def _hex(rgb: Sequence[float]) -> int:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def traffic_scene(result: Any, flight: Any = None, *, intents: int | Sequence[str] = 0,
                  speedup: float = 20.0, marker_m: float | None = None,
                  conflicts: bool = True, **scene_kw: Any) -> Any:
    """The meshcat :class:`~utm_toolkit.viz.Scene` of a :class:`~.core.TrafficResult`.

    Parameters
    ----------
    flight
        A :class:`~.fly.TrafficFlight`: animate the flown tracks instead of the plans.
    intents
        Draw the intents of the first N accepted flights, or of the given flight ids.
    speedup
        Playback speed over real time.
    marker_m
        Marker radius (m); default 1 % of the world's size (drones are invisible at city
        scale otherwise).
    **scene_kw
        Passed to :func:`utm_toolkit.viz.build_scene` (``max_faces``, ``color_by``, ...).
    """
    import meshcat.geometry as g
    from meshcat.animation import Animation, AnimationClip
    from meshcat.commands import SetAnimation, SetObject, SetTransform

    from ..viz import build_scene

    sp = float(speedup)
    if not math.isfinite(sp) or sp <= 0:
        raise InputError(f"speedup {speedup!r} must be a number > 0")
    base = build_scene(world=result.world, **scene_kw)
    shift = _scene_shift(base)
    x0, y0, _, x1, y1, _ = base.bounds
    size = max(x1 - x0, y1 - y0, 1.0)
    mk = float(marker_m) if marker_m else max(1.0, 0.01 * size)
    c = _Commands()
    anim = Animation(default_framerate=sp)
    tracks = flight.tracks if flight is not None else {}
    t_all: list[float] = []

    def clip(path: str) -> Any:
        cl = anim.clips.get(c.path(path))
        if cl is None:
            cl = anim.clips[c.path(path)] = AnimationClip(fps=sp)
        return cl

    def visibility(path: str, t_on: float, t_off: float) -> None:
        cl = clip(path)
        eps = 1e-3
        keys = [(0.0, 0.0), (max(0.0, t_on - eps), 0.0), (t_on, 1.0), (t_off, 1.0),
                (t_off + eps, 0.0)]
        for t, s in keys:
            cl.set_property(float(t), "scale", "vector3", [s, s, s])

    for f in result.accepted:
        fid = f.request.flight_id
        name = _node(fid)
        path = f"/traffic/drones/{name}"
        col = PRIORITY_COLORS[int(f.request.priority) % len(PRIORITY_COLORS)]
        c.send(SetObject(g.Sphere(mk), g.MeshLambertMaterial(color=_hex(col)), c.path(path)))
        c.paths.append(path)
        t, p = tracks.get(fid, (f.t, f.xyz))
        cl = clip(path)
        # keyframes at the rows: the marker moves in straight lines between them, like the
        # trajectory; a flown track is resampled to at most 2 keys per second
        if len(t) > 2 and t[-1] - t[0] > 0 and len(t) > 2 * (t[-1] - t[0]):
            ts = np.linspace(t[0], t[-1], max(2, int(2 * (t[-1] - t[0]))))
            p = np.column_stack([np.interp(ts, t, p[:, k]) for k in range(3)])
            t = ts
        for tk, pk in zip(t.tolist(), p.tolist(), strict=True):
            cl.set_property(float(tk), "position", "vector3", [float(v) for v in pk])
        visibility(path, float(t[0]), float(t[-1]))
        t_all.append(float(t[-1]))
        spans = flight.excursion_spans.get(fid, []) if flight is not None else []
        if spans:
            out = f"{path}/outside"
            c.send(SetObject(g.Sphere(1.3 * mk), g.MeshLambertMaterial(color=0xE02020),
                             c.path(out)))
            c.paths.append(out)
            ocl = clip(out)
            ocl.set_property(0.0, "scale", "vector3", [0.0, 0.0, 0.0])
            for a, b in spans:
                b = max(b, a + 0.5)  # a single sample outside still shows
                for tk, sc in ((a - 1e-3, 0.0), (a, 1.0), (b, 1.0), (b + 1e-3, 0.0)):
                    ocl.set_property(float(max(tk, 0.0)), "scale", "vector3", [sc, sc, sc])
    if conflicts:
        byid = {f.request.flight_id: f for f in result.accepted}
        k = 0
        for (a, _b), events in sorted(result.conflicts.pairs.items()):
            for lo, hi in events:
                if k >= MAX_CONFLICT_MARKERS:
                    break
                fa = byid[a]
                pa = fa.plan.position(np.array([0.5 * (lo + hi)]))[0]
                path = f"/traffic/conflicts/{k}"
                c.send(SetObject(g.Sphere(2.5 * mk), g.MeshLambertMaterial(
                    color=0xE02020, opacity=0.5, transparent=True), c.path(path)))
                c.paths.append(path)
                T = np.eye(4)
                T[:3, 3] = pa
                c.send(SetTransform(T, c.path(path)))
                visibility(path, lo, max(hi, lo + 2.0))
                k += 1
    _add_intents(c, result, intents, visibility)
    if getattr(result, "constraints", None) is not None:
        _add_constraints(c, result, clip, t_all)
    # every clip must last as long as the longest, or each would loop on its own period
    t_stop = max((tr.frames[-1] for cl in anim.clips.values() for tr in cl.tracks.values()),
                 default=0.0)
    for cl in anim.clips.values():
        for tr in cl.tracks.values():
            if tr.frames[-1] < t_stop:
                tr.frames.append(t_stop)
                tr.values.append(tr.values[-1])
    if anim.clips:
        T = np.eye(4)
        T[:3, 3] = shift
        c.send(SetTransform(T, c.path("/traffic")))
        c.send(SetAnimation(anim, play=True, repetitions=1000))
    notes = list(base.notes)
    if t_all:
        notes.append(f"{len(result.accepted)} flights animated at {sp:g}x real time "
                     f"({max(t_all) / sp:.0f} s of playback)")
    return dataclasses.replace(base, commands=base.commands + tuple(c.blobs),
                               paths=base.paths + tuple(c.paths), notes=tuple(notes))


def _add_constraints(c: _Commands, result: Any, clip: Any, t_all: list[float]) -> None:
    """The constraint volumes, each shown from its publication while active
    (:func:`utm_toolkit.viz.constraint_meshes`), within the traffic's day."""
    import meshcat.geometry as g
    from meshcat.commands import SetObject

    from ..viz import constraint_meshes

    t_end = max(t_all, default=0.0) + 1.0
    ceiling = float(result.world.bounds[5]) if result.world is not None else None
    for m in constraint_meshes(result.constraints, 0.0, t_end, ceiling):
        if not m.visible:
            continue
        path = "/traffic" + m.path
        geom = g.TriangularMeshGeometry(np.asarray(m.vertices, np.float32),
                                        np.asarray(m.faces, np.uint32))
        c.send(SetObject(geom, g.MeshLambertMaterial(color=_hex(m.rgb), opacity=m.opacity,
                                                     transparent=True), c.path(path)))
        c.paths.append(path)
        cl = clip(path)
        eps = 1e-3
        keys = [(0.0, 0.0)]
        for a, b in m.visible:
            keys += [(max(0.0, a - eps), 0.0), (a, 1.0), (b, 1.0), (b + eps, 0.0)]
        for t, sc in sorted(keys):
            cl.set_property(float(t), "scale", "vector3", [sc, sc, sc])


def _node(fid: str) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.\-]+", "_", fid).strip("_") or "flight"


def _add_intents(c: _Commands, result: Any, which: int | Sequence[str], visibility: Any
                 ) -> None:
    import meshcat.geometry as g
    from meshcat.commands import SetObject

    if isinstance(which, int):
        ids = [f.request.flight_id for f in result.accepted[: max(0, which)]]
    else:
        ids = list(which)
    if not ids:
        return
    iset = result.intents()
    for fid in ids:
        if fid not in iset.ids:
            raise InputError(f"intents of flight {fid!r}: not an accepted flight")
        for k, v in enumerate(iset.volumes_of(fid)):
            ring = np.asarray(v.shape().exterior.coords)[:-1]
            verts, faces = _prism(ring, v.altitude_lower, v.altitude_upper)
            path = f"/traffic/intents/{_node(fid)}/{k}"
            c.send(SetObject(g.TriangularMeshGeometry(verts.astype(np.float32),
                                                      faces.astype(np.uint32)),
                             g.MeshLambertMaterial(color=0x30A0E0, opacity=0.15,
                                                   transparent=True, depthWrite=False),
                             c.path(path)))
            c.paths.append(path)
            visibility(path, v.time_start, v.time_end)


def _prism(ring: np.ndarray, z0: float, z1: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed triangle mesh of a polygon ring extruded from z0 to z1 (fan caps: the
    buffer polygons are star-shaped around their centroid)."""
    n = len(ring)
    ctr = ring.mean(axis=0)
    bot = np.column_stack([ring, np.full(n, z0)])
    top = np.column_stack([ring, np.full(n, z1)])
    verts = np.vstack([bot, top, [[ctr[0], ctr[1], z0], [ctr[0], ctr[1], z1]]])
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, n + j), (i, n + j, n + i), (2 * n, j, i), (2 * n + 1, n + i, n + j)]
    return verts, np.asarray(faces)


def save_traffic_figure(result: Any, path: str | Path, bin_s: float = 60.0) -> Path:
    """A PNG of losses of separation (this strategy and the unmanaged baseline) and of the
    accepted flights' delays over time (by requested departure), rejections marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(path)
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    starts = [ev[0] for evs in result.conflicts.pairs.values() for ev in evs]
    base = ([ev[0] for evs in result.unmanaged.pairs.values() for ev in evs]
            if result.unmanaged is not None else [])
    horizon = max([f.arrival_s for f in result.accepted] + starts + base + [bin_s])
    edges = np.arange(0.0, horizon + bin_s, bin_s)
    if base:
        ax1.hist(base, edges, color="0.6", label="unmanaged (solo routes on time)")
    ax1.hist(starts, edges, color="tab:red", alpha=0.8, label=f"{result.strategy}")
    ax1.set_ylabel(f"LoS events / {bin_s:g} s")
    ax1.legend(loc="upper right")
    ax1.set_title(f"{result.strategy}: {len(result.accepted)}/{len(result.flights)} accepted, "
                  f"{result.conflicts.conflict_pairs} conflicting pairs "
                  f"(H {result.h_m:g} m, V {result.v_m:g} m)")
    acc = result.accepted
    x = np.array([f.request.requested_departure_s for f in acc])
    y = np.array([f.delay_s for f in acc])
    ax2.scatter(x, y, s=6, color="tab:blue", label="accepted flight")
    if len(x) >= 30:
        order = np.argsort(x)
        k = max(3, len(x) // 30)
        ax2.plot(x[order], np.convolve(y[order], np.ones(k) / k, mode="same"), color="k",
                 lw=1.2, label=f"running mean ({k} flights)")
    rej = [f.request.requested_departure_s for f in result.rejected]
    if rej:
        ax2.scatter(rej, np.zeros(len(rej)), marker="x", color="tab:red", s=20,
                    label="rejected")
    ax2.set_xlabel("time (s from the scenario start; delays by requested departure)")
    ax2.set_ylabel("arrival delay (s)")
    ax2.legend(loc="upper left")
    fig.tight_layout()
    try:
        check_output_file(out, "figure", create_parent=True)
        with atomic_path(out, "figure") as tmp:
            fig.savefig(tmp, dpi=110, format=Path(out).suffix[1:].lower() or "png")
    finally:
        plt.close(fig)
    return out
