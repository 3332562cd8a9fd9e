"""The scene really renders in headless Chromium (SwiftShader WebGL): static HTML and live server.

The browser is Debian's chromium (scripts/install-system-deps.sh), driven by Playwright over
its pipe (no debugging port): Playwright never downloads a browser here. Each test screenshots
into its tmp_path (the path is printed), checks that the canvas is not blank, that every
building's colour is in the pixels (and goes away when the buildings are hidden: the pixels
come from the buildings, not from the sky), and reads meshcat's scene tree from the page.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from playwright.sync_api import Page

from tests.browser import WAIT_MS
from utm_toolkit.viz import ViewerServer, build_scene, export_html

from .conftest import write_flight_csv

pytestmark = pytest.mark.browser


TREE_JS = """(() => {
  const out = [];
  const walk = (node, prefix) => {
    for (const [name, child] of Object.entries(node.children)) {
      const p = prefix + '/' + name; out.push(p); walk(child, p);
    }
  };
  walk(viewer.scene_tree, '');
  return out;
})()"""

SET_VISIBLE_JS = ("(() => {{ viewer.scene_tree.find([{node!r}]).object.visible = {vis};"
                  " viewer.set_dirty(); return true; }})()")
#: Scene nodes drawn over the buildings; HIDE_JS skips absent ones (returns whether present).
OVERLAYS = ("routes", "flight", "drone", "markers")
HIDE_JS = ("(() => {{ const n = viewer.scene_tree.children[{node!r}]; if (n) {{"
           " n.object.visible = {vis}; viewer.set_dirty(); }} return !!n; }})()")


def _wait_for(page: Page, expression: str) -> None:
    page.wait_for_function(expression, timeout=WAIT_MS, polling=100)


def _png(path: Path) -> np.ndarray:
    from matplotlib.image import imread

    return np.asarray(imread(path))[:, :, :3].astype(float)


def _hsv(img: np.ndarray) -> np.ndarray:
    from matplotlib.colors import rgb_to_hsv

    return rgb_to_hsv(np.clip(img, 0, 1))


def _hue_match(hsv: np.ndarray, rgb: tuple[float, float, float], tol: float = 0.05) -> np.ndarray:
    """Pixels of the same hue as ``rgb`` (shading under white light and the faint translucent
    planes change brightness and saturation much more than hue), saturated and not dark."""
    from matplotlib.colors import rgb_to_hsv

    h0 = float(rgb_to_hsv(np.asarray(rgb, dtype=float))[0])
    dh = np.abs(hsv[:, :, 0] - h0)
    dh = np.minimum(dh, 1 - dh)
    return (dh < tol) & (hsv[:, :, 1] > 0.3) & (hsv[:, :, 2] > 0.25)


def _color_count(img: np.ndarray, rgb: tuple[float, float, float]) -> int:
    return int(np.count_nonzero(_hue_match(_hsv(img), rgb)))


def _roof_pixel(page: Page, path: str) -> tuple[int, int]:
    """Screen pixel (x, y) of the centre of a building's roof, projected by the page's camera."""
    node = path.strip("/").split("/")
    js = f"""(() => {{
      const obj = viewer.scene_tree.find({node!r}).object;
      const box = obj.children[0].geometry.boundingBox
                  || (obj.children[0].geometry.computeBoundingBox(),
                      obj.children[0].geometry.boundingBox);
      const v = viewer.camera.position.clone();
      v.set((box.min.x + box.max.x) / 2, (box.min.y + box.max.y) / 2, box.max.z);
      obj.localToWorld(v);
      v.project(viewer.camera);
      const c = viewer.renderer.domElement;
      const r = c.getBoundingClientRect();
      return [Math.round((v.x + 1) / 2 * r.width), Math.round((1 - v.y) / 2 * r.height)];
    }})()"""
    x, y = page.evaluate(js)
    return int(x), int(y)


def _render_checks(page: Page, scene, shot: Path) -> dict[str, int]:  # type: ignore[no-untyped-def]
    time.sleep(1.0)  # a few animation frames: the drone has moved, the canvas is drawn
    page.screenshot(path=shot)
    print(f"screenshot: {shot}")
    img = _png(shot)
    # Not blank: many distinct colours, real contrast.
    distinct = len(np.unique((img * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    assert distinct > 500, f"only {distinct} distinct colours in {shot}"
    assert img.std() > 0.05
    assert page.evaluate("document.querySelector('canvas').width") > 0
    counts = {p: _color_count(img, c) for p, c in scene.building_colors.items()}
    for path, n in counts.items():
        assert n > 300, f"colour of {path} found in only {n} pixels of {shot}"
    # Each building's own roof, where the camera projects it, has that building's colour.
    # Routes, trail and drone are hidden for this: a route passing over a roof may cover its
    # centre (it does at this viewport), which says nothing about the building.
    hidden = [n for n in OVERLAYS if page.evaluate(HIDE_JS.format(node=n, vis="false"))]
    assert "routes" in hidden
    time.sleep(0.5)
    roofs = shot.with_name(shot.stem + "_roofs.png")
    page.screenshot(path=roofs)
    img_roofs = _png(roofs)
    hsv = _hsv(img_roofs)
    for path, c in scene.building_colors.items():
        x, y = _roof_pixel(page, path)
        assert 0 <= y < img.shape[0] and 0 <= x < img.shape[1], f"{path} roof off screen"
        patch = _hue_match(hsv[max(0, y - 3): y + 4, max(0, x - 3): x + 4], c)
        assert patch.mean() > 0.5, f"roof of {path} at pixel ({x}, {y}) is not its colour"
    for node in hidden:
        page.evaluate(HIDE_JS.format(node=node, vis="true"))
    # Control: hide the buildings and the colours must (nearly) vanish.
    page.evaluate(SET_VISIBLE_JS.format(node="buildings", vis="false"))
    time.sleep(0.5)
    ctrl = shot.with_name(shot.stem + "_no_buildings.png")
    page.screenshot(path=ctrl)
    img2 = _png(ctrl)
    for path, c in scene.building_colors.items():
        left = _color_count(img2, c)
        assert left < 0.2 * counts[path], f"{path}: {left} of {counts[path]} pixels remain"
    page.evaluate(SET_VISIBLE_JS.format(node="buildings", vis="true"))
    return counts


def _expected_paths(names: list[str]) -> set[str]:
    return {
        "/ground", "/buildings", "/margins", "/levels", "/grid", "/routes", "/markers/start",
        "/markers/goal", "/flight/trail", "/drone", "/drone/body",
        *(f"/buildings/{n}" for n in names), *(f"/margins/{n}" for n in names),
        "/routes/astar2d", "/routes/astar2d/tube", "/routes/rrtconnect", "/levels/0_25m",
    }


def _grid():  # type: ignore[no-untyped-def]
    from utm_toolkit.geometry.grid import OccupancyGrid

    data = np.zeros((2, 20, 20), dtype=bool)
    data[:, 15:19, 15:19] = True  # north-east corner, clear of the buildings
    return OccupancyGrid(data, 5.0, (0.0, 0.0), (25.0, 50.0))


def test_static_html_renders(tmp_path, page, world, routes, flight) -> None:  # type: ignore[no-untyped-def]
    scene = build_scene(world, grid=_grid(), routes=routes, flight=flight, margin_m=4.0)
    html = export_html(scene, tmp_path / "scene.html")
    page.goto(html.as_uri(), wait_until="load")
    _wait_for(page, "window.utm_scene_loaded > 0")
    tree = set(page.evaluate(TREE_JS))
    missing = _expected_paths(["low", "mid", "tall"]) - tree
    assert not missing, f"scene tree lacks {sorted(missing)}"
    # The drone is animated by meshcat's animator (one action on /drone).
    assert page.evaluate("viewer.animator.actions.length") == 1
    assert page.evaluate("viewer.animator.duration") == pytest.approx(40.0, abs=0.05)
    _render_checks(page, scene, tmp_path / "static.png")


def test_live_server_renders_and_stops(tmp_path, page, world, routes) -> None:  # type: ignore[no-untyped-def]
    scene = build_scene(world, routes=routes, margin_m=4.0)
    server = ViewerServer(scene)
    try:
        assert server.url.startswith("http://127.0.0.1:")
        page.goto(server.url, wait_until="load")
        _wait_for(page, f"viewer.num_messages_received >= {len(scene.commands)}")
        tree = set(page.evaluate(TREE_JS))
        assert {"/buildings/low", "/buildings/tall", "/routes/astar2d",
                "/routes/rrtconnect", "/margins/mid"} <= tree
        assert server.n_clients == 1
        _render_checks(page, scene, tmp_path / "live.png")
        page.close()  # the viewer's websocket goes with the page
    finally:
        server.stop()
    assert not server.running
    with pytest.raises(OSError), socket.create_connection(("127.0.0.1", server.port), 2):
        pass


def _start_cli(args: list[str]) -> tuple[subprocess.Popen[str], str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "utm_toolkit.cli", "view", *args],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    assert proc.stdout is not None
    line = proc.stdout.readline()
    if "http://" not in line:
        proc.kill()
        err = proc.stderr.read() if proc.stderr else ""
        raise AssertionError(f"no URL printed: {line!r} {err}")
    url = line[line.index("http://"):].split()[0]
    return proc, url


def _port_closed(url: str, timeout_s: float = 10.0) -> bool:
    port = int(url.split(":")[2].split("/")[0])
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), 1):
                pass
        except OSError:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_cli_server_dies_with_the_cli(tmp_path, page, world, flight, sig) -> None:  # type: ignore[no-untyped-def]
    """`utm view` serves until signalled; nothing outlives it, even a SIGKILL."""
    world_file = Path(__file__).resolve().parents[2] / "utm_toolkit/data/paper/worlds/city2.world"
    csv = tmp_path / "flight.csv"
    rows = flight.copy()
    rows[:, 1:4] -= (50.0, 50.0, 0.0)  # city2 spans -100..100 m
    write_flight_csv(csv, rows)
    proc, url = _start_cli(["--world", str(world_file), "--flight", str(csv), "--margin", "3"])
    try:
        page.goto(url, wait_until="load")
        _wait_for(page, "Object.keys(viewer.scene_tree.children).includes('drone')")
        tree = set(page.evaluate(TREE_JS))
        assert {"/buildings", "/margins", "/drone", "/levels"} <= tree
        n_buildings = page.evaluate("Object.keys(viewer.scene_tree.find(['buildings'])"
                                    ".children).length")
        assert n_buildings > 10
        shot = tmp_path / "cli.png"
        page.screenshot(path=shot)
        print(f"screenshot: {shot}")
        os.kill(proc.pid, sig)
        proc.wait(timeout=20)
        assert _port_closed(url), f"{url} still answers after {sig.name}"
        if sig == signal.SIGTERM:
            assert proc.returncode == 128 + signal.SIGTERM  # a signalled command says so
    finally:
        with contextlib.suppress(ProcessLookupError):
            proc.kill()
        proc.wait(timeout=10)
