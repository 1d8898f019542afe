"""End-to-end SAC training on the tiny toy environment: inline, local-process and Ray backends, worker restarts,
checkpoints, resume and ``load_policy``."""

from __future__ import annotations

import csv
import gzip
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from macronav.rl.agent import load_policy
from macronav.rl.rollout import EnvSpec, LocalBackend, RayBackend
from macronav.rl.sac import PolicyModel, SACConfig
from macronav.rl.toy_env import ToyNavConfig, ToyNavEnv
from macronav.rl.trainer import TrainConfig, Trainer, build_policy, greedy_validation, policy_checkpoint, probe_env

pytestmark = pytest.mark.usefixtures("one_thread")

TINY = {"embed_dim": 16, "num_layers": 1, "num_heads": 2}


def toy_config(**changes) -> TrainConfig:
    toy = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16)
    val = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16, episode_seeds=[7, 8, 9])
    base = dict(
        env=EnvSpec("toy", toy.to_dict()), val_env=EnvSpec("toy", val.to_dict()), val_episodes=3,
        total_steps=96, backend="inline", workers=0, steps_per_round=16, learning_starts=32, updates_per_step=0.1,
        replay_capacity=400, eval_every=32, checkpoint_every=32, policy_overrides=TINY,
        sac=SACConfig(batch_size=4, seq_len=3, burn_in=2),
    )
    base.update(changes)
    return TrainConfig(**base)


def expected_updates(config: TrainConfig) -> int:
    """Gradient steps owed when the last round starts (updates run while a round collects)."""
    last_round_start = config.total_steps - config.steps_per_round
    return int(config.updates_per_step * (last_round_start - config.learning_starts))


def read_csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_inline_training_checkpoints_and_resume(tmp_path):
    out = tmp_path / "run"
    summary = Trainer(toy_config(), out, progress=False).run()
    assert summary["env_steps"] == 96 and summary["updates"] == expected_updates(toy_config()) == 4
    for name in ("last.pt", "best.pt", "final.pt", "replay.npz", "train.csv", "validation.csv", "config.json"):
        assert (out / name).is_file(), name
    assert any(p.name.startswith("events") for p in (out / "tb").iterdir())
    rows = read_csv(out / "train.csv")
    assert float(rows[-1]["env_steps_per_s"]) > 0 and rows[-1]["critic_loss"] != ""
    val_rows = read_csv(out / "validation.csv")
    assert len(val_rows) >= 2 and all(r["episodes"] == "3" for r in val_rows)
    assert int(val_rows[-1]["env_steps"]) == summary["env_steps"]
    # the last validation is that of the final policy: greedy rollouts reproduce it exactly
    final = greedy_validation(load_policy(out / "final.pt").model, toy_config().val_env, 3)
    assert {k: float(val_rows[-1][k]) for k in ("sr", "spl", "return", "steps")} == {
        k: final[k] for k in ("sr", "spl", "return", "steps")}
    best = max((float(r["sr"]), float(r["spl"])) for r in val_rows)
    assert summary["best_validation"] == {"sr": best[0], "spl": best[1]}

    # a second run into the same folder without --resume is refused
    with pytest.raises(FileExistsError):
        Trainer(toy_config(), out, progress=False)

    first_updates = summary["updates"]
    first_replay = int(np.load(out / "replay.npz")["counters"][2])
    trainer = Trainer(toy_config(total_steps=160), out, resume=True, progress=False)
    assert trainer.env_steps == summary["env_steps"] and trainer.learner.updates == first_updates
    assert trainer.replay.total_transitions == first_replay
    resumed = trainer.run()
    assert resumed["env_steps"] >= 160 and resumed["updates"] > first_updates
    assert len(read_csv(out / "train.csv")) > len(rows)
    assert len((out / "commands.txt").read_text().splitlines()) == 2


def test_load_policy_acts_validly_and_keeps_lstm_state(tmp_path):
    out = tmp_path / "run"
    Trainer(toy_config(total_steps=48), out, progress=False).run()
    policy = load_policy(out / "best.pt")
    assert policy.name.startswith("checkpoint:") and "none" in policy.label
    assert policy.env_kind == "toy" and policy.nav_config is None
    env = ToyNavEnv(ToyNavConfig.from_dict(policy.env_config))
    obs, _ = env.reset(seed=3)
    policy.reset(env)
    assert policy._state is None
    for _ in range(5):
        action = policy.act(obs, env)
        assert obs["action_mask"][action] == 1
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert policy._state is not None or terminated
    # a training-state file loads as a policy too
    assert load_policy(out / "last.pt").model.max_nodes == policy.model.max_nodes
    (tmp_path / "junk.pt").write_bytes(b"garbage")
    with pytest.raises(ValueError):
        load_policy(tmp_path / "junk.pt")
    with pytest.raises(FileNotFoundError):
        load_policy(tmp_path / "missing.pt")


def test_checkpoint_policy_refuses_an_environment_with_other_sensing(tmp_path):
    from macronav.envs.config import NavConfig

    config = toy_config()
    policy = build_policy(config, probe_env(config.env))
    nav = TrainConfig(env=EnvSpec("nav", NavConfig().to_dict()))
    torch.save(policy_checkpoint(policy, nav, {}), tmp_path / "nav.pt")
    loaded = load_policy(tmp_path / "nav.pt")
    assert loaded.nav_config == NavConfig()
    loaded.reset(SimpleNamespace(config=NavConfig()))  # same sensing: fine
    with pytest.raises(ValueError, match="sensor_range_m"):
        loaded.reset(SimpleNamespace(config=NavConfig(sensor_range_m=10.0)))


def backend_parts():
    config = toy_config()
    sizes = probe_env(config.env)
    model = build_policy(config, sizes)
    return config.env, model


def check_round(results, steps, workers):
    assert sorted(r.worker_id for r in results) == list(range(workers))
    for r in results:
        assert r.steps == steps
        for ep in r.episodes:
            assert ep.observations["nodes"].shape[0] == ep.length + 1
            assert np.all(ep.observations["action_mask"][np.arange(ep.length), ep.actions] == 1)


def test_local_backend_collects_and_restarts_a_killed_worker():
    env_spec, model = backend_parts()
    backend = LocalBackend(env_spec, model.metadata(), seed=0, num_workers=2)
    try:
        weights = model.numpy_weights()
        backend.start_round(weights, 24, False)
        check_round(backend.finish_round(), 24, 2)
        os.kill(backend.procs[1].pid, signal.SIGKILL)
        backend.procs[1].join(timeout=10)
        backend.start_round(weights, 24, False)
        results = backend.finish_round()  # worker 1's round is lost, it is replaced
        assert [r.worker_id for r in results] == [0] and backend.restarts == 1
        backend.start_round(weights, 24, True)
        check_round(backend.finish_round(), 24, 2)
    finally:
        backend.close()


def test_local_backend_explains_an_unguarded_script(tmp_path):
    # Spawned workers re-import the main script; without a __main__ guard each one starts a backend of its own and
    # dies, and the parent must say why rather than raise a bare EOFError.
    script = tmp_path / "unguarded.py"
    script.write_text(
        "from macronav.rl.rollout import EnvSpec, LocalBackend\n"
        "from macronav.rl.toy_env import ToyNavConfig\n"
        "from macronav.rl.trainer import TrainConfig, build_policy, probe_env\n"
        "spec = EnvSpec('toy', ToyNavConfig(num_candidates=6, max_steps=12, context_size=16).to_dict())\n"
        f"config = TrainConfig(env=spec, val_env=None, policy_overrides={TINY!r})\n"
        "model = build_policy(config, probe_env(spec))\n"
        "LocalBackend(spec, model.metadata(), seed=0, num_workers=1).close()\n"
    )
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("RuntimeError: rollout worker 0 exited during start-up"), proc.stderr[-2000:]
    assert 'if __name__ == "__main__":' in last


def test_local_backend_end_to_end(tmp_path):
    config = toy_config(backend="local", workers=1)
    summary = Trainer(config, tmp_path / "run", progress=False).run()
    assert summary["env_steps"] == 96 and summary["updates"] == expected_updates(config) and summary["worker_restarts"] == 0


@pytest.fixture(scope="module")
def ray_session():
    ray = pytest.importorskip("ray", reason="ray is not installed (optional extra: pip install macronav[ray])")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def wait_until_dead(ray, actor, timeout_s: float = 60.0) -> None:
    """Returns once a call on the killed ``actor`` fails with RayActorError (ray.kill is asynchronous)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            ray.get(actor.__ray_ready__.remote(), timeout=timeout_s)
        except ray.exceptions.RayActorError:
            return
    pytest.fail(f"the killed actor still answers after {timeout_s} s")


def test_ray_backend_collects_and_restarts_a_dead_actor(ray_session):
    env_spec, model = backend_parts()
    backend = RayBackend(env_spec, model.metadata(), seed=0, num_workers=2)
    try:
        weights = model.numpy_weights()
        backend.start_round(weights, 16, False)
        check_round(backend.finish_round(), 16, 2)
        ray_session.kill(backend.actors[0])
        wait_until_dead(ray_session, backend.actors[0])
        backend.start_round(weights, 16, False)
        results = backend.finish_round()
        assert [r.worker_id for r in results] == [1] and backend.restarts == 1
        backend.start_round(weights, 16, False)
        check_round(backend.finish_round(), 16, 2)
    finally:
        backend.close()


def test_ray_backend_end_to_end(ray_session, tmp_path):
    summary = Trainer(toy_config(backend="ray", workers=2), tmp_path / "run", progress=False).run()
    assert summary["env_steps"] >= 96 and summary["updates"] > 0
    assert isinstance(load_policy(tmp_path / "run" / "best.pt").model, PolicyModel)


def test_frozen_encoder_with_cached_tokens(tmp_path):
    toy = ToyNavConfig(num_candidates=6, max_steps=12, context_size=32)
    val = ToyNavConfig(num_candidates=6, max_steps=12, context_size=32, episode_seeds=[7, 8])
    config = toy_config(env=EnvSpec("toy", toy.to_dict()), val_env=EnvSpec("toy", val.to_dict()), val_episodes=2,
                        encoder="resnet18", freeze_encoder=True, cache_tokens=True, total_steps=64)
    trainer = Trainer(config, tmp_path / "run", progress=False)
    assert "context_tokens" in trainer.replay.obs and "context" not in trainer.replay.obs
    summary = trainer.run()
    assert summary["updates"] > 0
    policy = load_policy(tmp_path / "run" / "best.pt")
    assert policy.model.branch.frozen and "random init" in policy.label
    env = ToyNavEnv(toy)
    obs, _ = env.reset(seed=1)
    policy.reset(env)
    assert obs["action_mask"][policy.act(obs, env)] == 1  # acts from the raw context map


def test_train_command_line_on_the_toy_env(tmp_path, capsys):
    from macronav.cli import main

    out = tmp_path / "cli-run"
    args = ["train", "--maps", "toy", "--out", str(out), "--steps", "64", "--workers", "0", "--learning-starts", "32",
            "--batch-size", "4", "--seq-len", "3", "--burn-in", "1", "--eval-every", "32", "--val-count", "2",
            "--checkpoint-every", "32", "--steps-per-round", "16", "--no-progress"]
    assert main(args) == 0
    assert (out / "best.pt").is_file() and (out / "last.pt").is_file()
    assert '"env_steps": 64' in capsys.readouterr().out
    assert main(["train", "--maps", "toy", "--out", str(out), "--steps", "96", "--workers", "0", "--resume",
                 "--no-progress"]) == 0
    assert '"env_steps": 96' in capsys.readouterr().out


def _nav_env_available() -> bool:
    try:
        from macronav.envs import NavEnv  # noqa: F401

        return True
    except ImportError:
        return False


@pytest.mark.skipif(not _nav_env_available(), reason="macronav.envs.NavEnv is not available")
def test_workers_and_validation_run_on_the_real_environment():
    from macronav import seeds
    from macronav.envs import NavConfig, NavEnv
    from macronav.rl.rollout import RolloutWorker

    nav = NavConfig(map_width=120, map_height=90, min_goal_distance_m=4.0, max_steps=4, record_timings=True)
    spec = EnvSpec("nav", nav.to_dict())
    config = TrainConfig(env=spec, policy_overrides=TINY)
    sizes = probe_env(spec)
    assert sizes["max_nodes"] == nav.max_nodes and sizes["context_size"] == nav.context_size
    model = build_policy(config, sizes)
    worker = RolloutWorker(spec, model.metadata(), 0, (0, 0, 0))
    result = worker.collect(model.numpy_weights(), 9, random_actions=False)
    assert result.steps == 9 and len(result.episodes) >= 2  # max_steps=4: episodes end by time-out or success
    for ep in result.episodes:
        assert ep.length <= 4 and ep.terminated == ep.success and (ep.truncated or ep.terminated)
        assert np.all(ep.observations["action_mask"][np.arange(ep.length), ep.actions] == 1)
        assert ep.optimal_length > 0
    assert result.stage_seconds  # the env's per-stage timings are collected
    val_nav = nav.replace(procedural_seed_offset=0)
    val_seeds = [seeds.VALIDATION.seed(0), seeds.VALIDATION.seed(1)]
    val = greedy_validation(model, EnvSpec("nav", val_nav.to_dict()), 2, val_seeds)
    # the same greedy rollouts, replayed here
    env, successes, lengths = NavEnv(val_nav), [], []
    model.eval()
    for seed in val_seeds:
        obs, info = env.reset(seed=seed)
        state, done, steps = None, False, 0
        while not done:
            action, state = model.act(obs, state, greedy=True)
            obs, _, terminated, truncated, info = env.step(action)
            steps += 1
            done = terminated or truncated
        successes.append(bool(info["is_success"]))
        lengths.append(steps)
    model.train()
    assert val["episodes"] == 2 and val["sr"] == np.mean(successes) and val["steps"] == np.mean(lengths)
    assert all(n == 4 for n, ok in zip(lengths, successes) if not ok)  # max_steps=4: a failure is a time-out


def test_resume_can_switch_the_validation_set(tmp_path):
    out = tmp_path / "run"
    Trainer(toy_config(total_steps=48), out, progress=False).run()
    other = ToyNavConfig(num_candidates=6, max_steps=12, context_size=16, episode_seeds=[101, 102])
    trainer = Trainer(toy_config(total_steps=80), out, resume=True, progress=False,
                      new_validation=(EnvSpec("toy", other.to_dict()), None))
    assert trainer.best == (-1.0, -1.0) and trainer.config.val_env.config["episode_seeds"] == [101, 102]
    summary = trainer.run()
    assert summary["best_validation"] is not None
    assert json.loads((out / "config.json").read_text())["val_env"]["config"]["episode_seeds"] == [101, 102]


@pytest.mark.parametrize(("args", "message"), [
    (["none", "extended"], "expected 3 to 5 arguments"),
    (["ssl", "extended", "0"], "unknown arm 'ssl'"),
    (["none", "prior", "0"], "unknown feature set 'prior'"),
    (["none", "extended-prior", "-1"], "SEED must be a non-negative integer"),
    (["none", "extended", "0", "1e5"], "TOTAL_STEPS must be a positive integer"),
    (["none", "extended", "0", "100", "dqn"], "unknown algorithm 'dqn'"),
    (["none", "extended", "0", "100", "sac", "ACTOR_STARTS=x"], "ACTOR_STARTS must be a non-negative integer"),
    (["none", "extended-planner", "0", "100", "sac", "PRIOR_KL=-1"], "PRIOR_KL must be a non-negative number"),
    (["none", "extended-planner-privileged", "0", "100", "sac", "CRITIC_TRUNKS=3"], "CRITIC_TRUNKS must be 1 or 2"),
    (["none", "extended-planner-privileged", "0", "100", "ppo"], "needs a Q critic"),
    (["none", "extended", "0", "100", "ppo", "ACTOR_STARTS=10"], "PPO has none"),
    (["none", "extended-planner-oracle", "0", "100", "td3"], "teacher is a SAC actor term"),
    (["none", "extended-planner-oracle", "0", "100", "sac", "ORACLE_IMITATION=x"], "ORACLE_IMITATION must be"),
])
def test_run_arms_script_refuses_bad_arguments_with_one_error(tmp_path, args, message):
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "run_arms.sh"
    env = {"PATH": "/usr/bin:/bin", "RUNS": str(tmp_path / "runs"), "MACRONAV": "false"}
    env.update(a.split("=", 1) for a in args if "=" in a)
    done = subprocess.run(["bash", str(script), *(a for a in args if "=" not in a)], capture_output=True, text=True,
                          timeout=30, env=env)
    assert done.returncode == 2
    first = done.stderr.splitlines()[0]
    assert first.startswith("run_arms.sh: ") and message in first
    assert not (tmp_path / "runs").exists()  # nothing started


def run_arms_with_fake_macronav(tmp_path):
    """run_arms.sh's path, and an environment whose ``macronav`` writes its arguments to ``tmp_path/args``."""
    from pathlib import Path

    fake = tmp_path / "fake-macronav"
    fake.write_text('#!/bin/bash\nprintf "%s\\n" "$@" > "$ARGS_FILE"\n')
    fake.chmod(0o755)
    env = {"PATH": "/usr/bin:/bin", "RUNS": str(tmp_path / "runs"), "MACRONAV": str(fake),
           "ARGS_FILE": str(tmp_path / "args")}
    return Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "run_arms.sh", env


@pytest.mark.parametrize(("arm", "encoder", "frozen"), [
    ("none", "none", False), ("ssl-frozen", "ssl:checkpoints/encoder-small.pt", True),
    ("ssl-finetuned", "ssl:checkpoints/encoder-small.pt", False), ("vit-scratch", "vit-scratch", False),
    ("vit-scratch-frozen", "vit-scratch", True), ("resnet18", "resnet18", False), ("resnet34", "resnet34", False),
    ("resnet18-frozen", "resnet18", True), ("resnet34-frozen", "resnet34", True),
])
def test_run_arms_maps_each_arm_to_its_encoder_and_freezing(tmp_path, arm, encoder, frozen):
    import subprocess

    script, env = run_arms_with_fake_macronav(tmp_path)
    done = subprocess.run(["bash", str(script), arm, "extended-planner-oracle", "0", "100"], capture_output=True,
                          text=True, timeout=30, env=env)
    assert done.returncode == 0, done.stderr
    words = (tmp_path / "args").read_text().split()
    assert words[words.index("--encoder") + 1] == encoder
    assert ("--freeze-encoder" in words) == frozen
    assert words[words.index("--out") + 1] == str(tmp_path / "runs" / f"rl-{arm}-extended-planner-oracle-s0")


@pytest.mark.parametrize(("algo", "has_kl"), [("sac", True), ("td3", False), ("ppo", False)])
def test_run_arms_planner_recipe_keeps_the_prior_and_gives_the_kl_by_default_only_to_sac(tmp_path, algo, has_kl):
    import subprocess

    script, env = run_arms_with_fake_macronav(tmp_path)
    done = subprocess.run(["bash", str(script), "none", "extended-planner", "0", "100", algo], capture_output=True,
                          text=True, timeout=30, env=env)
    assert done.returncode == 0, done.stderr
    words = (tmp_path / "args").read_text().split()
    assert words[words.index("--algo") + 1] == algo
    assert words[words.index("--prior-kind") + 1] == "optimistic"
    assert words[words.index("--prior-weight") + 1] == "10"
    assert ("--prior-kl" in words) == has_kl
    if has_kl:
        assert words[words.index("--prior-kl") + 1] == "0.5"
    # the replay learners' critic-only start, as every committed run of this recipe had; PPO has no such setting
    assert ("--actor-starts" in words) == (algo != "ppo")
    if algo != "ppo":
        assert words[words.index("--actor-starts") + 1] == "2000"
        done = subprocess.run(["bash", str(script), "none", "extended-planner", "2", "100", algo], capture_output=True,
                              text=True, timeout=30, env={**env, "ACTOR_STARTS": "0"})
        assert done.returncode == 0, done.stderr
        words_off = (tmp_path / "args").read_text().split()
        assert words_off[words_off.index("--actor-starts") + 1] == "0"
    if algo != "sac":  # PPO and TD3 take the KL only when asked
        done = subprocess.run(["bash", str(script), "none", "extended-planner", "1", "100", algo],
                              capture_output=True, text=True, timeout=30, env={**env, "PRIOR_KL": "0.25"})
        assert done.returncode == 0, done.stderr
        words = (tmp_path / "args").read_text().split()
        assert words[words.index("--prior-kl") + 1] == "0.25" and words[words.index("--algo") + 1] == algo
    if algo == "sac":
        done = subprocess.run(["bash", str(script), "none", "extended-planner-oracle", "1", "100"], capture_output=True,
                              text=True, timeout=30, env={**env, "ORACLE_IMITATION": "2"})
        assert done.returncode == 0, done.stderr
        words = (tmp_path / "args").read_text().split()
        assert words[words.index("--oracle-imitation") + 1] == "2" and "--prior-kl" not in words
        assert "--actor-starts" not in words  # the oracle recipe's runs had none
        assert "--no-shared-trunk" in words and words[words.index("--critic-trunks") + 1] == "1"
        assert words[words.index("--prior-kind") + 1] == "optimistic"


def test_eval_and_gather_scripts_evaluate_once_and_keep_only_the_compact_record(tmp_path):
    """eval_run.sh runs the four evaluations once (a second call skips what exists); gather_run.sh copies the
    compact record, thins train.csv to every 8th round plus the last, and leaves checkpoints, replay and resume
    files and per-episode results out."""
    import subprocess
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    fake = tmp_path / "fake-macronav"  # writes what eval / diagnose would, and logs each call
    fake.write_text('#!/bin/bash\necho "$1" >> "$CALLS"\nwhile [ $# -gt 0 ]; do [ "$1" = --out ] && out=$2; shift; '
                    'done\nmkdir -p "$out"\nfor f in summary.json summary.md diagnose.json diagnose.md episodes.csv; '
                    'do echo x > "$out/$f"; done\n')
    fake.chmod(0o755)
    runs = tmp_path / "runs"
    run = runs / "rl-x-s0"
    run.mkdir(parents=True)
    for name in ("best.pt", "last.pt", "replay.npz", "commands.txt", "config.json", "validation.csv"):
        (run / name).write_text(name)
    (run / "train.csv").write_text("env_steps\n" + "".join(f"{i}\n" for i in range(1, 21)))
    env = {"PATH": "/usr/bin:/bin", "RUNS": str(runs), "MACRONAV": str(fake), "CALLS": str(tmp_path / "calls")}
    script = root / "benchmarks" / "learning"
    for _ in range(2):
        done = subprocess.run(["bash", str(script / "eval_run.sh"), "rl-x-s0", "x"], capture_output=True, text=True,
                              timeout=60, env=env, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
    assert (tmp_path / "calls").read_text().split() == ["eval", "eval", "diagnose", "diagnose"]
    parallel = {**env, "RUNS": str(tmp_path / "runs2"), "CALLS": str(tmp_path / "calls2"), "JOBS": "2"}
    (tmp_path / "runs2").mkdir()
    (tmp_path / "runs2" / "rl-x-s0").symlink_to(run)
    for _ in range(2):  # the two lists side by side: the same four calls, the evaluations before the diagnoses
        done = subprocess.run(["bash", str(script / "eval_run.sh"), "rl-x-s0", "x"], capture_output=True, text=True,
                              timeout=60, env=parallel, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
    assert (tmp_path / "calls2").read_text().split() == ["eval", "eval", "diagnose", "diagnose"]
    assert sorted(p.name for p in (tmp_path / "runs2" / "evals").iterdir() if p.is_dir()) == sorted(
        p.name for p in (runs / "evals").iterdir() if p.is_dir())
    done = subprocess.run(["bash", str(script / "gather_run.sh"), "rl-x-s0", "x"], capture_output=True, text=True,
                          timeout=60, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    kept = tmp_path / "results" / "learning" / "rl-x-s0"
    files = sorted(str(f.relative_to(kept)) for f in kept.rglob("*") if f.is_file())
    assert files == sorted(["commands.txt", "config.json", "validation.csv", "train-every8.csv.gz",
                            *(f"eval/best-{li}/summary.{e}" for li in ("dungeon_test", "procedural_test")
                              for e in ("json", "md")),
                            *(f"diagnose-{li}/diagnose.{e}" for li in ("dungeon_test", "procedural_test")
                              for e in ("json", "md"))])
    assert gzip.decompress((kept / "train-every8.csv.gz").read_bytes()).decode().split() == [
        "env_steps", "1", "9", "17", "20"]
    done = subprocess.run(["bash", str(script / "gather_run.sh"), "rl-x-s0", "x", "rl-x-kl-s0"], capture_output=True,
                          text=True, timeout=60, env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr  # under another record name: the same files
    renamed = tmp_path / "results" / "learning" / "rl-x-kl-s0"
    assert sorted(str(f.relative_to(renamed)) for f in renamed.rglob("*") if f.is_file()) == files
    for script_name, args, extra in (("eval_run.sh", ["rl-missing", "x"], {}), ("gather_run.sh", ["rl-missing", "x"], {}),
                                     ("eval_run.sh", ["only-one"], {}), ("eval_run.sh", ["rl-x-s0", "x"], {"JOBS": "3"}),
                                     ("gather_run.sh", ["rl-x-s0", "x", "../escape"], {})):
        done = subprocess.run(["bash", str(script / script_name), *args], capture_output=True, text=True, timeout=60,
                              env={**env, **extra}, cwd=tmp_path)
        assert done.returncode == 2 and done.stderr.startswith(f"{script_name}: ")


TABLE3_FAKE = r"""#!/bin/bash
# a stand-in for macronav: logs each call and writes what the subcommand would
echo "$*" >> "$CALLS"
cmd=$1; while [ $# -gt 0 ]; do [ "$1" = --out ] && out=$2; shift; done
mkdir -p "$out"
case "$cmd" in
  ssl-data) sleep "${DATA_SECONDS:-0}"; echo '{}' > "$out/manifest.json" ;;
  pretrain) echo '{"finished": true}' > "$out/summary.json"; echo enc > "$out/encoder.pt"; echo '{"fov": 1}' > "$out/metrics.json" ;;
  train) for f in best.pt final.pt last.pt commands.txt config.json validation.csv; do echo x > "$out/$f"; done
         printf 'env_steps\n1\n' > "$out/train.csv" ;;
  *) for f in summary.json summary.md diagnose.json diagnose.md; do echo x > "$out/$f"; done ;;
esac
"""


def test_table3_scripts_started_together_write_the_shared_data_set_once(tmp_path):
    """Two subsets' table3.sh started at once: one writes the data set, the other waits for it, both pre-train."""
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "table3.sh"
    fake = tmp_path / "fake-macronav"
    fake.write_text(TABLE3_FAKE)
    fake.chmod(0o755)
    env = {"PATH": "/usr/bin:/bin", "MACRONAV": str(fake), "CALLS": str(tmp_path / "calls"),
           "DUNGEON": str(tmp_path / "no-dungeon"), "DATA_SECONDS": "2"}
    procs = [subprocess.Popen(["bash", str(script), "--encoder-only", tasks], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path) for tasks in ("fov", "spm")]
    for proc in procs:
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 0, err
    calls = sorted(line.split()[0] for line in (tmp_path / "calls").read_text().splitlines())
    assert calls == ["pretrain", "pretrain", "ssl-data"]


def test_table3_script_runs_each_step_once_and_records_the_row(tmp_path):
    """table3.sh: data, pre-training on the subset only, the frozen-encoder policy on that encoder, evaluation and the
    compact record, each once (a second call repeats none); the record's encoder serves a later seed without runs/;
    bad TASKS refused with one error."""
    import shutil
    import subprocess
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "table3.sh"
    fake = tmp_path / "fake-macronav"
    fake.write_text(TABLE3_FAKE)
    fake.chmod(0o755)
    env = {"PATH": "/usr/bin:/bin", "MACRONAV": str(fake), "CALLS": str(tmp_path / "calls"),
           "DUNGEON": str(tmp_path / "no-dungeon")}
    for _ in range(2):
        done = subprocess.run(["bash", str(script), "spm,fov", "1", "500"], capture_output=True, text=True,
                              timeout=60, env=env, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
    calls = [line.split() for line in (tmp_path / "calls").read_text().splitlines()]
    assert [c[0] for c in calls] == ["ssl-data", "pretrain", "train", "eval", "eval", "diagnose", "diagnose"]
    data, pretrain, train = calls[0], calls[1], calls[2]
    assert data[data.index("--maps") + 1:data.index("--n")] == ["procedural"]  # no dungeon folder here
    assert data[data.index("--n") + 1] == "86016" and data[data.index("--seed") + 1] == "16"
    assert pretrain[pretrain.index("--tasks") + 1] == "fov,spm" and pretrain[pretrain.index("--steps") + 1] == "10000"
    assert pretrain[pretrain.index("--out") + 1] == "runs/ssl-sub-fov-spm"
    assert train[train.index("--encoder") + 1] == "ssl:results/learning/ssl-sub-fov-spm/encoder.pt"
    assert "--freeze-encoder" in train
    assert train[train.index("--oracle-imitation") + 1] == "1" and train[train.index("--seed") + 1] == "1"
    assert train[train.index("--total-steps") + 1] == "500"
    assert train[train.index("--out") + 1] == "runs/table3-fov-spm/rl-ssl-frozen-extended-planner-oracle-s1"
    record = tmp_path / "results" / "learning" / "rl-ssl-fov-spm-frozen-extended-planner-oracle-s1"
    assert (record / "eval" / "best-dungeon_test" / "summary.json").is_file()
    encoder_record = tmp_path / "results" / "learning" / "ssl-sub-fov-spm"
    assert (encoder_record / "metrics.json").read_text().strip() == '{"fov": 1}'
    assert json.loads((encoder_record / "summary.json").read_text()) == {"finished": True}
    assert (encoder_record / "encoder.pt").read_text().strip() == "enc"  # the weights, not the run's checkpoints
    assert not list(record.rglob("*.pt")) and [p.name for p in encoder_record.rglob("*.pt")] == ["encoder.pt"]
    for _ in range(2):  # --encoder-only: the data and the pre-training, once, and no policy
        done = subprocess.run(["bash", str(script), "--encoder-only", "mae"], capture_output=True, text=True,
                              timeout=60, env=env, cwd=tmp_path)
        assert done.returncode == 0 and done.stdout.strip().endswith("results/learning/ssl-sub-mae/encoder.pt")
    calls += [line.split() for line in (tmp_path / "calls").read_text().splitlines()][len(calls):]
    assert [c[0] for c in calls[7:]] == ["pretrain"] and calls[7][calls[7].index("--tasks") + 1] == "mae"
    assert (tmp_path / "results" / "learning" / "ssl-sub-mae" / "encoder.pt").is_file()
    assert not (tmp_path / "runs" / "table3-mae").exists()
    shutil.rmtree(tmp_path / "runs")  # a lost runs/ folder: another seed needs neither the data nor a pre-training
    done = subprocess.run(["bash", str(script), "fov,spm", "2", "500"], capture_output=True, text=True, timeout=60,
                          env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    calls = [line.split() for line in (tmp_path / "calls").read_text().splitlines()][len(calls):]
    assert [c[0] for c in calls] == ["train", "eval", "eval", "diagnose", "diagnose"]
    assert calls[0][calls[0].index("--encoder") + 1] == "ssl:results/learning/ssl-sub-fov-spm/encoder.pt"
    for tasks, message in (("fov,spm,mae", "Table I's ssl-frozen row"), ("fov,xyz", "subset of fov,spm,mae"),
                           ("", "subset of fov,spm,mae")):
        done = subprocess.run(["bash", str(script), tasks, "0"], capture_output=True, text=True, timeout=60,
                              env=env, cwd=tmp_path)
        assert done.returncode == 2 and done.stderr.startswith("table3.sh: ") and message in done.stderr, done.stderr
    done = subprocess.run(["bash", str(script), "mae", "-1"], capture_output=True, text=True, timeout=60, env=env,
                          cwd=tmp_path)
    assert done.returncode == 2 and "SEED must be" in done.stderr
    done = subprocess.run(["bash", str(script), "--encoder-only", "mae", "0"], capture_output=True, text=True,
                          timeout=60, env=env, cwd=tmp_path)
    assert done.returncode == 2 and "--encoder-only takes TASKS alone" in done.stderr


def test_table1_script_trains_evaluates_and_records_each_row_once(tmp_path):
    """table1.sh: a TD3 row with the KL into RUNS/td3-kl and its -kl record, a SAC row on the oracle recipe into
    RUNS; each step once (a second call trains and evaluates nothing again); --list names every row; bad arguments
    refused with one error."""
    import subprocess

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "table1.sh"
    fake = tmp_path / "fake-macronav"
    fake.write_text(TABLE3_FAKE)
    fake.chmod(0o755)
    env = {"PATH": "/usr/bin:/bin", "MACRONAV": str(fake), "CALLS": str(tmp_path / "calls")}
    for _ in range(2):
        done = subprocess.run(["bash", str(script), "td3-ssl", "1", "500"], capture_output=True, text=True,
                              timeout=60, env=env, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
    calls = [line.split() for line in (tmp_path / "calls").read_text().splitlines()]
    assert [c[0] for c in calls] == ["train", "eval", "eval", "diagnose", "diagnose"]
    train = calls[0]
    assert train[train.index("--algo") + 1] == "td3" and train[train.index("--prior-kl") + 1] == "0.5"
    assert "--freeze-encoder" in train and train[train.index("--seed") + 1] == "1"
    assert train[train.index("--total-steps") + 1] == "500"
    assert train[train.index("--out") + 1] == "runs/td3-kl/rl-td3-ssl-frozen-extended-planner-s1"
    record = tmp_path / "results" / "learning" / "rl-td3-ssl-frozen-extended-planner-kl-s1"
    assert (record / "eval" / "best-procedural_test" / "summary.json").is_file() and not list(record.rglob("*.pt"))
    done = subprocess.run(["bash", str(script), "sac-none", "0"], capture_output=True, text=True, timeout=60,
                          env=env, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    train = (tmp_path / "calls").read_text().splitlines()[5].split()
    assert train[train.index("--out") + 1] == "runs/rl-none-extended-planner-oracle-s0"
    assert train[train.index("--oracle-imitation") + 1] == "1" and train[train.index("--total-steps") + 1] == "100000"
    assert (tmp_path / "results" / "learning" / "rl-none-extended-planner-oracle-s0" / "config.json").is_file()
    listed = subprocess.run(["bash", str(script), "--list"], capture_output=True, text=True, timeout=60, env=env)
    rows = [line.split(":")[0] for line in listed.stdout.splitlines()]
    assert listed.returncode == 0 and len(rows) == 12 and {"td3-none", "ppo-ssl", "sac-resnet34"} <= set(rows)
    for args, message in ((["sac-foo", "0"], "unknown row 'sac-foo'"), (["ppo-none", "-1"], "SEED must be"),
                          (["ppo-none", "0", "0"], "TOTAL_STEPS must be"), (["ppo-none"], "expected 2 or 3")):
        done = subprocess.run(["bash", str(script), *args], capture_output=True, text=True, timeout=60, env=env,
                              cwd=tmp_path)
        assert done.returncode == 2 and done.stderr.startswith("table1.sh: ") and message in done.stderr, done.stderr


def test_planner_prior_settings_are_checked_and_scaled_from_the_environment():
    from macronav.envs import NavConfig
    from macronav.rl.trainer import prior_step_scale

    nav = NavConfig()
    assert prior_step_scale(EnvSpec("nav", nav.to_dict())) == pytest.approx(
        nav.context_window_m / 2 / (2 * nav.local_radius_m))
    assert prior_step_scale(EnvSpec("toy", {})) == 0.0
    with pytest.raises(ValueError, match="prior_kl .* needs prior_weight"):
        TrainConfig(node_features="extended", sac=SACConfig(prior_kl=0.5))
    assert TrainConfig(algo="td3", node_features="extended", prior_weight=10.0, sac=SACConfig(prior_kl=0.5)).sac.prior_kl == 0.5
    with pytest.raises(ValueError, match="prior_kl .* needs prior_weight"):
        TrainConfig(algo="td3", node_features="extended", sac=SACConfig(prior_kl=0.5))
    with pytest.raises(ValueError, match="prior_kind"):
        TrainConfig(node_features="extended", prior_weight=10.0, prior_kind="astar")


def test_every_training_option_has_its_fields_documentation_as_help():
    import dataclasses

    from macronav.config_cli import field_docs
    from macronav.rl.ppo import PPOConfig
    from macronav.rl.td3 import TD3Config

    for cls in (TrainConfig, SACConfig, PPOConfig, TD3Config):
        docs = field_docs(cls)
        missing = [f.name for f in dataclasses.fields(cls) if not docs.get(f.name)]
        assert not missing, f"{cls.__name__}: no help for {missing}"
    # "a, b: text" documents several fields at once, continuation lines included
    sac = field_docs(SACConfig)
    assert sac["actor_lr"] == sac["critic_lr"] == sac["alpha_lr"] and "Adam learning rates" in sac["alpha_lr"]
    assert "behaviour-regularised" in sac["prior_kl"]


def test_privileged_critic_trains_on_ground_truth_rollouts_and_its_policy_acts_without_them(tmp_path):
    from macronav.envs import NavConfig
    from macronav.evaluation.diagnose import load_critic
    from macronav.rl.agent import read_checkpoint
    from macronav.rl.sac import obs_to_tensors

    nav = NavConfig(map_width=120, map_height=90, min_goal_distance_m=4.0, max_steps=6, node_features="extended")
    config = TrainConfig(
        env=EnvSpec("nav", nav.to_dict()), val_env=EnvSpec("nav", nav.replace(procedural_seed_offset=0).to_dict()),
        val_episodes=1, total_steps=32, backend="inline", workers=0, envs_per_worker=2, steps_per_round=8,
        learning_starts=8, updates_per_step=0.25, replay_capacity=200, eval_every=32, checkpoint_every=16,
        node_features="extended", policy_overrides=TINY,
        sac=SACConfig(batch_size=2, seq_len=3, burn_in=1, privileged_critic=True, shared_trunk=False, critic_trunks=1),
    )
    out = tmp_path / "run"
    trainer = Trainer(config, out, progress=False)
    summary = trainer.run()
    assert summary["updates"] > 0
    stored = trainer.replay.obs["privileged"][: trainer.replay.total_transitions]
    assert stored.shape[1:] == (nav.max_nodes, 2) and stored.any() and np.abs(stored).max() <= 1.0
    # the stored run config (what evaluation rebuilds the env from) never asks for the ground truth
    assert not json.loads((out / "config.json").read_text())["env"]["config"]["privileged_features"]
    data = read_checkpoint(out / "best.pt")
    assert data["critic"]["privileged"] is True
    policy = load_policy(out / "best.pt")
    assert policy.nav_config.privileged_features is False
    critic = load_critic(data, policy.model)
    from macronav.envs import NavEnv

    env = NavEnv(nav.replace(privileged_features=True))
    obs, _ = env.reset(seed=3)
    batch = obs_to_tensors({k: np.asarray(v)[None, None] for k, v in obs.items()})
    q = critic(batch)
    assert q.shape == (1, 1, nav.max_nodes) and torch.isfinite(q).all()
    # PPO has no Q critic and the toy env no ground truth: one error each
    privileged = SACConfig(privileged_critic=True, shared_trunk=False)
    with pytest.raises(ValueError, match="privileged_critic needs a Q critic"):
        TrainConfig(algo="ppo", env=EnvSpec("nav", nav.to_dict()), sac=privileged)
    with pytest.raises(ValueError, match="privileged_critic needs a Q critic"):
        toy_config(sac=privileged)


def test_oracle_imitation_trains_on_ground_truth_rollouts_and_logs_its_teacher(tmp_path):
    import csv

    from macronav.envs import NavConfig

    nav = NavConfig(map_width=120, map_height=90, min_goal_distance_m=4.0, max_steps=6, node_features="extended")
    planner = dict(node_features="extended", prior_weight=10.0, prior_kind="optimistic")
    config = TrainConfig(
        env=EnvSpec("nav", nav.to_dict()), val_env=EnvSpec("nav", nav.replace(procedural_seed_offset=0).to_dict()),
        val_episodes=1, total_steps=32, backend="inline", workers=0, envs_per_worker=2, steps_per_round=8,
        learning_starts=8, updates_per_step=0.25, replay_capacity=200, eval_every=32, checkpoint_every=16,
        policy_overrides=TINY, sac=SACConfig(batch_size=2, seq_len=3, burn_in=1, oracle_imitation=1.0, shared_trunk=False, critic_trunks=1),
        **planner,
    )
    out = tmp_path / "run"
    trainer = Trainer(config, out, progress=False)
    assert trainer.run()["updates"] > 0
    stored = trainer.replay.obs["privileged"][: trainer.replay.total_transitions]
    assert stored.any() and np.abs(stored).max() <= 1.0
    assert not json.loads((out / "config.json").read_text())["env"]["config"]["privileged_features"]
    rows = [r for r in csv.DictReader(open(out / "train.csv")) if r["oracle_ce"]]
    assert rows and all(float(r["oracle_ce"]) >= 0 and 0 <= float(r["oracle_agreement"]) <= 1 for r in rows)
    assert load_policy(out / "best.pt").nav_config.privileged_features is False
    # benchmarks/learning/teacher_agreement.py scores prior and actor against the oracle on this run's replay
    import re
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "learning" / "teacher_agreement.py"
    done = subprocess.run([sys.executable, str(script), str(out), "--batches", "3"], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    shares = dict(re.findall(r"^\| (prior|actor) \| ([0-9.]+) \|$", done.stdout, re.M))
    assert set(shares) == {"prior", "actor"} and all(0 <= float(v) <= 100 for v in shares.values())
    assert "– (no map)" in done.stdout
    # where the actor departs from the prior: both agree alike elsewhere, so the two overall shares differ by exactly
    # n / decisions * (actor's share - prior's share on those n decisions)
    decisions = int(re.search(r"(\d+) replayed decisions", done.stdout).group(1))
    departs = re.search(r"^\| actor departs from the prior \(actor / prior\) \| (\d+) \([0-9.]+\) \| ([0-9.–]+) \| "
                        r"([0-9.–]+) \| ([-+0-9.–]+) \|$", done.stdout, re.M)
    assert departs is not None, done.stdout
    n = int(departs.group(1))
    if n:
        gap = n / decisions * (float(departs.group(2)) - float(departs.group(3)))
        assert float(shares["actor"]) - float(shares["prior"]) == pytest.approx(gap, abs=0.15)
    assert "blanking the map" not in done.stdout  # no map, no such row
    refused = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2 and "not a training folder" in refused.stderr
    # a SAC actor term on NavEnv's ground truth, with the optimistic prior as its teacher: one error each otherwise
    taught = SACConfig(oracle_imitation=1.0, shared_trunk=False)
    for algo in ("td3", "ppo"):
        with pytest.raises(ValueError, match="oracle_imitation is a SAC actor term"):
            TrainConfig(algo=algo, env=EnvSpec("nav", nav.to_dict()), sac=taught, **planner)
    with pytest.raises(ValueError, match="oracle_imitation is a SAC actor term"):
        toy_config(sac=taught)
    with pytest.raises(ValueError, match="prior_kind 'optimistic'"):
        TrainConfig(env=EnvSpec("nav", nav.to_dict()), sac=taught, node_features="extended", prior_weight=10.0)


def test_curves_read_the_compact_logs_of_results_folders(tmp_path):
    from macronav.rl.plots import plot_runs, read_rows, train_log

    full, compact = tmp_path / "run", tmp_path / "results-copy"
    for folder in (full, compact):
        folder.mkdir()
        (folder / "validation.csv").write_text("env_steps,sr,spl\n5000,1.0,0.8\n10000,1.0,0.9\n")
    (full / "train.csv").write_text("env_steps,train_sr\n64,0.5\n128,0.75\n")
    (compact / "train-every8.csv.gz").write_bytes(gzip.compress(b"env_steps,train_sr\n64,0.5\n576,\n"))
    assert train_log(full) == full / "train.csv" and train_log(compact) == compact / "train-every8.csv.gz"
    rows = read_rows(train_log(compact))
    assert rows[0] == {"env_steps": 64.0, "train_sr": 0.5} and rows[1]["train_sr"] != rows[1]["train_sr"]  # NaN
    out = plot_runs([full, compact], tmp_path / "curves.png")
    assert out.is_file() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_curves_refuse_a_folder_that_is_not_a_run(tmp_path, capsys):
    from macronav.rl.plots import main

    with pytest.raises(SystemExit) as stop:
        main([str(tmp_path / "missing"), "--out", str(tmp_path / "c.png")])
    assert stop.value.code == 2 and "missing: not a run folder" in capsys.readouterr().err
    assert not (tmp_path / "c.png").exists()


def test_the_committed_compact_logs_read_back():
    from macronav.rl.plots import COMPACT_TRAIN_LOG, read_rows

    records = sorted((Path(__file__).parents[2] / "results").glob(f"learning*/*/{COMPACT_TRAIN_LOG}"))
    assert len(records) >= 20
    for log in records:
        rows = read_rows(log)
        steps = [r["env_steps"] for r in rows]
        assert len(rows) >= 2 and steps == sorted(steps), log
