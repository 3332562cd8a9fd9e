"""The world-loader registry: built-ins, the template loader, entry-point plugins, errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

import utm_toolkit
from utm_toolkit.cli import main
from utm_toolkit.errors import InputError, MapFormatError, WorldError
from utm_toolkit.geometry.loaders import (
    LoaderRegistry,
    LoadOptions,
    Source,
    load_source,
    load_world,
    registry,
)
from utm_toolkit.geometry.loaders._template import BoxesCsvLoader
from utm_toolkit.geometry.loaders.occupancy import load_map_stack
from utm_toolkit.geometry.raster import rasterize
from utm_toolkit.geometry.world import PAPER_LEVELS
from utm_toolkit.paper import paper_maps_dir, paper_world_path

BOXES = """# two halls and a helipad
name,kind,xmin,ymin,xmax,ymax,height_m
hall,building,-10,-5,10,5,30
annex,building,20,-5,30,5,60   # the tall one
pad,helipad,-30,20,-20,30,2
"""


def test_builtins_in_matching_order_without_problems() -> None:
    reg = LoaderRegistry()
    assert [lo.name for lo in reg.loaders()][:3] == ["city", "sdf", "occupancy"]
    assert all(e.distribution == "utm-toolkit" and e.builtin
               for e in list(reg.entries().values())[:3])
    assert reg.problems() == ()


def test_each_builtin_kind_loads_through_the_registry() -> None:
    maps = load_source(paper_maps_dir())
    assert maps.loader == "occupancy"
    ref = load_map_stack(paper_maps_dir())
    assert np.array_equal(maps.grid.data, ref.data) and maps.grid.levels == ref.levels
    # the world of a grid source gives the grid back when rasterised at its levels
    assert maps.world is not None
    back = rasterize(maps.world, ref.levels, ref.resolution, rule="center")
    assert np.array_equal(back.data, ref.data)

    sdf = load_source(str(paper_world_path()))
    assert (sdf.loader, sdf.grid, len(sdf.world.buildings)) == ("sdf", None, 54)
    city = load_source("city:7:300")
    assert city.loader == "city" and city.world.bounds[3] == pytest.approx(150.0)
    # the package's public load_world is the registry's
    assert len(utm_toolkit.load_world(str(paper_world_path())).buildings) == 54


def test_a_pgm_loads_through_its_yaml(tmp_path: Path) -> None:
    src = paper_maps_dir()
    by_pgm = load_source(src / "map75.pgm").grid
    by_yaml = load_source(src / "map75.yaml").grid
    assert by_pgm.levels == (75.0,) and np.array_equal(by_pgm.data, by_yaml.data)
    lonely = tmp_path / "map60.pgm"
    shutil.copy(src / "map75.pgm", lonely)
    with pytest.raises(MapFormatError, match="needs its map_server YAML"):
        load_source(lonely)


def test_npy_options_reach_the_loader(tmp_path: Path) -> None:
    data = np.zeros((2, 4, 6), bool)
    data[:, 1, 2] = True
    np.save(tmp_path / "g.npy", data)
    s = load_source(tmp_path / "g.npy", resolution_m=2.5, origin=(10.0, -5.0), levels="60,70")
    assert (s.grid.resolution, s.grid.origin, s.grid.levels) == (2.5, (10.0, -5.0), (60.0, 70.0))
    # the occupied cell (iy 1, ix 2) becomes a 2.5 m square column in the world
    d = s.world.distance([[10 + 2.5 * 2.5, -5 + 1.5 * 2.5, 5.0], [21.25, -1.25, 5.0]])
    assert d == pytest.approx([-1.25, 21.25 - (10 + 3 * 2.5)])
    with pytest.raises(MapFormatError, match="resolution missing"):
        load_source(tmp_path / "g.npy")
    with pytest.raises(InputError, match="option 'resolution' unknown; expected one of: "
                                         "resolution_m, origin, levels"):
        load_source(tmp_path / "g.npy", resolution=2.5)


@pytest.mark.parametrize("src,why", [
    ("/nonexistent/maps", "no such file or directory"),
    ("pyproject.toml", "not understood"),
])
def test_unknown_source_is_one_line_listing_the_kinds(src: str, why: str) -> None:
    with pytest.raises(WorldError) as exc:
        load_world(src)
    msg = str(exc.value)
    assert "\n" not in msg and why in msg and repr(src) in msg
    for lo in registry.loaders():
        assert lo.summary in msg


def test_template_loader_registered_in_process(tmp_path: Path) -> None:
    f = tmp_path / "site.boxes.csv"
    f.write_text(BOXES)
    reg = LoaderRegistry()
    with pytest.raises(WorldError, match="not understood"):
        reg.load_world(f)
    reg.register(BoxesCsvLoader())
    w = reg.load_world(f)
    assert [b.name for b in w.buildings] == ["hall", "annex", "pad"]
    assert [b.kind for b in w.buildings] == ["building", "building", "helipad"]
    assert w.levels == PAPER_LEVELS
    # 10 m border around the buildings' extent, up to the 400 ft ceiling
    assert w.bounds == pytest.approx((-40.0, -15.0, 0.0, 40.0, 40.0, 400 * 0.3048))
    # distances against the boxes' geometry: above the hall's roof, beside the annex
    d = w.distance([[0.0, 0.0, 50.0], [35.0, 0.0, 40.0], [0.0, 0.0, 10.0]])
    assert d == pytest.approx([20.0, 5.0, -5.0])
    # `levels` applies; resolution and origin do not and are ignored
    w2 = reg.load_world(f, levels="40:80:20", resolution_m=3.0)
    assert w2.levels == (40.0, 60.0, 80.0)
    assert reg.load_source(f).loader == "boxes-csv" and reg.load_source(f).grid is None


@pytest.mark.parametrize("text,message", [
    ("name,kind\nhall,building\n", "first line must be the header"),
    (BOXES.replace("20,-5,30,5,60", "20,-5,30,5"), "line 4: expected 7 values"),
    (BOXES.replace("-30,20", "-30,x"), "line 5: xmin..height_m must be numbers"),
    (BOXES.replace("20,-5,30,5,60", "30,-5,20,5,60"), "line 4: expected xmin < xmax"),
    (BOXES.replace(",60 ", ",-60 "), "line 4: height_m must be > 0 m, got -60"),
])
def test_template_loader_errors_name_the_line(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "bad.boxes.csv"
    f.write_text(text)
    reg = LoaderRegistry()
    reg.register(BoxesCsvLoader())
    with pytest.raises(WorldError, match=message):
        reg.load_world(f)


def test_global_registration_reaches_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture
                                             ) -> None:
    f = tmp_path / "site.boxes.csv"
    f.write_text(BOXES)
    registry.register(BoxesCsvLoader())
    try:
        assert main(["world", "info", str(f), "--json"]) == 0
        assert '"buildings": 3' in capsys.readouterr().out
        assert len(utm_toolkit.load_world(f).buildings) == 3
    finally:
        registry.unregister("boxes-csv")
    assert "boxes-csv" not in [lo.name for lo in registry.loaders()]
    assert main(["world", "info", str(f)]) == 2
    assert "not understood" in capsys.readouterr().err


class _Tiny:
    """A loader of ``tiny:`` specs: one 10 m cube at the origin."""

    name = "tiny"
    summary = "tiny:"

    def matches(self, src: str) -> bool:
        return src == "tiny:"

    def load(self, src: str, options: LoadOptions) -> Source:
        from utm_toolkit.geometry.world import World

        return Source(World.from_boxes([(-5, -5, 0, 5, 5, 10)]), None, src)


class _Broken(_Tiny):
    name = "broken"
    summary = "never"

    def matches(self, src: str) -> bool:
        raise RuntimeError("bug in a plugin")


def test_names_are_unique_unless_replaced_in_place() -> None:
    reg = LoaderRegistry()
    reg.register(_Tiny())
    with pytest.raises(InputError, match="'tiny' is already registered"):
        reg.register(_Tiny())

    class Bigger(_Tiny):
        def load(self, src: str, options: LoadOptions) -> Source:
            from utm_toolkit.geometry.world import World

            return Source(World.from_boxes([(-50, -50, 0, 50, 50, 10)]), None, src)

    reg.register(Bigger(), replace=True)
    assert [lo.name for lo in reg.loaders()].count("tiny") == 1
    assert reg.load_world("tiny:").buildings[0].mesh.extents[0] == pytest.approx(100.0)
    with pytest.raises(InputError, match="as a world loader: needs a non-empty str `name`"):
        reg.register(object())
    with pytest.raises(InputError, match="unknown world loader 'nope'"):
        reg.unregister("nope")


def test_a_loader_whose_matches_raises_is_skipped_and_reported() -> None:
    reg = LoaderRegistry()
    reg.register(_Broken())
    reg.register(_Tiny())
    assert len(reg.load_world("tiny:").buildings) == 1  # the broken one is passed over
    (problem,) = reg.problems()
    assert problem.entry_point == "broken" and "RuntimeError: bug in a plugin" in problem.reason
    with pytest.raises(WorldError, match=r"1 loader\(s\) skipped: broken"):
        reg.load_world("city")


def _fake_distribution(site: Path, entry_points: str) -> None:
    """An installed distribution as importlib.metadata finds it: a dist-info on sys.path."""
    info = site / "fake_world_loaders-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: fake-world-loaders\n"
                                   "Version: 1.0\n")
    (info / "entry_points.txt").write_text(f"[utm_toolkit.world_loaders]\n{entry_points}")


def test_entry_point_loaders_load_lazily_and_broken_ones_are_reported(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "fake_loader_mod.py").write_text(
        "from utm_toolkit.geometry.loaders._template import BoxesCsvLoader\n"
        "INSTANCE = BoxesCsvLoader()\nNOT_A_LOADER = 42\n"
        "class Sdf(BoxesCsvLoader):\n    name = 'sdf'\n")
    _fake_distribution(tmp_path, "boxes = fake_loader_mod:INSTANCE\n"
                                 "gone = fake_module_that_does_not_exist:Loader\n"
                                 "number = fake_loader_mod:NOT_A_LOADER\n"
                                 "shadow = fake_loader_mod:Sdf\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    f = tmp_path / "site.boxes.csv"
    f.write_text(BOXES)
    reg = LoaderRegistry()
    w = reg.load_world(f)  # first use loads the entry points
    assert len(w.buildings) == 3
    by_name = {e.loader.name: e.distribution for e in reg.entries().values()}
    assert by_name["boxes-csv"] == "fake-world-loaders"
    assert by_name["sdf"] == "utm-toolkit"  # a plugin cannot shadow a built-in name
    reasons = {p.entry_point.split(" =")[0]: p.reason for p in reg.problems()}
    assert set(reasons) == {"gone", "number", "shadow"}
    assert reasons["gone"].startswith("import failed: ModuleNotFoundError")
    assert reasons["number"].startswith("not a world loader")
    assert "already registered" in reasons["shadow"]
    # the built-ins are unaffected by the broken entries
    assert len(reg.load_world(str(paper_world_path())).buildings) == 54
    assert {p.cause for p in reg.problems()} == {"import", "invalid", "duplicate"}
    # a registry without the group has neither plugins nor built-ins
    assert LoaderRegistry(group=None).loaders() == ()


def test_source_needs_a_world_or_a_grid() -> None:
    with pytest.raises(WorldError, match="neither a world nor a grid"):
        Source(None, None, "x")
