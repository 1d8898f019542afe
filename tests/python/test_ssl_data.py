"""Pre-training data: simulated exploration context maps, map splits, shards, augmentations."""

import json

import numpy as np
import pytest

from macronav import core
from macronav.ssl import augment
from macronav.ssl import data as D


@pytest.fixture(scope="module")
def small_map():
    return core.generate_map(160, 120, D.TRAIN_SEED_BASE + 5, "dungeon")


def test_simulated_contexts_are_partial_beliefs_around_the_robot(small_map):
    cfg = D.DataConfig(size=32, window_cells=64, sensor_range_cells=30.0, trajectories_per_map=2, snapshots_per_trajectory=3,
                       scan_spacing_cells=4.0)
    out = D.simulate_map(small_map, cfg, seed=3)
    assert out.dtype == np.int8 and out.shape[1:] == (32, 32) and 1 <= len(out) <= 6
    for ctx in out:
        v = ctx.astype(np.float32) / D.SCALE
        assert v.min() >= -1 and v.max() <= 1
        assert (ctx > 0).any() and (ctx == 0).any()  # something seen free, something still unknown
        centre = v[15:17, 15:17]
        assert (centre > 0).all()  # the robot stands in free space it has scanned
    again = D.simulate_map(small_map, cfg, seed=3)
    np.testing.assert_array_equal(out, again)  # seeded


def test_contexts_never_show_what_the_sensor_cannot_see():
    """Two rooms sealed from each other: every snapshot shows free space in one room only."""
    truth = np.full((64, 64), 100, np.int8)
    truth[4:30, 4:60] = 0
    truth[34:60, 4:60] = 0  # wall rows 30..33 seal it off
    # a 128-cell window holds the whole map wherever the robot is; 2 x 2 cells per pixel
    cfg = D.DataConfig(size=64, window_cells=128, sensor_range_cells=100.0, trajectories_per_map=3, snapshots_per_trajectory=2)
    one_room_pixels = 26 * 56 / 4
    for seed in range(4):
        out = D.simulate_map(truth, cfg, seed)
        assert len(out) >= 1
        for ctx in out:
            free_pixels = (ctx.astype(np.float32) / D.SCALE > 0).sum()
            assert 0 < free_pixels <= one_room_pixels + 2 * (26 + 56) / 2


def test_plan_jobs_keeps_training_and_validation_maps_apart(tmp_path):
    folder = tmp_path / "dungeon" / "train"
    folder.mkdir(parents=True)
    for i in range(1, 41):
        (folder / f"{i}.png").write_bytes(b"")
    cfg = D.DataConfig()
    train = D.plan_jobs([str(tmp_path / "dungeon"), "procedural"], 800, "train", cfg, seed=0)
    val = D.plan_jobs([str(tmp_path / "dungeon"), "procedural"], 200, "val", cfg, seed=0)
    seeds = lambda jobs: {int(j.ref) for j in jobs if j.kind == "procedural"}  # noqa: E731
    files = lambda jobs: {j.ref for j in jobs if j.kind == "dungeon"}  # noqa: E731
    assert min(seeds(train)) >= D.TRAIN_SEED_BASE and max(seeds(train)) < D.VAL_SEED_BASE
    assert min(seeds(val)) >= D.VAL_SEED_BASE
    assert files(train) and files(val) and not files(train) & files(val)
    assert {f.rsplit("/", 1)[-1] for f in files(val)} == {"39.png", "40.png"}  # the held-out tail (n/20)
    kinds = [j.kind for j in train]
    assert abs(kinds.count("dungeon") - kinds.count("procedural")) <= 1  # even mix


def test_test_maps_are_refused(tmp_path):
    (tmp_path / "test").mkdir()
    (tmp_path / "test" / "1.png").write_bytes(b"")
    with pytest.raises(ValueError, match="test"):
        D.dungeon_files(tmp_path, "train")
    with pytest.raises(ValueError, match="test"):
        D.dungeon_files(tmp_path / "test", "train")


def test_cli_writes_shards_and_manifest(tmp_path):
    from macronav.cli import main

    out = tmp_path / "data"
    rc = main(["ssl-data", "--maps", "procedural", "--n", "12", "--n-val", "4", "--out", str(out), "--size", "32",
               "--window-cells", "64", "--sensor-range-cells", "40", "--shard-size", "5", "--no-progress"])
    assert rc == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["splits"]["train"]["count"] == 12 and len(manifest["splits"]["train"]["shards"]) == 3
    train = D.load_split(out, "train")
    assert train.shape == (12, 32, 32) and train.dtype == np.int8
    assert D.load_split(out, "val").shape == (4, 32, 32)


def _tiny_data(out):
    from macronav.cli import main

    assert main(["ssl-data", "--maps", "procedural", "--n", "4", "--n-val", "2", "--out", str(out), "--size", "32",
                 "--window-cells", "64", "--sensor-range-cells", "40", "--shard-size", "2", "--no-progress"]) == 0
    return json.loads((out / "manifest.json").read_text())


@pytest.mark.parametrize("mutate, fragment", [
    (lambda m: "{", "not valid JSON"),
    (lambda m: [m], "not a macronav-ssl-data manifest"),
    (lambda m: {**m, "splits": []}, "not a macronav-ssl-data manifest"),
    (lambda m: {**m, "splits": {"train": {"shards": 3}}}, "has no list of shards"),
    (lambda m: {**m, "splits": {"train": {"shards": [{"file": "../../etc/passwd", "count": 1}]}}},
     "must name a file in this folder"),
    (lambda m: {**m, "splits": {"train": {"shards": [{"file": "/etc/passwd", "count": 1}]}}},
     "must name a file in this folder"),
    (lambda m: {**m, "splits": {"train": {"shards": [{"file": "x.npy", "count": -1}]}}}, "'count' must be"),
    (lambda m: {**m, "splits": {"train": {"shards": ["x.npy"]}}}, "must name a file"),
])
def test_bad_data_manifests_are_one_error_naming_the_file(tmp_path, mutate, fragment):
    out = tmp_path / "data"
    manifest = _tiny_data(out)
    changed = mutate(manifest)
    (out / "manifest.json").write_text(changed if isinstance(changed, str) else json.dumps(changed))
    with pytest.raises(ValueError, match="manifest.json") as err:
        D.load_split(out, "train")
    assert fragment in str(err.value)


def test_a_fifo_shard_is_refused_not_read(tmp_path):
    import os

    out = tmp_path / "data"
    manifest = _tiny_data(out)
    shard = out / manifest["splits"]["train"]["shards"][0]["file"]
    shard.unlink()
    os.mkfifo(shard)
    with pytest.raises(ValueError, match="not a regular file"):
        D.load_split(out, "train", mmap=True)
    (out / "manifest.json").unlink()
    (out / "manifest.json").mkdir()
    with pytest.raises(ValueError, match="is a directory"):
        D.load_split(out, "train")


def test_dihedral_gives_the_eight_symmetries_without_new_values():
    rng = np.random.default_rng(0)
    m = rng.integers(-1, 2, size=(1, 6, 6)).astype(np.float32)
    outs = [augment.dihedral(m, np.array([c]))[0] for c in range(8)]
    assert len({o.tobytes() for o in outs}) == 8
    for o in outs:
        assert sorted(o.ravel()) == sorted(m[0].ravel())  # a permutation: no fill, no painted obstacle
    np.testing.assert_array_equal(outs[1], np.rot90(m[0]))
    np.testing.assert_array_equal(outs[4], m[0].T)


def test_sensor_noise_keeps_unknown_unknown_and_values_in_range():
    rng = np.random.default_rng(1)
    maps = rng.choice([-1.0, 0.0, 1.0, 0.5], size=(200, 16, 16)).astype(np.float32)
    noisy = augment.sensor_noise(maps, augment.NoiseConfig(dropout_p=1.0, jitter_p=1.0), rng)
    assert noisy.min() >= -1 and noisy.max() <= 1
    assert (noisy[maps == 0] == 0).all()
    dropped = (maps != 0) & (noisy == 0)
    assert 0.01 < dropped.mean() / (maps != 0).mean() < 0.06
    untouched = augment.sensor_noise(maps, augment.NoiseConfig(dropout_p=0.0, jitter_p=0.0), rng)
    np.testing.assert_array_equal(untouched, maps)
