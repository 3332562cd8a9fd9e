"""map_server maps, stacks and .npy grids: reading, writing, thresholds, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from utm_toolkit.errors import MapFormatError
from utm_toolkit.geometry.grid import OccupancyGrid
from utm_toolkit.geometry.loaders.occupancy import (
    load_grid,
    load_map,
    load_map_stack,
    load_npy_grid,
    parse_levels,
    read_pgm,
    save_map_stack,
    write_pgm,
)
from utm_toolkit.paper import paper_maps_dir

YAML = ("image: {img}\nresolution: 0.5\norigin: [-3.0, 2.0, 0.0]\nnegate: {neg}\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")


def write_map(d: Path, name: str, pixels: np.ndarray, maxval: int = 255, neg: int = 0,
              ascii_: bool = False) -> Path:
    img = d / f"{name}.pgm"
    if ascii_:
        h, w = pixels.shape
        body = "\n".join(" ".join(str(int(v)) for v in row) for row in pixels)
        img.write_text(f"P2\n# comment\n{w} {h}\n{maxval}\n{body}\n")
    else:
        write_pgm(img, pixels, maxval)
    y = d / f"{name}.yaml"
    y.write_text(YAML.format(img=img.name, neg=neg))
    return y


def test_paper_maps_load_as_a_7_level_stack() -> None:
    g = load_map_stack(paper_maps_dir())
    assert g.shape == (7, 200, 200)
    assert g.levels == (55.0, 65.0, 75.0, 85.0, 95.0, 105.0, 115.0)
    assert g.origin == (-100.0, -100.0) and g.resolution == 1.0
    # buildings shrink with altitude: every level's occupancy is inside the one below
    for L in range(6):
        assert not (g.data[L + 1] & ~g.data[L]).any()
    # PGM row 0 is north: the first image row is the grid's last iy
    pixels, _ = read_pgm(paper_maps_dir() / "map55.pgm")
    # 0 = occupied, 205 = unknown (counted as occupied: no route may use it), 254 = free
    assert np.array_equal(g.data[0], (pixels != 254)[::-1])


@pytest.mark.parametrize("maxval,ascii_", [(255, False), (65535, False), (255, True),
                                           (1000, True)])
def test_thresholds_and_formats(tmp_path: Path, maxval: int, ascii_: bool) -> None:
    # p = (maxval - v) / maxval: occupied above 0.65, free below 0.196, unknown -> occupied
    frac = np.array([[0.0, 0.1, 0.19], [0.5, 0.7, 1.0]])
    v = np.round((1 - frac) * maxval).astype(np.uint16)
    y = write_map(tmp_path, "m60", v, maxval, ascii_=ascii_)
    occ, info = load_map(y)
    assert info.resolution == 0.5 and info.origin[:2] == (-3.0, 2.0)
    expected = np.array([[False, False, False], [True, True, True]])
    assert np.array_equal(occ, expected[::-1])


def test_negate_flips_the_meaning_of_pixels(tmp_path: Path) -> None:
    v = np.array([[0, 255]], dtype=np.uint16)
    y = write_map(tmp_path, "m1", v, neg=1)
    occ, _ = load_map(y)
    assert occ.tolist() == [[False, True]]


def test_stack_round_trip(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    g = OccupancyGrid(rng.random((3, 17, 23)) < 0.3, 2.5, (10.0, -4.0), (40.0, 50.0, 62.5))
    save_map_stack(g, tmp_path)
    g2 = load_map_stack(tmp_path)
    assert np.array_equal(g.data, g2.data)
    assert g2.levels == g.levels and g2.origin == g.origin and g2.resolution == 2.5


def test_levels_yaml_overrides_names(tmp_path: Path) -> None:
    write_map(tmp_path, "a1", np.zeros((2, 2), np.uint16) + 254)
    write_map(tmp_path, "a2", np.zeros((2, 2), np.uint16))
    (tmp_path / "levels.yaml").write_text("levels: [30, 45]\n")
    g = load_map_stack(tmp_path)
    assert g.levels == (30.0, 45.0)
    assert not g.data[0].any() and g.data[1].all()


def test_npy_with_sidecar_and_arguments(tmp_path: Path) -> None:
    arr = np.zeros((2, 4, 5), bool)
    arr[1, 2, 3] = True
    np.save(tmp_path / "g.npy", arr)
    g = load_npy_grid(tmp_path / "g.npy", 1.0, (0, 0), "55:65:10")
    assert g.levels == (55.0, 65.0) and g.data[1, 2, 3]
    (tmp_path / "g.yaml").write_text("resolution: 2\norigin: [1, 2]\nlevels: [10, 20]\n")
    g = load_grid(tmp_path / "g.npy")
    assert g.resolution == 2.0 and g.origin == (1.0, 2.0) and g.levels == (10.0, 20.0)


def test_parse_levels() -> None:
    assert parse_levels("55:115:10") == (55, 65, 75, 85, 95, 105, 115)
    assert parse_levels("55,65,75") == (55, 65, 75)
    with pytest.raises(MapFormatError, match="START:STOP:STEP"):
        parse_levels("55:x")


# ------------------------------------------------------------------ bad input
def test_missing_map_file(tmp_path: Path) -> None:
    with pytest.raises(MapFormatError, match=r"map file .*nope.yaml: does not exist"):
        load_map(tmp_path / "nope.yaml")


def test_yaml_missing_field_and_wrong_type(tmp_path: Path) -> None:
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 1\norigin: [0, 0, 0]\n"
                                     "occupied_thresh: 0.65\n")
    with pytest.raises(MapFormatError, match="missing field 'free_thresh'"):
        load_map(tmp_path / "m.yaml")
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: fine\norigin: [0, 0, 0]\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.2\n")
    with pytest.raises(MapFormatError, match="'resolution' must be a number, got 'fine'"):
        load_map(tmp_path / "m.yaml")


def test_bad_pgm_magic_truncation_and_maxval(tmp_path: Path) -> None:
    y = write_map(tmp_path, "m5", np.zeros((4, 4), np.uint16))
    img = tmp_path / "m5.pgm"
    img.write_bytes(b"P6\n4 4\n255\n" + bytes(48))
    with pytest.raises(MapFormatError, match="bad PGM magic number"):
        load_map(y)
    img.write_bytes(b"P5\n4 4\n255\n" + bytes(10))
    with pytest.raises(MapFormatError, match="truncated: 10 of 16 bytes"):
        load_map(y)
    img.write_bytes(b"P5\n4 4\n70000\n" + bytes(32))
    with pytest.raises(MapFormatError, match="maxval 70000 must be in 1..65535"):
        load_map(y)


def test_maps_of_different_sizes(tmp_path: Path) -> None:
    write_map(tmp_path, "m10", np.zeros((4, 4), np.uint16))
    write_map(tmp_path, "m20", np.zeros((4, 5), np.uint16))
    with pytest.raises(MapFormatError, match="m20.yaml: map size 5x4 differs"):
        load_map_stack(tmp_path)


def test_npy_without_metadata(tmp_path: Path) -> None:
    np.save(tmp_path / "x.npy", np.zeros((1, 3, 3), bool))
    with pytest.raises(MapFormatError, match="resolution missing; give --resolution"):
        load_grid(tmp_path / "x.npy")
