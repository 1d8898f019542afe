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


def test_cli_adopts_the_train_shards_of_a_stopped_run_and_refuses_a_bad_one(tmp_path, capsys):
    from macronav.cli import main

    out = tmp_path / "data"
    out.mkdir()
    rng = np.random.default_rng(0)
    for k, n in enumerate((5, 3)):
        np.save(out / f"train-{k:05d}.npy", rng.integers(-127, 128, (n, 32, 32), dtype=np.int8))
    args = ["ssl-data", "--maps", "procedural", "--n", "100", "--n-val", "2", "--out", str(out), "--size", "32",
            "--window-cells", "64", "--sensor-range-cells", "40", "--no-progress", "--adopt-train"]
    np.save(out / "train-00002.npy", np.zeros((2, 16, 16), np.int8))  # another size: refused, naming it
    assert main(args) == 2
    assert "train-00002.npy: expected int8 (n, 32, 32), got int8 (2, 16, 16)" in capsys.readouterr().err
    assert not (out / "manifest.json").exists()
    (out / "train-00002.npy").unlink()
    assert main(args) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["splits"]["train"]["count"] == 8 and "stopped after 8 samples" in manifest["adopted_train"]
    assert D.load_split(out, "train").shape == (8, 32, 32) and D.load_split(out, "val").shape == (2, 32, 32)


def _tiny_data(out):
    rng = np.random.default_rng(0)
    maps = {"train": rng.choice([-1.0, 0.0, 1.0], size=(6, 8, 8)), "val": rng.choice([-1.0, 1.0], size=(2, 8, 8))}
    D.write_arrays(out, maps, shard_size=2)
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


def _npy_header(shape, descr="|i1") -> bytes:
    header = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}".ljust(117).encode() + b"\n"
    return b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header


@pytest.mark.parametrize("content, fragment", [
    (_npy_header((2, 8, 8)) + bytes(100), "header declares (2, 8, 8) (128 bytes) but the file holds 100"),
    (_npy_header((2, 10**6, 10**6)) + bytes(128), "header declares (2, 1000000, 1000000) (2000000000000 bytes)"),
    (_npy_header((2, 8, 9)) + bytes(144), "expected int8 (n=2, S, S), got int8 (2, 8, 9)"),
    (_npy_header((2, 8, 8), "|u1") + bytes(128), "got uint8 (2, 8, 8)"),
    (_npy_header((3, 8, 8)) + bytes(192), "expected int8 (n=2, S, S), got int8 (3, 8, 8)"),
    (_npy_header((2, 8, 8))[:20], "corrupt or truncated .npy header"),
    (b"garbage", "corrupt or truncated .npy header"),
    (_npy_header((-2, 8, 8)) + bytes(128), "negative dimension"),
])
def test_a_bad_shard_is_one_error_naming_it_before_any_allocation(tmp_path, content, fragment):
    out = tmp_path / "data"
    manifest = _tiny_data(out)
    shard = out / manifest["splits"]["train"]["shards"][0]["file"]
    shard.write_bytes(content)
    for mmap in (False, True):
        with pytest.raises(ValueError, match=shard.name) as err:
            D.load_split(out, "train", mmap=mmap)
        assert fragment in str(err.value)


def test_a_shard_reads_back_as_written(tmp_path):
    out = tmp_path / "data"
    manifest = _tiny_data(out)
    shard = out / manifest["splits"]["train"]["shards"][0]["file"]
    assert np.array_equal(D.load_shard(shard, 2, 8), np.load(shard)) and D.load_shard(shard, mmap=True).shape == (2, 8, 8)
    with pytest.raises(ValueError, match="expected int8 \\(n, 16, 16\\)"):
        D.load_shard(shard, size=16)


# Small procedural maps: 19 samples in ~2 s.
SMALL_CONFIG = D.DataConfig(size=32, window_cells=64, sensor_range_cells=40, map_width=320, map_height=240)


def _dying_flush(monkeypatch, after: int):
    """ShardWriter._flush raising KeyboardInterrupt (a kill) right after its ``after``-th shard is written."""
    real_flush, calls = D.ShardWriter._flush, []

    def flush(self, n):
        real_flush(self, n)
        calls.append(n)
        if len(calls) == after:
            raise KeyboardInterrupt

    monkeypatch.setattr(D.ShardWriter, "_flush", flush)
    return lambda: monkeypatch.setattr(D.ShardWriter, "_flush", real_flush)


def test_a_killed_ssl_data_run_resumes_to_the_same_shards(tmp_path, monkeypatch):
    """Killed after its 3rd shard, the rerun (with 2 workers instead of 1) continues from the progress file and writes
    exactly the samples of an uninterrupted run; the progress file is gone at the end."""
    whole = D.write_split(tmp_path / "whole", "train", ["procedural"], 19, SMALL_CONFIG, 5, 4, progress=False)
    assert whole["count"] == 19 and [s["count"] for s in whole["shards"]] == [4, 4, 4, 4, 3]
    out = tmp_path / "killed"
    restore = _dying_flush(monkeypatch, 3)
    with pytest.raises(KeyboardInterrupt):
        D.write_split(out, "train", ["procedural"], 19, SMALL_CONFIG, 5, 4, progress=False)
    restore()
    progress = json.loads((out / "train-progress.json").read_text())
    assert len(progress["shards"]) == 3 and progress["next"][0] > 0
    resumed = D.write_split(out, "train", ["procedural"], 19, SMALL_CONFIG, 5, 4, workers=2, progress=False)
    assert resumed == whole
    for shard in whole["shards"]:
        np.testing.assert_array_equal(np.load(out / shard["file"]), np.load(tmp_path / "whole" / shard["file"]))
    assert not list(out.glob("*-progress.json"))


def test_the_process_env_cache_keeps_map_sizes_apart():
    """Samples of a config never depend on what ran before in the process (the cache key lacked the map size, so
    320 x 240 maps after a 640 x 480 run were simulated on the first env's settings)."""
    job = D.plan_jobs(["procedural"], 19, "train", SMALL_CONFIG, 5)[0]
    first = D._run_job((job, SMALL_CONFIG))
    D._ENVS.clear()
    D._run_job((job, SMALL_CONFIG.__class__(**{**D.config_dict(SMALL_CONFIG), "map_width": 640, "map_height": 480})))
    np.testing.assert_array_equal(D._run_job((job, SMALL_CONFIG)), first)
    assert D._nav_env(SMALL_CONFIG).config.map_width == 320


def test_ssl_data_refuses_other_settings_and_finished_folders(tmp_path, monkeypatch, capsys):
    out = tmp_path / "data"
    restore = _dying_flush(monkeypatch, 1)
    with pytest.raises(KeyboardInterrupt):
        D.write_split(out, "train", ["procedural"], 12, SMALL_CONFIG, 5, 4, progress=False)
    restore()
    with pytest.raises(ValueError, match=r"train-progress.json: an unfinished run with other settings \(seed, "
                                         r"shard_size\)"):
        D.write_split(out, "train", ["procedural"], 12, SMALL_CONFIG, 6, 5, progress=False)
    (out / "train-00000.npy").unlink()
    with pytest.raises(ValueError, match="lists train-00000.npy, which is missing"):
        D.write_split(out, "train", ["procedural"], 12, SMALL_CONFIG, 5, 4, progress=False)
    (out / "train-progress.json").write_text("{")
    with pytest.raises(ValueError, match="not a progress file"):
        D.write_split(out, "train", ["procedural"], 12, SMALL_CONFIG, 5, 4, progress=False)
    (out / "train-progress.json").unlink()  # no progress file: the split starts again
    assert D.write_split(out, "train", ["procedural"], 12, SMALL_CONFIG, 5, 4, progress=False)["count"] == 12

    from macronav.cli import main

    finished = tmp_path / "finished"
    _tiny_data(finished)
    before = sorted(p.name for p in finished.iterdir())
    assert main(["ssl-data", "--maps", "procedural", "--n", "4", "--out", str(finished), "--no-progress"]) == 2
    assert "already holds a finished data set" in capsys.readouterr().err
    assert sorted(p.name for p in finished.iterdir()) == before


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
