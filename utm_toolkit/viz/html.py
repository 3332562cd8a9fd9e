"""Self-contained static HTML export of a :class:`~.scene.Scene` (meshcat's static export).

The file inlines meshcat's viewer (``main.min.js``) and the scene's commands, so it opens from
disk without a server or network. Commands are decoded and applied synchronously in order
(meshcat's own export uses one ``fetch`` per command, whose completion order is not
guaranteed; a property could then land before its object).
"""

from __future__ import annotations

import base64
import os
from pathlib import Path

from ..io.outputs import atomic_write
from .scene import Scene

_TEMPLATE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<script>
{mainjs}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var cmds = [
{commands}
  ];
  for (var i = 0; i < cmds.length; i++) {{
    var s = atob(cmds[i]);
    var a = new Uint8Array(s.length);
    for (var k = 0; k < s.length; k++) a[k] = s.charCodeAt(k);
    viewer.handle_command_bytearray(a);
  }}
  window.utm_scene_loaded = cmds.length;
}})();
</script>
</body>
</html>
"""


def viewer_dir() -> Path:
    """Directory of meshcat's bundled browser viewer (index.html, main.min.js)."""
    import meshcat

    return Path(meshcat.__file__).resolve().parent / "viewer" / "dist"


def scene_html(scene: Scene, title: str = "utm-toolkit scene") -> str:
    """The scene as one self-contained HTML document (str)."""
    mainjs = (viewer_dir() / "main.min.js").read_text(encoding="utf-8")
    cmds = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in scene.commands)
    safe_title = title.replace("&", "&amp;").replace("<", "&lt;")
    return _TEMPLATE.format(title=safe_title, mainjs=mainjs, commands=cmds)


def write_html(scene: Scene, path: str | os.PathLike[str], title: str = "utm-toolkit scene"
               ) -> Path:
    """Write :func:`scene_html` to ``path``; return the absolute path.

    Raises
    ------
    OutputError
        When the file cannot be written (folder missing, permission, full disk, not a
        regular file); nothing is left at ``path`` then.
    """
    p = Path(path)
    atomic_write(p, scene_html(scene, title), "HTML file")
    return p.resolve()
