"""Gazebo SDF loading: the paper's world, poses and <state>, geometry kinds, bad input."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.errors import WorldError
from utm_toolkit.geometry.loaders import load_world
from utm_toolkit.geometry.loaders.sdf import load_sdf, parse_sdf_string

CITY2 = Path(__file__).resolve().parents[2] / "utm_toolkit/data/paper/worlds/city2.world"


def sdf(models: str, state: str = "", version: str = "1.6") -> str:
    st = f"<state world_name='w'>{state}</state>" if state else ""
    return f"<sdf version='{version}'><world name='w'>{models}{st}</world></sdf>"


def box_model(name: str, pose: str, size: str, link_pose: str = "", coll_pose: str = "") -> str:
    lp = f"<pose>{link_pose}</pose>" if link_pose else ""
    cp = f"<pose>{coll_pose}</pose>" if coll_pose else ""
    return (f"<model name='{name}'><pose>{pose}</pose><static>1</static><link name='link'>{lp}"
            f"<collision name='c'>{cp}<geometry><box><size>{size}</size></box></geometry>"
            f"</collision></link></model>")


def test_city2_loads() -> None:
    w = load_sdf(str(CITY2))
    assert len(w.buildings) == 54 and all(b.is_box for b in w.buildings)
    assert w.bounds == (-100.0, -100.0, 0.0, 100.0, 100.0, pytest.approx(121.92))
    assert w.levels == (55.0, 65.0, 75.0, 85.0, 95.0, 105.0, 115.0)
    b = next(b for b in w.buildings if b.name.startswith("unit_box_0_0/"))
    np.testing.assert_allclose(b.mesh.bounds, [[-90, 77.5, 0], [-70, 92.5, 20]])
    tops = sorted({b.top_m for b in w.buildings})
    assert tops[0] == 10 and tops[-1] == 120
    assert load_world(str(CITY2)).info().buildings == 54


def test_state_pose_overrides_model_pose() -> None:
    text = sdf(box_model("a", "0 0 5 0 0 0", "2 2 10"),
               state="<model name='a'><pose>30 40 5 0 0 0</pose>"
                     "<link name='link'><pose>30 40 5 0 0 0</pose></link></model>")
    w = parse_sdf_string(text)
    np.testing.assert_allclose(w.buildings[0].mesh.bounds, [[29, 39, 0], [31, 41, 10]])
    # State model pose without a link pose: the link keeps its pose relative to the model.
    text = sdf(box_model("a", "0 0 5 0 0 0", "2 2 10", link_pose="1 0 0 0 0 0"),
               state="<model name='a'><pose>30 40 5 0 0 0</pose></model>")
    np.testing.assert_allclose(parse_sdf_string(text).buildings[0].mesh.bounds,
                               [[30, 39, 0], [32, 41, 10]])


def test_pose_composition_with_yaw_and_roll() -> None:
    # Model yawed 90 deg, link offset 10 m along the model's x (-> world +y).
    text = sdf(box_model("a", f"0 0 0 0 0 {math.pi / 2}", "4 2 2", link_pose="10 0 1 0 0 0"))
    b = parse_sdf_string(text).buildings[0]
    np.testing.assert_allclose(b.mesh.bounds, [[-1, 8, 0], [1, 12, 2]], atol=1e-9)
    # Roll 90 deg on the collision: the 2 x 2 x 10 box lies along y.
    text = sdf(box_model("r", "0 0 1 0 0 0", "2 2 10", coll_pose=f"0 0 0 {math.pi / 2} 0 0"))
    b = parse_sdf_string(text).buildings[0]
    np.testing.assert_allclose(b.mesh.bounds, [[-1, -5, 0], [1, 5, 2]], atol=1e-9)
    w = parse_sdf_string(text)
    assert w.distance([[0, 4, 1]])[0] == pytest.approx(-1.0)


def test_cylinder_sphere_and_mesh(tmp_path: Path) -> None:
    import trimesh

    trimesh.creation.box(extents=(4, 4, 4)).export(tmp_path / "cube.stl")
    models = (
        "<model name='cyl'><pose>0 0 5 0 0 0</pose><link name='l'><collision name='c'>"
        "<geometry><cylinder><radius>2</radius><length>10</length></cylinder></geometry>"
        "</collision></link></model>"
        "<model name='ball'><pose>20 0 5 0 0 0</pose><link name='l'><collision name='c'>"
        "<geometry><sphere><radius>3</radius></sphere></geometry></collision></link></model>"
        "<model name='m'><pose>40 0 2 0 0 0</pose><link name='l'><collision name='c'>"
        "<geometry><mesh><uri>cube.stl</uri><scale>2 1 1</scale></mesh></geometry>"
        "</collision></link></model>"
    )
    w = parse_sdf_string(sdf(models), base_dir=str(tmp_path))
    assert [b.cylinder is not None for b in w.buildings] == [True, False, False]
    d = w.distance([[0, 5, 5], [20, 0, 5], [20, 5, 5], [40, 0, 2], [40, 6, 2]])
    assert d[0] == pytest.approx(3.0)
    assert d[1] < -2.9  # deep inside the sphere: negative
    assert 1.9 < d[2] <= 2.0  # the mesh sphere contains the true one
    assert d[3] == pytest.approx(-2.0, abs=1e-6)
    assert d[4] == pytest.approx(4.0, abs=1e-6)
    np.testing.assert_allclose(w.buildings[2].mesh.bounds, [[36, -2, 0], [44, 2, 4]])


@pytest.mark.parametrize("text, match", [
    ("<sdf version='1.6'><world name='w'><model name='a'>", "malformed XML"),
    ("<sdf version='9.9'><world name='w'/></sdf>", "unknown SDF version '9.9'"),
    (sdf("<model name='empty'><link name='l'/></model>"), "model 'empty'.*no geometry"),
    (sdf(box_model("z", "0 0 0 0 0 0", "0 1 1")), "model 'z'.*> 0"),
    (sdf(box_model("n", "0 0 0 0 0 0", "-1 1 1")), "model 'n'.*> 0"),
    (sdf(box_model("nan", "0 nan 0 0 0 0", "1 1 1")), "model 'nan'.*NaN"),
    (sdf(box_model("s", "0 0 0 0 0 0", "1 1")), "model 's'.*3"),
    (sdf("<model name='h'><link name='l'><collision name='c'><geometry><heightmap/>"
         "</geometry></collision></link></model>"), "model 'h'.*unsupported geometry <heightmap>"),
    (sdf("<model name='m'><link name='l'><collision name='c'><geometry><mesh>"
         "<uri>nothere.dae</uri></mesh></geometry></collision></link></model>"),
     "model 'm'.*'nothere.dae' does not exist"),
    (sdf("<include><uri>model://house</uri></include>"), "include"),
    (sdf(box_model("f", "0 0 0 0 0 0", "1 1 1").replace("<pose>", "<pose relative_to='x'>")),
     "model 'f'.*named frames"),
])
def test_bad_input(tmp_path: Path, text: str, match: str) -> None:
    f = tmp_path / "bad.world"
    f.write_text(text)
    with pytest.raises(WorldError, match=match) as e:
        load_sdf(str(f))
    assert str(f) in str(e.value)


def test_mesh_that_does_not_load(tmp_path: Path) -> None:
    (tmp_path / "junk.stl").write_bytes(b"this is not a mesh at all")
    f = tmp_path / "w.world"
    f.write_text(sdf("<model name='m'><link name='l'><collision name='c'><geometry><mesh>"
                     "<uri>junk.stl</uri></mesh></geometry></collision></link></model>"))
    with pytest.raises(WorldError, match=r"model 'm'.*junk.stl"):
        load_sdf(str(f))


def test_missing_file() -> None:
    with pytest.raises(WorldError, match="does not exist"):
        load_sdf("/nonexistent/x.world")
