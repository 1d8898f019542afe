"""The benchmark suites check every peer against our output; those checks must pass on real maps."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import macronav.core as core
from macronav.bench import core_fields


@pytest.fixture(scope="module")
def small_maps():
    return [core.generate_map(200, 160, seed) for seed in (1, 2)]


def test_field_peers_agree_with_the_core(small_maps):
    rows = core_fields.run(small_maps, repeats=1)
    names = [r.op for r in rows]
    assert any(n.startswith("coarsen_obstacles") for n in names)
    assert any("keep_obstacles" in n for n in names)
    for row in rows:
        assert "DISAGREES" not in row.note, row
        if row.op.startswith("render_context"):
            assert float(row.note.split()[-1]) < 1e-5, row
        if row.peer_ms is not None:
            assert row.ours_ms > 0 and row.peer_ms > 0


DEVICE_SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "device_update_rate.py"


def test_device_update_rate_runs_from_the_source_tree_without_the_core(tmp_path):
    # The GPU machines cannot build the core; the script must still import the learner there (--stub-core).
    env = {**os.environ, "PYTHONPATH": str(DEVICE_SCRIPT.parents[2] / "python")}
    out = tmp_path / "rate.json"
    proc = subprocess.run([sys.executable, str(DEVICE_SCRIPT), "--stub-core", "--device", "cpu", "--presets", "small",
                           "--arms", "none", "--updates", "1", "--warmup", "0", "--threads", "1", "--json", str(out)],
                          capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (row,) = json.loads(out.read_text())["rows"]
    assert row["preset"] == "small" and row["arm"] == "none" and row["batch"] == 8 and row["window"] == 16
    assert row["updates_per_s"] > 0 and row["env_steps_per_s_at_schedule"] == pytest.approx(
        row["updates_per_s"] / row["updates_per_env_step"])


@pytest.mark.parametrize("args,named", [(["--arms", "frozen,bogus"], "--arms"), (["--presets", "huge"], "--presets"),
                                        (["--updates", "0"], "--updates"), (["--device", "nodevice"], "--device")])
def test_device_update_rate_rejects_bad_arguments_by_name(args, named):
    proc = subprocess.run([sys.executable, str(DEVICE_SCRIPT), *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and named in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]


@pytest.mark.parametrize("args,named", [(["--learner-threads", "0"], "--learner-threads"),
                                        (["--learner-threads", "1,x"], "--learner-threads"),
                                        (["--workers", "0"], "--workers"), (["--envs-per-worker", "999"], "--envs-per-worker"),
                                        (["--arms", "none,bogus"], "--arms"), (["--steps", "0"], "--steps")])
def test_bench_train_rejects_bad_arguments_by_name(args, named):
    proc = subprocess.run([sys.executable, "-m", "macronav.bench", "train", *args], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2 and named in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]


def test_bench_train_measures_each_learner_thread_count(tmp_path):
    from macronav.bench import train

    out = tmp_path / "train.json"
    assert train.main(["--arms", "none", "--warmup", "16", "--steps", "64", "--learner-threads", "1,2",
                       "--json", str(out)]) == 0
    rows = json.loads(out.read_text())
    assert [(r["arm"], r["learner_threads"]) for r in rows] == [("none", 1), ("none", 2)]
    for row in rows:  # a run this short may end before its first complete episode, and so before any update
        assert row["env_steps_per_s"] > 0 and row["rounds"] >= 1 and 0 <= row["learner_share"] <= 1
        assert row["updates_per_step"] == 0.125 and row["updates_per_s"] >= 0


def test_token_encoding_benchmark_prints_a_row_per_encoder_and_rejects_a_bad_one():
    script = Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "token_encoding.py"
    proc = subprocess.run([sys.executable, str(script), "--rounds", "1", "--envs", "2", "--encoders", "resnet18"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    row = [line for line in proc.stdout.splitlines() if line.startswith("| resnet18 |")]
    assert len(row) == 1 and len(row[0].split("|")) == 8  # 6 cells: three timings, two speed-ups
    for args, named in ((["--encoders", "bogus"], "--encoders"), (["--rounds", "0"], "--rounds")):
        proc = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True, timeout=300)
        assert proc.returncode == 2 and named in proc.stderr and "Traceback" not in proc.stderr, proc.stderr[-2000:]
