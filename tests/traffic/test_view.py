"""The traffic scene: every accepted flight animated on one clock (checked in headless
Chromium against the trajectory rows), intents and conflicts drawn, the figure written."""

from __future__ import annotations

import time

import numpy as np
import pytest
import umsgpack

from tests.browser import WAIT_MS
from utm_toolkit.traffic.core import plan_traffic
from utm_toolkit.traffic.view import save_traffic_figure, traffic_scene
from utm_toolkit.viz.html import write_html

from .conftest import random_demand


@pytest.fixture(scope="module")
def unmanaged(world):  # type: ignore[no-untyped-def]
    return plan_traffic(world, random_demand(9, 14, 60.0), "none")


def _animation(scene):  # type: ignore[no-untyped-def]
    cmds = [umsgpack.unpackb(c) for c in scene.commands]
    anims = [c for c in cmds if c["type"] == "set_animation"]
    assert len(anims) == 1
    return anims[0]["animations"]


def test_scene_tree_and_one_clock(unmanaged) -> None:  # type: ignore[no-untyped-def]
    res = unmanaged
    ids = [f.request.flight_id for f in res.accepted]
    scene = traffic_scene(res, intents=ids[:2], speedup=10.0)
    paths = set(scene.paths)
    assert {f"/traffic/drones/{i}" for i in ids} <= paths
    assert any(p.startswith(f"/traffic/intents/{ids[0]}/") for p in paths)
    n_events = res.conflicts.los_events
    assert n_events > 0
    assert sum(p.startswith("/traffic/conflicts/") for p in paths) == n_events
    anims = _animation(scene)
    ends = {max(k["time"] for tr in a["clip"]["tracks"] for k in tr["keys"]) for a in anims}
    assert len(ends) == 1  # every clip lasts as long as the longest: one clock
    # a drone's position keys are its rows
    f = res.accepted[0]
    a = next(a for a in anims if a["path"].endswith(f"drones/{ids[0]}"))
    pos = next(tr for tr in a["clip"]["tracks"] if tr["name"] == ".position")
    keys = [(k["time"], k["value"]) for k in pos["keys"]][: len(f.t)]
    np.testing.assert_allclose([k[0] for k in keys], f.t)
    np.testing.assert_allclose([k[1] for k in keys], f.xyz, atol=1e-9)


def test_a_drone_outside_its_intent_turns_red(world) -> None:  # type: ignore[no-untyped-def]
    """A flown drone gets a red marker shown exactly over its excursions."""
    from utm_toolkit.traffic.demand import Demand, FlightRequest
    from utm_toolkit.traffic.fly import fly_traffic

    d = Demand((FlightRequest("one", (-100.0, -100.0), (100.0, 100.0), 0.0),))
    res = plan_traffic(world, d, "none", (2.0, 1.0))
    flown = fly_traffic(res, wind=(-3.5, -3.5, 0.0), gust_m_s=1.0, seed=3)
    spans = flown.excursion_spans["one"]
    assert spans
    scene = traffic_scene(res, flown)
    assert "/traffic/drones/one/outside" in scene.paths
    a = next(a for a in _animation(scene) if a["path"].endswith("drones/one/outside"))
    scale = next(tr for tr in a["clip"]["tracks"] if tr["name"] == ".scale")
    shown = [k["time"] for k in scale["keys"] if k["value"][0] == 1.0]
    a0, b0 = spans[0]
    assert min(shown) == pytest.approx(a0, abs=1e-6)
    # hidden before the first excursion
    assert all(k["value"][0] == 0.0 for k in scale["keys"] if k["time"] < a0 - 1e-3)


def test_figure(unmanaged, tmp_path) -> None:  # type: ignore[no-untyped-def]
    p = save_traffic_figure(unmanaged, tmp_path / "fig.png")
    from matplotlib.image import imread

    img = imread(p)
    assert img.shape[0] > 400 and img.shape[1] > 600
    red = (img[..., 0] > 0.7) & (img[..., 1] < 0.3) & (img[..., 2] < 0.3)
    assert red.sum() > 50  # the LoS histogram is drawn


@pytest.mark.browser
def test_animation_in_the_browser(unmanaged, tmp_path, page) -> None:  # type: ignore[no-untyped-def]
    res = unmanaged
    speed = 10.0
    html = write_html(traffic_scene(res, speedup=speed), tmp_path / "t.html")
    f = max(res.accepted, key=lambda f: f.t[-1] - f.t[0])
    fid = f.request.flight_id
    t_mid = 0.5 * (f.t[0] + f.t[-1])
    page.goto(html.as_uri(), wait_until="load")
    page.wait_for_function("window.utm_scene_loaded > 0", timeout=WAIT_MS, polling=100)
    n = page.evaluate("Object.keys(viewer.scene_tree.find(['traffic','drones'])"
                      ".children).length")
    assert n == len(res.accepted)
    durations = page.evaluate("viewer.animator.actions.map(a => a.getClip().duration)")
    assert max(durations) - min(durations) < 1e-6
    page.evaluate("viewer.animator.pause()")
    page.evaluate(f"viewer.animator.seek({t_mid / speed})")
    time.sleep(0.3)
    js = (f"(() => {{ const o = viewer.scene_tree.find(['traffic','drones',{fid!r}])"
          ".object; o.updateMatrixWorld(true); const p = o.position; return [p.x, p.y, "
          "p.z, o.scale.x]; })()")
    x, y, z, s = page.evaluate(js)
    want = [np.interp(t_mid, f.t, f.xyz[:, k]) for k in range(3)]
    assert s == pytest.approx(1.0)
    np.testing.assert_allclose([x, y, z], want, atol=0.05)
