"""Sensing bindings: insert_scan / logodds_to_grid, OccupancyMap3D, simulate_lidar_3d."""

import numpy as np
import pytest

from macronav import core
from macronav.core import OccupancyMap3D, generate_map, insert_scan, logodds_to_grid, simulate_lidar_3d
from macronav.maps import GridMap


def test_insert_scan_in_place_clamped_and_converted():
    lo = np.zeros((6, 10), np.float32)
    ends = np.array([[8.5, 2.5], [np.nan, np.nan]])
    n = insert_scan(lo, (0.5, 2.5), ends, max_range=50.0, l_hit=1.0, l_miss=-0.25, l_min=-1.0, l_max=2.0)
    assert n == 9
    expected = np.zeros_like(lo)
    expected[2, :8] = -0.25
    expected[2, 8] = 1.0
    assert np.array_equal(lo, expected)
    for _ in range(10):
        insert_scan(lo, (0.5, 2.5), ends[:1], 50.0, l_hit=1.0, l_miss=-0.25, l_min=-1.0, l_max=2.0)
    assert lo[2, 8] == 2.0 and lo[2, 0] == -1.0 and lo.min() == -1.0 and lo.max() == 2.0
    g = logodds_to_grid(lo)
    assert g.dtype == np.int8 and g[0, 0] == -1
    assert g[2, 8] == round(100 / (1 + np.exp(-2.0)))
    assert g[2, 0] == round(100 / (1 + np.exp(1.0)))


def test_insert_scan_from_noisy_cast_rays():
    truth = generate_map(200, 160, 3)
    free = np.argwhere(truth == 0)
    origin = free[len(free) // 2][::-1] + 0.5
    ranges, hit = core.cast_rays(truth, origin, 60.0, n_beams=360, range_noise=0.3, dropout=0.2, seed=5)
    assert np.isnan(ranges).sum() > 0  # dropouts
    angles = 2 * np.pi * np.arange(360) / 360
    ends = origin + ranges[:, None] * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    lo = np.zeros(truth.shape, np.float32)
    insert_scan(lo, origin, ends, 60.0, hits=hit)
    grid = logodds_to_grid(lo)
    occ = grid >= 65
    assert occ.sum() > 0 and (grid == 0).sum() + (grid < 25).sum() > 0
    # Noisy hits land near real walls: every occupied cell within 2 cells of a truth wall.
    from scipy import ndimage

    dist = ndimage.distance_transform_edt(truth != 100)
    assert dist[occ].max() <= 2.5


def test_insert_scan_argument_errors():
    lo = np.zeros((4, 4), np.float32)
    with pytest.raises(TypeError, match="logodds"):
        insert_scan(lo.astype(np.float64), (1, 1), np.zeros((1, 2)), 5.0)
    with pytest.raises(ValueError, match="origin"):
        insert_scan(lo, (9, 1), np.zeros((1, 2)), 5.0)
    with pytest.raises(ValueError, match="endpoints"):
        insert_scan(lo, (1, 1), np.zeros((1, 3)), 5.0)
    with pytest.raises(ValueError, match="max_range"):
        insert_scan(lo, (1, 1), np.zeros((1, 2)), -5.0)
    with pytest.raises(ValueError, match="l_min"):
        insert_scan(lo, (1, 1), np.zeros((1, 2)), 5.0, l_min=1.0)
    ro = lo.copy()
    ro.flags.writeable = False
    with pytest.raises(ValueError, match="writeable"):
        insert_scan(ro, (1, 1), np.zeros((1, 2)), 5.0)


def test_insert_scan_clips_huge_endpoints_instead_of_dropping_them():
    for far in (1e9, 1e300, -1.7e308):
        lo = np.zeros((1, 20), np.float32)
        assert insert_scan(lo, (10.5, 0.5), np.array([[far, 0.5]]), 1e308) == (10 if far > 0 else 11)
        assert (lo[0, 10:] < 0).all() if far > 0 else (lo[0, :11] < 0).all()


def test_octomap_load_refuses_devices_fifos_and_directories(tmp_path):
    import os

    os.mkfifo(tmp_path / "fifo.bt")
    for path in ("/dev/zero", tmp_path / "fifo.bt", tmp_path):
        with pytest.raises(ValueError, match="not a regular file"):
            OccupancyMap3D.load(path)


def room_grid():
    g = np.zeros((60, 80), np.int8)
    g[:4] = g[-4:] = g[:, :4] = g[:, -4:] = 100
    g[20:40, 50:54] = 100  # a pillar
    return g


def test_lidar_octomap_projection_matches_the_extruded_map(tmp_path):
    truth = room_grid()
    spec = GridMap(truth, 0.1, (0.0, 0.0))
    sensor = (3.0, 3.0, 0.8)
    pts = simulate_lidar_3d(truth, 0.1, (0.0, 0.0), sensor, n_azimuth=720, max_range=15.0, wall_height=2.0)
    assert pts.shape[1] == 3 and pts.shape[0] > 1000
    assert pts[:, 2].min() >= -1e-9 and pts[:, 2].max() <= 2.0 + 1e-9
    m = OccupancyMap3D(0.1)
    m.insert_point_cloud(pts, sensor, max_range=15.0)
    proj = m.project(0.3, 1.5, spec)
    assert proj.dtype == np.int8 and proj.shape == truth.shape
    occ = proj == 100
    # Occupied cells are wall cells of the truth (within one cell, voxel quantisation).
    from scipy import ndimage

    near_wall = ndimage.binary_dilation(truth == 100, iterations=1)
    assert occ.sum() > 50 and near_wall[occ].all()
    free = proj == 0
    assert free.sum() > 500 and (truth[free] == 0).mean() > 0.97
    # Behind the pillar (seen from the sensor) stays unknown.
    assert (proj[28:32, 60:70] == -1).mean() > 0.8
    m.save(tmp_path / "m.bt")
    back = OccupancyMap3D.load(tmp_path / "m.bt")
    assert np.array_equal(back.project(0.3, 1.5, spec), proj)
    data = (tmp_path / "m.bt").read_bytes()
    (tmp_path / "t.bt").write_bytes(data[: len(data) - 50])
    with pytest.raises(ValueError, match="t.bt"):
        OccupancyMap3D.load(tmp_path / "t.bt")
    with pytest.raises(FileNotFoundError):
        OccupancyMap3D.load(tmp_path / "none.bt")


def test_octomap_argument_errors():
    with pytest.raises(ValueError, match="resolution"):
        OccupancyMap3D(0.0)
    m = OccupancyMap3D(0.1)
    with pytest.raises(ValueError, match="points"):
        m.insert_point_cloud(np.zeros((3, 2)), (0, 0, 0))
    with pytest.raises(TypeError, match="origin"):
        m.insert_point_cloud(np.zeros((3, 3)), (0, 0))
    with pytest.raises(TypeError, match="spec"):
        m.project(0, 1, object())
    with pytest.raises(ValueError, match="z_min"):
        m.project(2.0, 1.0, GridMap(np.zeros((4, 4), np.int8), 0.1))
    with pytest.raises(ValueError, match="sensor"):
        simulate_lidar_3d(room_grid(), 0.1, (0, 0), (0.1, 0.1, 1.0))
    assert m.project(0, 1, GridMap(np.zeros((4, 4), np.int8), 0.1)).tolist() == [[-1] * 4] * 4


def test_maps_lidar_demo_cli(tmp_path, capsys):
    import argparse

    from macronav import _core
    from macronav.maps import write_map
    from macronav.maps import cli

    write_map(GridMap(generate_map(320, 240, 2)), tmp_path / "m.npz")
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    args = parser.parse_args(["lidar", str(tmp_path / "m.npz"), "--out", str(tmp_path / "l.png"), "--bt",
                              str(tmp_path / "l.bt"), "--scans", "2", "--range", "10"])
    assert cli.run(args) == 0
    out = capsys.readouterr().out
    assert "2 scans" in out and "agree with the truth" in out
    agree = float(out.split("known, ")[1].split("%")[0])
    assert agree > 90.0
    assert _core.read_image(tmp_path / "l.png").shape == (240, 2 * 320 + 8, 3)
    assert OccupancyMap3D.load(tmp_path / "l.bt").num_leaves > 0
