"""utm_toolkit.viz: the city, margins, grid, routes and the flown drone in meshcat.

Public API
----------
- :func:`show` builds the scene and writes HTML / PNG and/or serves it live (what
  ``utm view``, ``utm plan --view`` and ``utm simulate --view`` call).
- :func:`export_html` writes the self-contained static HTML file (``make demo``).
- :func:`build_scene`, :class:`Scene`, :func:`save_png`, :class:`ViewerServer`,
  :func:`load_routes`, :func:`load_flight` for finer control.
- :func:`constraint_meshes` (:mod:`.constraints`): the meshes of airspace constraint volumes
  and the times each should be visible (for animated scenes).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .constraints import ConstraintMesh, constraint_meshes
from .figures import save_png
from .html import scene_html, write_html
from .inputs import Flight, load_flight, load_routes
from .scene import Scene, build_scene
from .server import ViewerServer

if TYPE_CHECKING:  # pragma: no cover
    from ..geometry.grid import OccupancyGrid
    from ..geometry.world import World

__all__ = [
    "ConstraintMesh", "Flight", "Scene", "ViewerServer", "build_scene", "constraint_meshes",
    "export_html", "load_flight", "load_routes", "save_png", "scene_html", "show",
    "stop_servers",
]

#: Servers started by :func:`show` with ``block=False``, stopped by :func:`stop_servers`.
_SERVERS: list[ViewerServer] = []

_PNG_KEYS = ("regulation", "start", "goal", "color_by", "max_faces", "network")


def show(
    world: World | None = None,
    grid: OccupancyGrid | None = None,
    routes: Any = (),
    flight: Any = None,
    margin_m: float | None = None,
    html: str | os.PathLike[str] | None = None,
    png: str | os.PathLike[str] | None = None,
    serve: bool = False,
    *,
    port: int | None = None,
    block: bool = True,
    quiet: bool = False,
    **scene_kw: Any,
) -> str:
    """Show a world, grid, routes and a flight: write HTML and/or PNG, and/or serve live.

    Parameters
    ----------
    world, grid, routes, flight, margin_m
        As :func:`build_scene`: routes may be PlanResults, route dicts, route files or
        directories; flight a trajectory CSV path, ``sim.Trajectory``, ``sim.FlightResult``
        or an array with columns t,x,y,z[,...].
    html
        Write the self-contained static HTML file here.
    png
        Write the top-down + side-on matplotlib PNG here.
    serve
        Start a meshcat server on 127.0.0.1 and print its URL. Implied when neither ``html``
        nor ``png`` is given.
    port
        Port for ``serve`` (None: a free one; in use: another one, with a message).
    block
        With ``serve``: keep serving until Ctrl-C / SIGTERM, then stop the server. With
        ``block=False`` the server keeps running on a thread of this process until
        :func:`stop_servers` or process exit.
    quiet
        Do not print notes (merging, decimation, skipped routes) and URLs to stderr/stdout.
    **scene_kw
        Passed to :func:`build_scene` (``regulation``, ``start``, ``goal``, ``color_by``,
        ``show_levels``, ``drone_scale``, ``max_faces``, ``max_grid_boxes``,
        ``constraints``, ``constraints_at``).

    Returns
    -------
    str
        The URL when serving, else the HTML path if written, else the PNG path.

    Raises
    ------
    InputError
        Malformed or mismatched routes/flight (naming the file), unwritable outputs, a bad
        port.
    """
    serve = serve or (html is None and png is None)
    scene = build_scene(world=world, grid=grid, routes=routes, flight=flight,
                        margin_m=margin_m, **scene_kw)
    if not quiet:
        for note in scene.notes:
            print(f"utm view: {note}", file=sys.stderr)
    out = ""
    if png is not None:
        png_kw = {k: v for k, v in scene_kw.items() if k in _PNG_KEYS}
        out = str(save_png(png, world=world, grid=grid, routes=routes, flight=flight,
                           margin_m=margin_m, **png_kw))
        if not quiet:
            print(f"wrote {out}")
    if html is not None:
        out = str(write_html(scene, html))
        if not quiet:
            print(f"wrote {out}")
    if serve:
        server = ViewerServer(scene, port=port)
        out = server.url
        if block:
            server.serve_forever(announce=None if not quiet else (lambda s: None))
        else:
            _SERVERS.append(server)
            if not quiet:
                if server.note:
                    print(server.note, file=sys.stderr)
                print(f"meshcat viewer at {server.url}", flush=True)
    return out


def stop_servers() -> None:
    """Stop every server :func:`show` left running with ``block=False``."""
    while _SERVERS:
        _SERVERS.pop().stop()


def export_html(target: Scene | str | os.PathLike[str],
                path: str | os.PathLike[str] | None = None, **scene_kw: Any) -> Path:
    """Write a self-contained static HTML file and return its absolute path.

    Either ``export_html(scene, path)`` with a built :class:`Scene`, or
    ``export_html(path, world=..., routes=..., ...)`` with :func:`build_scene`'s arguments.
    """
    if isinstance(target, Scene):
        if path is None:
            raise TypeError("export_html(scene, path): path is missing")
        return write_html(target, path)
    if path is not None:
        raise TypeError("export_html(path, **scene_args) takes the path once")
    return write_html(build_scene(**scene_kw), target)
