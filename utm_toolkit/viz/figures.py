"""The scene as a PNG without a browser: top-down (x-y) and side-on (x-z) matplotlib panels.

Uses matplotlib's object API with the Agg canvas (no pyplot, so no global backend change).
Colours match the meshcat scene: buildings on the same height scale, routes in the same order.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..io.outputs import atomic_path
from .scene import (
    GRID_COLOR,
    KIND_COLORS,
    MARGIN_COLOR,
    MAX_FACES,
    ROUTE_COLORS,
    _boxes_mesh,
    _margins,
    height_color,
    offset_mesh,
    scene_inputs,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.grid import OccupancyGrid
    from ..geometry.world import World


def _facing(v: np.ndarray, f: np.ndarray, axis: int, sign: float) -> np.ndarray:
    """Triangles (K, 3, 3) whose normal points along ``sign * axis``; projected along that
    axis, the faces facing the viewer cover a closed mesh's silhouette exactly."""
    tri = v[f]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    return tri[sign * n[:, axis] > 1e-12]


def save_png(
    path: str | os.PathLike[str],
    world: World | None = None,
    grid: OccupancyGrid | None = None,
    routes: Any = (),
    flight: Any = None,
    margin_m: float | None = None,
    regulation: str | None = None,
    start: Sequence[float] | None = None,
    goal: Sequence[float] | None = None,
    color_by: str = "height",
    max_faces: int = MAX_FACES,
    dpi: int = 120,
    title: str | None = None,
    network: Any = None,
) -> Path:
    """Write a PNG with the top-down and the side-on (from the south) view of the scene.

    Parameters are those of :func:`~utm_toolkit.viz.scene.build_scene`; ``dpi`` sets the
    resolution; ``network`` (a :class:`~utm_toolkit.geometry.network.Network`) draws its
    cruise edges coloured by layer. Returns the absolute path written.

    Raises
    ------
    InputError
        Routes or flight outside the world's frame, malformed inputs, unwritable path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    results, fl, bounds = scene_inputs(world, grid, routes, flight)
    x0, y0, _, x1, y1, z1 = bounds

    fig = Figure(figsize=(13, 6.0), dpi=dpi)
    FigureCanvasAgg(fig)
    ax_top, ax_side = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.25]})
    ax_top.set_title("top-down (x east, y north)")
    ax_side.set_title("side-on, seen from the south (x east, z up)")

    if grid is not None:
        occ = np.asarray(grid.data, dtype=bool).any(axis=0)
        gx0, gy0, gx1, gy1 = grid.extent
        ax_top.imshow(np.where(occ, 1.0, np.nan), origin="lower", extent=(gx0, gx1, gy0, gy1),
                      cmap="Greys", vmin=0, vmax=1.6, alpha=0.6, interpolation="nearest",
                      zorder=1)
        ax_top.plot([], [], "s", color=GRID_COLOR, alpha=0.6, label="grid (any level)")

    if world is not None and world.buildings:
        blds = world.buildings
        total = sum(len(b.mesh.faces) for b in blds)
        boxes = total > max_faces
        tops = np.array([b.top_m for b in blds])
        hmin, hmax = float(tops.min()), float(tops.max())
        arrays = []
        for b in blds:
            if boxes:
                lo, hi = np.asarray(b.mesh.bounds)
                arrays.append(_boxes_mesh(lo[None], hi[None]))
            else:
                arrays.append((np.asarray(b.mesh.vertices, float), np.asarray(b.mesh.faces)))
        colors = [KIND_COLORS.get(b.kind, (0.6, 0.6, 0.6)) if color_by == "kind"
                  else height_color(t, hmin, hmax) for b, t in zip(blds, tops, strict=True)]
        margins = _margins(world, margin_m, regulation)
        if margins is not None and np.any(margins > 0):
            top_m, side_m = [], []
            for (v, f), m in zip(arrays, margins, strict=True):
                if m > 0:
                    vo = offset_mesh(v, f, float(m))
                    top_m.append(_facing(vo, f, 2, 1.0)[:, :, :2])
                    side_m.append(_facing(vo, f, 1, -1.0)[:, :, [0, 2]])
            for ax, polys in ((ax_top, top_m), (ax_side, side_m)):
                ax.add_collection(PolyCollection(list(np.concatenate(polys)),
                                                 facecolors=MARGIN_COLOR, edgecolors="none",
                                                 alpha=0.25, zorder=2))
            ax_top.plot([], [], "s", color=MARGIN_COLOR, alpha=0.4, label="margin")
        # Painter's order: low roofs first from above, far (north) walls first from the south.
        for i in np.argsort(tops, kind="stable"):
            v, f = arrays[i]
            ax_top.add_collection(PolyCollection(list(_facing(v, f, 2, 1.0)[:, :, :2]),
                                                 facecolors=colors[i], edgecolors=colors[i],
                                                 linewidths=0.3, zorder=3))
        if color_by == "height" and hmax > hmin:
            from matplotlib import colormaps
            from matplotlib.cm import ScalarMappable
            from matplotlib.colors import ListedColormap, Normalize

            cmap = ListedColormap(colormaps["viridis"](np.linspace(0.1, 0.95, 256)))
            fig.colorbar(ScalarMappable(Normalize(hmin, hmax), cmap), ax=ax_side, pad=0.02,
                         label="building height (m)")
        ymid = np.array([float(np.mean(a[0][:, 1])) for a in arrays])
        for i in np.argsort(-ymid, kind="stable"):
            v, f = arrays[i]
            ax_side.add_collection(PolyCollection(list(_facing(v, f, 1, -1.0)[:, :, [0, 2]]),
                                                  facecolors=colors[i], edgecolors=colors[i],
                                                  linewidths=0.3, zorder=3))

    levels = tuple(world.levels) if world is not None and world.levels else (
        tuple(grid.levels) if grid is not None else ())
    for h in levels:
        ax_side.axhline(h, color="0.6", lw=0.6, ls=":", zorder=1)

    if network is not None:
        _draw_network(ax_top, ax_side, network)
    k = 0
    for r in results:
        if not r.solved or len(r.waypoints) < 2:
            continue
        c = ROUTE_COLORS[k % len(ROUTE_COLORS)]
        k += 1
        p = r.path
        ax_top.plot(p[:, 0], p[:, 1], color=c, lw=2, label=r.planner, zorder=5)
        ax_side.plot(p[:, 0], p[:, 2], color=c, lw=2, label=r.planner, zorder=5)
    if fl is not None:
        q = fl.position
        ax_top.plot(q[:, 0], q[:, 1], color="k", lw=1, ls="--", label="flight", zorder=6)
        ax_side.plot(q[:, 0], q[:, 2], color="k", lw=1, ls="--", label="flight", zorder=6)
    first = next((r for r in results if r.solved and len(r.waypoints)), None)
    start = start if start is not None else (first.waypoints[0] if first else None)
    goal = goal if goal is not None else (first.waypoints[-1] if first else None)
    for pt, col, lab in ((start, "tab:green", "start"), (goal, "tab:red", "goal")):
        if pt is not None:
            ax_top.plot([pt[0]], [pt[1]], "o", color=col, ms=8, mec="k", label=lab, zorder=7)
            ax_side.plot([pt[0]], [pt[2]], "o", color=col, ms=8, mec="k", zorder=7)

    ax_top.set_xlim(x0, x1)
    ax_top.set_ylim(y0, y1)
    ax_top.set_aspect("equal")
    ax_side.set_xlim(x0, x1)
    ax_side.set_ylim(0, max(z1, 1.0))
    for ax in (ax_top, ax_side):
        ax.set_xlabel("x (m)")
        ax.grid(True, lw=0.3, alpha=0.5)
    ax_top.set_ylabel("y (m)")
    ax_side.set_ylabel("z (m)")
    if ax_top.get_legend_handles_labels()[0]:
        ax_top.legend(loc="upper left", fontsize=8, framealpha=0.8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    out = Path(path)
    with atomic_path(out, "PNG file") as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    return out.resolve()


def _draw_network(ax_top: Any, ax_side: Any, net: Any) -> None:
    """The cruise edges of an air-route network, one colour per cruise layer, and its
    vertiport links, thin."""
    from matplotlib import colormaps
    from matplotlib.collections import LineCollection

    from .scene import network_segments

    layers = network_segments(net)
    cmap = colormaps["plasma"]
    for i, (label, kind, segs) in enumerate(layers):
        c = cmap(0.1 + 0.75 * i / max(len(layers) - 1, 1)) if kind == "cruise" else (
            (0.4, 0.4, 0.4, 1.0))
        lw = 0.9 if kind == "cruise" else 0.4
        ax_top.add_collection(LineCollection(list(segs[:, :, :2]), colors=[c], linewidths=lw,
                                             zorder=4, label=label))
        ax_side.add_collection(LineCollection(list(segs[:, :, [0, 2]]), colors=[c], linewidths=lw,
                                              zorder=4))
