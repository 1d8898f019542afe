"""One process per run folder (``macronav._runlock``): a second ``train`` or ``pretrain`` on a folder in use stops
with one clear error and touches nothing; a killed holder leaves no stale lock."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from macronav._runlock import LOCK_NAME, RunFolderBusy, RunLock
from macronav.rl.trainer import Trainer
from macronav.ssl.train import Pretrainer

from test_hostile_inputs import _env, assert_one_error_line, run_cli
from test_rl_train import toy_config
from test_ssl_train import config as pretrain_config
from test_ssl_train import data_dir  # noqa: F401 - fixture

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="flock is POSIX")

HOLDER = """
import sys, time
from macronav._runlock import RunLock
lock = RunLock(sys.argv[1])
print("held", flush=True)
sys.stdin.readline()
"""


@pytest.fixture
def holder():
    """Starts a process that holds the lock of a folder until it is killed; yields (start(folder) -> Popen)."""
    procs = []

    def start(folder):
        proc = subprocess.Popen([sys.executable, "-c", HOLDER, str(folder)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True, env=_env())
        procs.append(proc)
        assert proc.stdout.readline().strip() == "held"
        return proc

    yield start
    for proc in procs:
        proc.kill()
        proc.wait(timeout=30)


def test_lock_is_exclusive_names_its_holder_and_dies_with_it(tmp_path, holder):
    proc = holder(tmp_path)
    with pytest.raises(RunFolderBusy, match=rf"in use by another running process \(pid {proc.pid}\)"):
        RunLock(tmp_path)
    proc.send_signal(signal.SIGKILL)  # no clean-up runs: the kernel drops the lock
    proc.wait(timeout=30)
    with RunLock(tmp_path) as lock:
        assert lock.held
        assert (tmp_path / LOCK_NAME).read_text().strip() == str(os.getpid())
        with pytest.raises(RunFolderBusy):  # a second holder in the same process is refused too
            RunLock(tmp_path)
    assert not lock.held
    RunLock(tmp_path).release()  # released: free again


def test_lock_refuses_a_planted_link_and_leaves_its_target_alone(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    run = tmp_path / "run"
    run.mkdir()
    (run / LOCK_NAME).symlink_to(target)
    with pytest.raises(OSError, match="regular file"):
        RunLock(run)
    assert target.read_text() == "keep me"
    (run / LOCK_NAME).unlink()
    (run / LOCK_NAME).mkdir()
    with pytest.raises(OSError, match="regular file"):
        RunLock(run)


def test_second_trainer_on_a_busy_folder_is_refused_until_the_first_run_ends(tmp_path):
    out = tmp_path / "run"
    first = Trainer(toy_config(total_steps=48), out, progress=False)
    with pytest.raises(RunFolderBusy, match="one run per folder"):  # no last.pt yet: only the lock tells
        Trainer(toy_config(total_steps=48), out, progress=False)
    first.run()
    resumed = Trainer(toy_config(total_steps=64), out, resume=True, progress=False)  # free once run() returned
    assert resumed.run()["env_steps"] >= 64


def test_train_cli_on_a_busy_folder_gives_one_error_and_changes_nothing(tmp_path, holder):
    out = tmp_path / "run"
    Trainer(toy_config(total_steps=48), out, progress=False).run()
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != LOCK_NAME}
    proc = holder(out)
    result = run_cli(["train", "--resume", "--out", str(out), "--steps", "64"], tmp_path)
    assert_one_error_line(result, f"pid {proc.pid}")
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir() if p.name != LOCK_NAME} == before
    proc.kill()
    proc.wait(timeout=30)
    time.sleep(0.05)
    result = run_cli(["train", "--resume", "--out", str(out), "--steps", "64", "--no-progress"], tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert '"env_steps": 64' in result.stdout


def test_pretrainer_on_a_busy_folder_is_refused_before_writing(tmp_path, data_dir, holder):  # noqa: F811
    c = pretrain_config(tmp_path, data_dir)
    run = tmp_path / "run"
    run.mkdir()
    proc = holder(run)
    with pytest.raises(RunFolderBusy, match=f"pid {proc.pid}"):
        Pretrainer(c).run()
    assert sorted(p.name for p in run.iterdir()) == [LOCK_NAME]
    proc.kill()
    proc.wait(timeout=30)
    Pretrainer(c).run()
    assert (run / "last.pt").is_file()
