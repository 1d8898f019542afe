"""Map files: dungeon-nav PNG, ROS map_server YAML + image, .npy/.npz, corrupt and truncated files."""

import numpy as np
import pytest
import yaml

from macronav import _core
from macronav.core import generate_map
from macronav.maps import (
    GridMap,
    MapFileError,
    dungeon_root,
    read_dungeon,
    read_map,
    write_dungeon,
    write_map,
)
from macronav.maps.files import DUNGEON_FLOOR, DUNGEON_GOAL, DUNGEON_START, DUNGEON_WALL


def synthetic_dungeon_image():
    img = np.zeros((96, 128, 3), dtype=np.uint8)
    img[:] = DUNGEON_WALL
    img[16:80, 16:112] = DUNGEON_FLOOR
    img[24:40, 32:48] = DUNGEON_START  # centre (40, 32)
    img[50:66, 80:96] = DUNGEON_GOAL  # centre (88, 58)
    img[49, 85] = (220, 110, 113)  # anti-aliased rim pixel next to the goal
    return img


def test_read_image_write_image_round_trip(tmp_path):
    rgb = np.random.default_rng(0).integers(0, 256, (7, 9, 3), dtype=np.uint8)
    grey = rgb[..., 0].copy()
    _core.write_image(tmp_path / "c.png", rgb)
    _core.write_image(str(tmp_path / "g.pgm"), grey)
    assert np.array_equal(_core.read_image(tmp_path / "c.png"), rgb)
    assert np.array_equal(_core.read_image(tmp_path / "g.pgm"), grey)
    with pytest.raises(TypeError, match="image"):
        _core.write_image(tmp_path / "x.png", rgb.astype(np.float32))
    with pytest.raises(ValueError, match="x.unknownext"):
        _core.write_image(tmp_path / "x.unknownext", grey)
    with pytest.raises(FileNotFoundError, match="missing.png"):
        _core.read_image(tmp_path / "missing.png")


def test_read_dungeon_synthetic(tmp_path):
    p = tmp_path / "d.png"
    _core.write_image(p, synthetic_dungeon_image())
    gm, start, goal = read_dungeon(p)
    assert gm.grid.dtype == np.int8 and gm.shape == (96, 128)
    assert gm.resolution == pytest.approx(0.2) and gm.origin == (0.0, 0.0)
    assert np.array_equal(start, [40.0, 32.0]) and np.array_equal(goal, [88.0, 58.0])
    expected = np.full((96, 128), 100, np.int8)
    expected[16:80, 16:112] = 0
    assert np.array_equal(gm.grid, expected)
    assert read_map(p) == gm


def test_dungeon_round_trip(tmp_path):
    grid = generate_map(320, 240, 4)
    free = np.argwhere(grid == 0)
    start = free[0][::-1] + 8.0
    goal = free[-1][::-1] - 8.0
    if grid[int(start[1]), int(start[0])] != 0 or grid[int(goal[1]), int(goal[0])] != 0:
        pytest.skip("corner cells not free")
    write_dungeon(tmp_path / "m.png", GridMap(grid), start, goal)
    gm, s, g = read_dungeon(tmp_path / "m.png")
    assert np.array_equal(gm.grid, grid)
    assert np.array_equal(s, start) and np.array_equal(g, goal)


@pytest.mark.parametrize(
    "edit, match",
    [
        (lambda im: im.__setitem__((5, 5), (0, 0, 255)), "palette.*row 5, col 5"),
        (lambda im: im.__setitem__((slice(24, 40), slice(32, 48)), DUNGEON_FLOOR), "no start marker"),
        (lambda im: im.__setitem__((slice(70, 78), slice(20, 28)), DUNGEON_GOAL), "goal marker pixels span"),
    ],
)
def test_wrongly_coloured_dungeon_files(tmp_path, edit, match):
    img = synthetic_dungeon_image()
    edit(img)
    p = tmp_path / "bad.png"
    _core.write_image(p, img)
    with pytest.raises(MapFileError, match="bad.png.*" + match):
        read_dungeon(p)


def test_corrupt_and_truncated_images(tmp_path):
    p = tmp_path / "ok.png"
    _core.write_image(p, synthetic_dungeon_image())
    data = p.read_bytes()
    (tmp_path / "trunc.png").write_bytes(data[: len(data) // 2])
    with pytest.raises(MapFileError, match="trunc.png.*truncated"):
        read_dungeon(tmp_path / "trunc.png")
    bad = bytearray(data)
    bad[40:60] = b"\x00" * 20  # corrupt IDAT content, IEND intact
    (tmp_path / "corrupt.png").write_bytes(bytes(bad))
    with pytest.raises(MapFileError, match="corrupt.png"):
        read_dungeon(tmp_path / "corrupt.png")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(MapFileError, match="empty.png.*empty"):
        read_dungeon(tmp_path / "empty.png")
    (tmp_path / "text.png").write_bytes(b"this is not an image at all")
    with pytest.raises(MapFileError, match="text.png"):
        read_dungeon(tmp_path / "text.png")
    _core.write_image(tmp_path / "m.pgm", np.zeros((20, 30), np.uint8))
    pgm = (tmp_path / "m.pgm").read_bytes()
    (tmp_path / "m.pgm").write_bytes(pgm[:-100])
    (tmp_path / "m.yaml").write_text("image: m.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFileError, match="m.pgm.*truncated PNM"):
        read_map(tmp_path / "m.yaml")


@pytest.mark.skipif(dungeon_root() is None, reason="dungeon-nav not present")
def test_real_dungeon_maps():
    root = dungeon_root()
    for i in (1, 17, 200):
        gm, start, goal = read_dungeon(root / "test" / f"{i}.png")
        assert gm.shape == (480, 640)
        assert set(np.unique(gm.grid).tolist()) == {0, 100}
        for p in (start, goal):
            assert p[0] % 1 == 0 and p[1] % 1 == 0  # 16 px block centres fall on pixel corners
            assert (gm.grid[int(p[1]) - 8 : int(p[1]) + 8, int(p[0]) - 8 : int(p[0]) + 8] == 0).all()
    _, start, goal = read_dungeon(root / "test" / "1.png")
    assert np.array_equal(start, [320.0, 128.0]) and np.array_equal(goal, [512.0, 344.0])


# ------------------------------------------------------------------------------------------------ map_server


def write_yaml(tmp_path, name="m", **meta):
    meta.setdefault("image", f"{name}.pgm")
    meta.setdefault("resolution", 0.05)
    meta.setdefault("origin", [-1.0, 2.0, 0.0])
    p = tmp_path / f"{name}.yaml"
    p.write_text(yaml.safe_dump(meta))
    return p


def test_map_server_flip_and_trinary_thresholds(tmp_path):
    img = np.array([[0, 254, 205], [100, 180, 250]], dtype=np.uint8)  # top row = highest y
    _core.write_image(tmp_path / "m.pgm", img)
    gm = read_map(write_yaml(tmp_path, occupied_thresh=0.65, free_thresh=0.196, negate=0))
    # occ = 1 - v/255: 0 -> 1.0 occ, 254 -> free, 205 -> 0.196 unknown, 100 -> 0.61 unknown, 180 -> 0.29 unknown
    assert gm.grid.tolist() == [[-1, -1, 0], [100, 0, -1]]
    assert gm.resolution == 0.05 and gm.origin == (-1.0, 2.0)
    # Cell (row 0, col 0) is the image's bottom-left pixel; origin is its lower-left corner.
    assert np.allclose(gm.cell_to_world([0.0, 0.0]), [-1.0, 2.0])
    assert np.allclose(gm.world_to_cell([-1.0 + 0.05 * 2.5, 2.0 + 0.05 * 1.5]), [2.5, 1.5])
    gm = read_map(write_yaml(tmp_path, occupied_thresh=0.6, free_thresh=0.25))
    assert gm.grid.tolist() == [[100, -1, 0], [100, 0, 0]]


def test_map_server_negate(tmp_path):
    img = np.array([[0, 254, 205]], dtype=np.uint8)
    _core.write_image(tmp_path / "m.pgm", img)
    gm = read_map(write_yaml(tmp_path, negate=1))
    # negate: occ = v / 255 -> 0 free, 254 occupied, 205 -> 0.80 occupied
    assert gm.grid.tolist() == [[0, 100, 100]]


def test_map_server_colour_alpha_scale_and_raw(tmp_path):
    rgba = np.zeros((1, 3, 4), dtype=np.uint8)
    rgba[0, 0] = (255, 255, 255, 255)
    rgba[0, 1] = (0, 0, 0, 255)
    rgba[0, 2] = (128, 128, 128, 255)
    _core.write_image(tmp_path / "c.png", rgba)
    gm = read_map(write_yaml(tmp_path, "c", image="c.png", mode="scale", occupied_thresh=0.65, free_thresh=0.25))
    expected_mid = int(np.rint((1 - 128 / 255 - 0.25) / 0.4 * 100))
    assert gm.grid.tolist() == [[0, 100, expected_mid]]
    rgba[0, 2, 3] = 0  # transparent -> unknown in scale mode
    _core.write_image(tmp_path / "c.png", rgba)
    assert read_map(tmp_path / "c.yaml").grid.tolist() == [[0, 100, -1]]
    raw = np.array([[0, 37, 100, 101, 255]], dtype=np.uint8)
    _core.write_image(tmp_path / "r.pgm", raw)
    assert read_map(write_yaml(tmp_path, "r", mode="raw")).grid.tolist() == [[0, 37, 100, -1, -1]]


@pytest.mark.parametrize("image_format", ["pgm", "png"])
@pytest.mark.parametrize("mode", ["trinary", "raw"])
def test_map_server_round_trips(tmp_path, image_format, mode):
    rng = np.random.default_rng(1)
    grid = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(37, 53))
    if mode == "raw":
        grid = rng.integers(-1, 101, size=(37, 53)).astype(np.int8)
    gm = GridMap(grid, 0.05, (3.5, -2.25), 0.0)
    write_map(gm, tmp_path / "a.yaml", image_format=image_format, mode=mode)
    back = read_map(tmp_path / "a.yaml")
    assert back == gm
    # file -> grid -> file reproduces the image bytes
    img1 = _core.read_image(tmp_path / f"a.{image_format}")
    write_map(back, tmp_path / "b.yaml", image_format=image_format, mode=mode)
    assert np.array_equal(_core.read_image(tmp_path / f"b.{image_format}"), img1)


def test_map_server_trinary_collapses_probabilities(tmp_path):
    grid = np.array([[0, 10, 24, 25, 64, 65, 99, -1]], dtype=np.int8)
    write_map(GridMap(grid, 0.1), tmp_path / "p.yml")
    assert read_map(tmp_path / "p.yml").grid.tolist() == [[0, 0, 0, -1, -1, 100, 100, -1]]


@pytest.mark.parametrize(
    "meta, match",
    [
        ({"resolution": -1}, "resolution"),
        ({"origin": [0, "a", 0]}, "origin"),
        ({"mode": "weird"}, "mode"),
        ({"negate": 3}, "negate"),
        ({"free_thresh": 0.9, "occupied_thresh": 0.5}, "thresh"),
        ({"image": "nothere.pgm"}, "nothere.pgm"),
    ],
)
def test_map_server_bad_yaml(tmp_path, meta, match):
    _core.write_image(tmp_path / "m.pgm", np.zeros((4, 4), np.uint8))
    p = write_yaml(tmp_path, **meta)
    with pytest.raises((MapFileError, FileNotFoundError), match=match):
        read_map(p)
    (tmp_path / "x.yaml").write_text("image: [unclosed\n")
    with pytest.raises(MapFileError, match="x.yaml"):
        read_map(tmp_path / "x.yaml")
    (tmp_path / "y.yaml").write_text("resolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFileError, match="y.yaml.*image"):
        read_map(tmp_path / "y.yaml")


# ----------------------------------------------------------------------------------------------------- numpy


def test_npy_npz_round_trip_and_corruption(tmp_path):
    grid = generate_map(200, 150, 9, style="field")
    gm = GridMap(grid, 0.1, (1.0, -2.0), 0.25)
    write_map(gm, tmp_path / "a.npz")
    assert read_map(tmp_path / "a.npz") == gm
    write_map(gm, tmp_path / "a.npy")
    back = read_map(tmp_path / "a.npy")
    assert np.array_equal(back.grid, grid) and back.resolution == 0.2
    data = (tmp_path / "a.npy").read_bytes()
    (tmp_path / "t.npy").write_bytes(data[: len(data) - 500])
    with pytest.raises(MapFileError, match="t.npy"):
        read_map(tmp_path / "t.npy")
    data = (tmp_path / "a.npz").read_bytes()
    (tmp_path / "t.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(MapFileError, match="t.npz"):
        read_map(tmp_path / "t.npz")
    np.save(tmp_path / "f.npy", np.zeros((3, 3), np.float32))
    with pytest.raises(MapFileError, match="f.npy.*int8"):
        read_map(tmp_path / "f.npy")
    header = "{'descr': '|i1', 'fortran_order': False, 'shape': (-3, 4), }".ljust(117).encode() + b"\n"
    (tmp_path / "n.npy").write_bytes(b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header + bytes(12))
    with pytest.raises(MapFileError, match="n.npy: corrupt .npy header \\(negative dimension"):
        read_map(tmp_path / "n.npy")
    with pytest.raises(ValueError, match="extension"):
        read_map(tmp_path / "a.tiff")


def test_gridmap_validation_and_transforms():
    with pytest.raises(TypeError, match="grid"):
        GridMap(np.zeros((3, 3), np.float32))
    with pytest.raises(ValueError, match="resolution"):
        GridMap(np.zeros((3, 3), np.int8), 0.0)
    with pytest.raises(ValueError, match="origin"):
        GridMap(np.zeros((3, 3), np.int8), 0.1, (np.nan, 0))
    gm = GridMap(np.zeros((3, 3), np.int8), 0.5, (1.0, 2.0), np.pi / 2)
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [2.5, 1.5]])
    world = gm.cell_to_world(pts)
    assert np.allclose(world[1], [1.0, 2.5])  # +x cell axis points along world +y after a 90 degree yaw
    assert np.allclose(gm.world_to_cell(world), pts)
