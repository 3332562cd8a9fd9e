"""The streaming SDF reader against the element-tree reader: the same World for what it
reads, the element-tree reader (and its exact errors) for what it leaves to it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.errors import WorldError
from utm_toolkit.geometry.building import Building
from utm_toolkit.geometry.export import world_sdf
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.loaders.sdf import (
    PAPER_LEVELS,
    _parse_xml,
    _SdfReader,
    _StreamReader,
    load_sdf,
)
from utm_toolkit.geometry.world import World

from .test_sdf import CITY2, box_model, sdf


def _tree(text: str) -> World:
    return _SdfReader("<t>", ".").load(_parse_xml(text, "<t>"), PAPER_LEVELS)


def _stream(text: str) -> World | None:
    return _StreamReader("<t>", ".").read(text, PAPER_LEVELS)


def _same(a: World, b: World) -> None:
    assert (a.bounds, a.levels, a.meta) == (b.bounds, b.levels, b.meta)
    assert (a.georef is None) == (b.georef is None)
    if a.georef is not None:
        assert a.georef.to_json() == b.georef.to_json()  # type: ignore[union-attr]
    assert len(a.buildings) == len(b.buildings) and len(a.zones) == len(b.zones)
    for x, y in zip([*a.buildings, *a.zones], [*b.buildings, *b.zones], strict=True):
        assert (x.name, x.kind, x.also, x.height_source, x.is_box, x.box_extents, x.cylinder) \
            == (y.name, y.kind, y.also, y.height_source, y.is_box, y.box_extents, y.cylinder)
        for t, u in ((x.box_transform, y.box_transform),
                     (x.cylinder_transform, y.cylinder_transform)):
            assert (t is None) == (u is None)
            if t is not None:
                assert np.array_equal(t, u)  # the same numbers, not only close ones
        assert np.array_equal(x.bounds, y.bounds) and x.top_m == y.top_m


def test_exported_city_reads_the_same() -> None:
    w = load_world("city:3:600")
    text = world_sdf(w, None, "")
    fast = _stream(text)
    assert fast is not None and len(fast.buildings) == len(w.buildings)
    _same(_tree(text), fast)
    # and the world written is the world read (names, kinds, extents, bounds)
    assert [b.name for b in fast.buildings] == [b.name for b in w.buildings]
    np.testing.assert_array_equal(np.array([b.bounds for b in fast.buildings]),
                                  np.array([b.bounds for b in w.buildings]))


def test_paper_world_and_rotations_read_the_same() -> None:
    text = CITY2.read_text()
    fast = _stream(text)
    assert fast is not None
    _same(_tree(text), fast)
    models = (box_model("a", f"0 0 0 0 0 {math.pi / 2}", "4 2 2", link_pose="10 0 1 0 0 0")
              + box_model("r", "0 0 1 0 0 0", "2 2 10", coll_pose=f"0 0 0 {math.pi / 2} 0 0")
              + box_model("t", "5 6 7 0 0 0", "1 2 3", link_pose="1 1 1 0 0 0",
                          coll_pose="-2 0.5 0 0 0 0"))
    fast = _stream(sdf(models))
    assert fast is not None and [b.name for b in fast.buildings] == \
        ["a/link/c", "r/link/c", "t/link/c"]
    _same(_tree(sdf(models)), fast)
    # an unrotated composition is the sum of the three translations
    np.testing.assert_array_equal(fast.buildings[2].box_transform[:3, 3], [4, 7.5, 8])


def test_kinds_names_zones_and_other_geometry_read_the_same() -> None:
    ns = "xmlns:utm='urn:utm-toolkit:sdf:1'"
    two = ("<model name='hp'><utm:name>pad one</utm:name><utm:kinds>helipad tower helipad"
           "</utm:kinds><utm:height_source>tag</utm:height_source><link name='l'>"
           "<collision name='a'><pose>0 0 1 0 0 0</pose><geometry><box><size>2 2 2</size>"
           "</box></geometry></collision><collision name='b'><pose>9 0 1 0 0 0</pose>"
           "<geometry><box/></geometry></collision></link></model>")
    zone = ("<model name='z'><utm:zone>true</utm:zone><utm:kinds>aerodrome</utm:kinds>"
            "<link name='l'><visual name='v'><geometry><box><size>50 50 1</size></box>"
            "</geometry></visual></link></model>")
    cyl = ("<model name='cyl'><pose>30 0 5 0 0 0</pose><link name='l'><collision name='c'>"
           "<geometry><cylinder><radius>2</radius><length>10</length></cylinder></geometry>"
           "</collision></link></model>")
    ground = ("<model name='ground'><link name='l'><collision name='c'><geometry><plane/>"
              "</geometry></collision></link></model>")
    text = (f"<sdf version='1.7' {ns}><world name='w'>{ground}{two}{zone}{cyl}"
            + box_model("tower_1", "40 0 5 0 0 0", "3 3 10") + "</world></sdf>")
    fast = _stream(text)
    assert fast is not None
    _same(_tree(text), fast)
    assert [b.name for b in fast.buildings] == ["pad one#0", "pad one#1", "cyl/l/c",
                                                "tower_1/link/c"]
    assert fast.buildings[0].kinds == ("helipad", "tower") and \
        fast.buildings[1].box_extents == (1.0, 1.0, 1.0)
    assert fast.buildings[3].kind == "tower" and fast.buildings[2].cylinder == (2.0, 10.0)
    assert [z.kind for z in fast.zones] == ["aerodrome"]
    assert fast.meta["static"] == {"ground": False, "hp": False, "z": False, "cyl": False,
                                   "tower_1": True}


@pytest.mark.parametrize("text", [
    sdf(box_model("a", "0 0 5 0 0 0", "2 2 10"),
        state="<model name='a'><pose>30 40 5 0 0 0</pose></model>"),  # a saved state
    sdf("<model name='p'><link name='l'/>" + box_model("c", "1 0 0 0 0 0", "1 1 1")
        + "</model>"),  # nested
    sdf(box_model("s", "0 0 0 0 0 0", "1 1")),  # two sizes: the tree reader's message
    sdf(box_model("z", "0 0 0 0 0 0", "0 1 1")),
    sdf(box_model("far", "2e6 0 0 0 0 0", "1 1 1")),
    sdf(box_model("f", "0 0 0 0 0 0", "1 1 1").replace("<pose>", "<pose relative_to='x'>")),
    sdf("<include><uri>model://house</uri></include>"),
    "<sdf version='1.6'><world name='w'><model name='a'>",
    "<sdf version='9.9'><world name='w'/></sdf>",
])
def test_what_the_stream_leaves_to_the_tree_reader(text: str) -> None:
    assert _stream(text) is None


def test_refused_files_keep_the_tree_readers_result_and_errors(tmp_path: Path) -> None:
    f = tmp_path / "w.world"
    f.write_text(sdf(box_model("a", "0 0 5 0 0 0", "2 2 10"),
                     state="<model name='a'><pose>30 40 5 0 0 0</pose>"
                           "<link name='link'><pose>30 40 5 0 0 0</pose></link></model>"))
    np.testing.assert_allclose(load_sdf(str(f)).buildings[0].bounds, [[29, 39, 0], [31, 41, 10]])
    f.write_text(sdf(box_model("ok", "0 0 0 0 0 0", "1 1 1")
                     + box_model("far", "2e6 0 0 0 0 0", "1 1 1")))
    with pytest.raises(WorldError, match=r"model 'far'.*within"):
        load_sdf(str(f))


def test_posed_boxes_checks_like_box() -> None:
    T = np.tile(np.eye(4), (2, 1, 1))
    T[1, :3, 3] = (5.0, 0.0, 1.0)
    out = Building.posed_boxes(["a", "b"], np.array([[1, 2, 3], [4, 5, 6.0]]), T,
                               ["building", "tower"], [(), ("tower", "crowd")], ["", "tag"])
    ref = Building.box("b", (4, 5, 6), (5, 0, 1), kind="tower")
    assert out[1].kinds == ("tower", "crowd") and out[1].height_source == "tag"
    np.testing.assert_array_equal(out[1].bounds, ref.bounds)
    with pytest.raises(WorldError, match="box 'b': sizes"):
        Building.posed_boxes(["a", "b"], np.array([[1, 2, 3], [0, 5, 6.0]]), T)
    T[0, 0, 1] = 0.5
    with pytest.raises(WorldError, match="box 'a': pose rotation is not orthonormal"):
        Building.posed_boxes(["a", "b"], np.ones((2, 3)), T)
