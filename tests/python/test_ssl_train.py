"""Pre-training loop: schedule, checkpoints (atomic, round trip, resume), metrics, CLI smoke run."""

import csv
import json
import math

import numpy as np
import pytest
import torch

from macronav.models import load_encoder
from macronav.ssl import data as D
from macronav.ssl.train import PretrainConfig, Pretrainer, lr_at

torch.set_num_threads(1)
TINY_ENC = {"input_size": 32, "patch_size": 4, "dim": 32, "depth": 1, "heads": 2}
TINY_TASK = {"decoder_dim": 16, "decoder_depth": 1, "decoder_heads": 2}


def room_maps(n: int, seed: int) -> np.ndarray:
    """Synthetic context maps: unknown background, a free rectangle with occupied walls (int8, 127 scale)."""
    rng = np.random.default_rng(seed)
    out = np.zeros((n, 32, 32), np.int8)
    for i in range(n):
        r0, c0 = rng.integers(2, 12, size=2)
        r1, c1 = r0 + rng.integers(8, 18), c0 + rng.integers(8, 18)
        out[i, r0:r1, c0:c1] = -127
        out[i, r0 + 1 : r1 - 1, c0 + 1 : c1 - 1] = 127
    return out


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("ssl-data")
    D.write_arrays(d, {"train": room_maps(64, 0) / 127.0, "val": room_maps(16, 1) / 127.0}, shard_size=40)
    return d


def config(tmp_path, data_dir, **kw) -> PretrainConfig:
    base = dict(data=str(data_dir), out=str(tmp_path / "run"), steps=6, batch_size=4, warmup_steps=2, val_every=0,
                ckpt_every=2, val_samples=8, val_batch=8, figures=False, encoder_overrides=TINY_ENC, task_overrides=TINY_TASK,
                threads=1)
    base.update(kw)
    return PretrainConfig(**base)


def test_lr_schedule_warms_up_then_follows_a_cosine():
    c = PretrainConfig(steps=100, warmup_steps=10, lr=1e-4, min_lr=1e-6)
    lrs = [lr_at(s, c) for s in range(100)]
    assert lrs[0] == pytest.approx(1e-5) and lrs[9] == pytest.approx(1e-4)
    assert all(a < b for a, b in zip(lrs[:10], lrs[1:10]))
    assert all(a >= b for a, b in zip(lrs[10:], lrs[11:]))
    mid = 10 + 45
    assert lrs[mid] == pytest.approx(1e-6 + 0.5 * (1e-4 - 1e-6) * (1 + math.cos(math.pi * 0.5)))
    assert lr_at(100, c) == pytest.approx(1e-6)


def test_shards_round_trip(data_dir):
    m = D.read_manifest(data_dir)
    assert m["splits"]["train"]["count"] == 64 and len(m["splits"]["train"]["shards"]) == 2
    np.testing.assert_array_equal(D.load_split(data_dir, "train"), room_maps(64, 0))
    with pytest.raises(ValueError, match="no 'test' split"):
        D.load_split(data_dir, "test")


def test_run_writes_metrics_logs_and_loadable_checkpoints(tmp_path, data_dir):
    t = Pretrainer(config(tmp_path, data_dir, val_every=3))
    metrics = t.run()
    run = tmp_path / "run"
    saved = json.loads((run / "metrics.json").read_text())
    assert set(saved) == {"fov", "spm", "mae", "trivial", "ratio", "step"} and saved["step"] == 6
    assert all(math.isfinite(saved[t]) and saved[t] > 0 for t in ("fov", "spm", "mae"))
    assert {t: saved[t] for t in ("fov", "spm", "mae")} == pytest.approx(metrics)
    # the "all unknown" reference: the mean squared target over the same masked patches
    assert set(saved["trivial"]) == {"fov", "spm", "mae"} and all(v > 0 for v in saved["trivial"].values())
    assert saved["ratio"]["fov"] == pytest.approx(saved["fov"] / saved["trivial"]["fov"])
    rows = list(csv.DictReader(open(run / "train.csv")))
    assert [int(r["step"]) for r in rows] == list(range(1, 7))
    assert {r["task"] for r in rows} <= {"fov", "spm", "mae"}
    assert [int(r["step"]) for r in csv.DictReader(open(run / "val.csv"))] == [3, 6]
    assert any((run / "tb").iterdir())
    # the encoder alone, from the full checkpoint and from encoder.pt, reproduces the trained encoder
    x = torch.rand(2, 1, 32, 32) * 2 - 1
    with torch.no_grad():
        ref = t.model.encoder.eval()(x)
        for path in (run / "last.pt", run / "encoder.pt"):
            torch.testing.assert_close(load_encoder(path).eval()(x), ref)
    assert not list(run.glob(".*.tmp"))  # atomic writes leave no temporary files


def test_checkpoint_round_trip_restores_everything(tmp_path, data_dir):
    c = config(tmp_path, data_dir)
    a = Pretrainer(c)
    for _ in range(3):
        a.train_step()
    a.save(tmp_path / "ck.pt")
    b = Pretrainer(c)
    b.load(tmp_path / "ck.pt")
    assert b.step == 3
    for (ka, va), (kb, vb) in zip(a.model.state_dict().items(), b.model.state_dict().items()):
        assert ka == kb and torch.equal(va, vb)
    sa, sb = a.optimizer.state_dict()["state"], b.optimizer.state_dict()["state"]
    assert sa.keys() == sb.keys() and all(torch.equal(sa[k]["exp_avg"], sb[k]["exp_avg"]) for k in sa)
    assert a.validate() == b.validate()


def test_resume_continues_the_same_schedule(tmp_path, data_dir):
    straight = Pretrainer(config(tmp_path / "a", data_dir))
    straight.run()
    c = config(tmp_path / "b", data_dir)
    first = Pretrainer(c)
    for _ in range(3):  # as if the process died after the checkpoint at step 3 (train.csv even has a lost step 4)
        first.train_step()
    (tmp_path / "b" / "run").mkdir(parents=True)
    first.save(tmp_path / "b" / "run" / "last.pt")
    with open(tmp_path / "b" / "run" / "train.csv", "w") as f:
        f.write("step,task,loss,loss_fov,loss_spm,loss_mae,lr,grad_norm,samples_per_s,elapsed_s\n4,spm,9,,9,,1,1,1,1\n")
    resumed = Pretrainer(c)
    resumed.run()
    assert resumed.step == 6
    for va, vb in zip(straight.model.state_dict().values(), resumed.model.state_dict().values()):
        torch.testing.assert_close(va, vb, atol=0, rtol=0)
    lr_a = [r["lr"] for r in csv.DictReader(open(tmp_path / "a" / "run" / "train.csv"))][3:]
    rows_b = list(csv.DictReader(open(tmp_path / "b" / "run" / "train.csv")))
    assert [int(r["step"]) for r in rows_b] == [4, 5, 6]  # the lost row was dropped, not duplicated
    assert [r["lr"] for r in rows_b] == lr_a


def test_resume_refuses_a_different_schedule_and_corrupt_files(tmp_path, data_dir):
    c = config(tmp_path, data_dir)
    t = Pretrainer(c)
    t.train_step()
    t.save(tmp_path / "ck.pt")
    other = Pretrainer(config(tmp_path, data_dir, steps=60))
    with pytest.raises(ValueError, match="cannot resume with different settings: steps 6 -> 60"):
        other.load(tmp_path / "ck.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes((tmp_path / "ck.pt").read_bytes()[:1000])
    with pytest.raises(ValueError, match="bad.pt"):
        Pretrainer(c).load(bad)
    wider = Pretrainer(config(tmp_path, data_dir, encoder_overrides={**TINY_ENC, "dim": 64}))
    with pytest.raises(ValueError, match="encoder_overrides"):
        wider.load(tmp_path / "ck.pt")


def test_joint_mode_sums_all_task_losses(tmp_path, data_dir):
    t = Pretrainer(config(tmp_path, data_dir, mode="joint"))
    info = t.train_step()
    assert info["task"] == "joint"
    assert info["loss"] == pytest.approx(info["loss_fov"] + info["loss_spm"] + info["loss_mae"], rel=1e-5)


def test_single_task_run_still_reports_all_three_columns(tmp_path, data_dir):
    t = Pretrainer(config(tmp_path, data_dir, tasks=("fov",), steps=2))
    assert set(t.run()) == {"fov", "spm", "mae"}
    assert {r["task"] for r in csv.DictReader(open(tmp_path / "run" / "train.csv"))} == {"fov"}


def test_batches_are_reproducible_and_keep_values_in_range(tmp_path, data_dir):
    t = Pretrainer(config(tmp_path, data_dir))
    a, b = t.batch(5), t.batch(5)
    assert a[0] == b[0] and torch.equal(a[1], b[1]) and torch.equal(a[2], b[2])
    for x in (a[1], a[2]):
        assert x.min() >= -1 and x.max() <= 1 and x.shape == (4, 1, 32, 32)
    # noise never invents a known pixel where the clean map is unknown
    assert ((a[2] == 0) <= (a[1] == 0)).all()


def test_cli_smoke_run_with_figures(tmp_path, data_dir):
    from macronav.cli import main

    out = tmp_path / "cli"
    rc = main(["pretrain", "--data", str(data_dir), "--out", str(out), "--steps", "2", "--batch-size", "4",
               "--val-samples", "8", "--threads", "1", "--tasks", "spm,mae",
               "--encoder", ",".join(f"{k}={v}" for k, v in TINY_ENC.items()),
               "--task-config", ",".join(f"{k}={v}" for k, v in TINY_TASK.items())])
    assert rc == 0
    for name in ("reconstructions.png", "attention.png", "curves.png"):
        assert (out / "figures" / name).stat().st_size > 1000
    assert json.loads((out / "summary.json").read_text())["tasks"] == ["spm", "mae"]
    before = json.loads((out / "metrics.json").read_text())
    (out / "metrics.json").unlink()
    assert main(["pretrain", "--out", str(out), "--eval-only", "--no-figures"]) == 0
    after = json.loads((out / "metrics.json").read_text())
    for key in ("fov", "spm", "mae"):
        assert after[key] == pytest.approx(before[key]) and after["trivial"][key] == pytest.approx(before["trivial"][key])
    from macronav.ssl.train import table

    row = table([out]).splitlines()[-1]
    assert row.startswith("| cli |  | x | x | 2/2 |")


def test_trivial_reference_is_the_zero_prediction_mse(tmp_path, data_dir):
    t = Pretrainer(config(tmp_path, data_dir))
    t.validate()
    maps = torch.from_numpy(t._maps(t.val_maps[: t.config.val_samples]))[:, None]
    rng = np.random.default_rng([t.config.seed, 10_000_019, 1])  # the fixed masks of the second task (spm)
    from macronav.ssl.tasks import make_masks  # noqa: PLC0415

    sq, n = 0.0, 0
    for lo in range(0, len(maps), t.config.val_batch):
        x = maps[lo: lo + t.config.val_batch]
        m = make_masks("spm", x.shape[0], t.model.encoder.grid_size, t.model.config, rng)
        patches = t.model.encoder.patchify(x)[torch.as_tensor(m.predict)]
        sq += float(patches.square().mean(dim=-1).sum())
        n += int(m.predict.sum())
    assert t.trivial["spm"] == pytest.approx(sq / n)


def test_prefetching_loop_matches_plain_steps(tmp_path, data_dir):
    a = Pretrainer(config(tmp_path / "a", data_dir, prefetch=True))
    b = Pretrainer(config(tmp_path / "b", data_dir, prefetch=False))
    a.run_steps(4)
    for _ in range(4):
        b.train_step()
    for pa, pb in zip(a.model.parameters(), b.model.parameters()):
        torch.testing.assert_close(pa, pb)
