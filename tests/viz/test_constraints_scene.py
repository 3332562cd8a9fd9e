"""Constraint volumes in the meshcat scene: colours by restriction, the mesh between the
limits, the times each should be visible (for animated scenes)."""

from __future__ import annotations

import numpy as np
import pytest
import umsgpack

from utm_toolkit.geometry.constraints import parse_constraints
from utm_toolkit.geometry.world import World
from utm_toolkit.viz import build_scene, constraint_meshes
from utm_toolkit.viz.constraints import RESTRICTION_COLORS

DOC = {"format": "utm-constraints/1", "constraints": [
    {"id": "fire", "restriction": "prohibited", "published_s": 300,
     "volumes": [{"outline_circle": {"center": [50, 50], "radius": 10},
                  "altitude_lower": 10, "altitude_upper": 60,
                  "time_start": 600, "time_end": 1500}]},
    {"id": "crane", "restriction": "authorisation", "published_s": 900,
     "volumes": [{"outline_polygon": [[10, 10], [30, 10], [30, 20], [10, 20]],
                  "altitude_upper": 40, "time_start": 600, "time_end": 1500}]},
    {"id": "park", "restriction": "conditional",
     "volumes": [{"outline_polygon": [[60, 10], [90, 10], [90, 40]], "altitude_upper": 30}]},
    {"id": "info", "restriction": "none",
     "volumes": [{"outline_polygon": [[60, 60], [90, 60], [90, 90], [60, 90]]}]},
]}


def placed() -> object:
    return parse_constraints(DOC, "t").place(None)


def test_meshes_colours_limits_and_visible_intervals() -> None:
    meshes = {m.constraint_id: m for m in constraint_meshes(placed(), ceiling_m=100.0)}
    assert {k: m.rgb for k, m in meshes.items()} == {
        "fire": RESTRICTION_COLORS["prohibited"], "crane": RESTRICTION_COLORS["authorisation"],
        "park": RESTRICTION_COLORS["conditional"], "info": RESTRICTION_COLORS["none"]}
    assert RESTRICTION_COLORS["prohibited"][0] > 0.8 and RESTRICTION_COLORS["none"] == (
        0.6, 0.6, 0.6)
    fire = meshes["fire"]
    assert fire.path == "/constraints/fire/0" and 0 < fire.opacity < 1
    lo, hi = fire.vertices.min(axis=0), fire.vertices.max(axis=0)
    assert lo == pytest.approx([40, 40, 10], abs=1e-6) and hi == pytest.approx([60, 60, 60])
    # an unlimited upper limit stops at the ceiling
    assert meshes["info"].vertices[:, 2].max() == pytest.approx(100.0)
    # visible from publication while active
    assert fire.visible == ((600.0, 1500.0),)
    assert meshes["crane"].visible == ((900.0, 1500.0),)
    assert meshes["park"].visible == ((0.0, 86400.0),)


def test_scene_draws_every_volume_or_those_active_at_a_time() -> None:
    w = World([], (0, 0, 0, 100, 100, 100), (30.0,), "empty")
    cs = placed()
    scene = build_scene(world=w, constraints=cs)
    paths = [p for p in scene.paths if p.startswith("/constraints/")]
    assert sorted(paths) == ["/constraints/crane/0", "/constraints/fire/0",
                             "/constraints/info/0", "/constraints/park/0"]
    objs = {c["path"]: c for c in (umsgpack.unpackb(b) for b in scene.commands)
            if c["type"] == "set_object"}
    mat = objs["/constraints/fire/0"]["object"]["materials"][0]
    assert mat["transparent"] and mat["opacity"] == pytest.approx(0.35)
    assert mat["color"] == int("E01F1F", 16)
    later = build_scene(world=w, constraints=cs, constraints_at=2000.0)
    assert sorted(p for p in later.paths if p.startswith("/constraints/")) == [
        "/constraints/info/0", "/constraints/park/0"]
    assert any("constraint volume" in n for n in scene.notes)
    # without a world the scene spans the constraints
    alone = build_scene(constraints=cs)
    assert alone.bounds[3] >= 90 and alone.bounds[0] <= 10 and np.isfinite(alone.bounds).all()
