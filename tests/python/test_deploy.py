"""Deployment: ONNX export equals torch, the torch-free Planner equals NavEnv's observation, bad inputs, and
``eval --policy onnx:DIR`` equals ``checkpoint:PATH`` episode for episode."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")
torch = pytest.importorskip("torch")

from macronav.deploy import Planner  # noqa: E402
from macronav.deploy.planner import BREAKDOWN  # noqa: E402
from macronav.deploy.export import MANIFEST, export_checkpoint, export_model  # noqa: E402
from macronav.deploy.verify import compare, record_observations  # noqa: E402
from macronav.envs import NavConfig, NavEnv  # noqa: E402
from macronav.envs.observation import ObservationBuilder  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CHECKPOINT = ROOT / "checkpoints" / "small-ssl.pt"
SMALL_MAP = dict(map_source="procedural", episodes=None, procedural_seed_offset=500_000, map_width=200,
                 map_height=150, min_goal_distance_m=8.0)


def _random_model(nav: NavConfig, encoder: str, **policy_overrides):
    from macronav.envs.config import NODE_FEATURE_SETS
    from macronav.models.policy import PolicyConfig, policy_config
    from macronav.models.registry import build_context_branch
    from macronav.rl.sac import PolicyModel

    names = {f.name for f in dataclasses.fields(PolicyConfig)}
    pc = policy_config("small", **{k: v for k, v in policy_overrides.items() if k in names})
    torch.manual_seed(0)
    branch = build_context_branch(encoder, preset="small", context_size=nav.context_size, freeze=False)
    return PolicyModel(pc, len(NODE_FEATURE_SETS[nav.node_features]), nav.max_nodes, nav.context_size, branch).eval()


def _thin(obs: dict, rng: np.random.Generator, keep: int) -> dict:
    """The observation with only the robot and ``keep`` random candidates left (padding everywhere else)."""
    out = {k: np.array(v, copy=True) for k, v in obs.items()}
    valid = np.flatnonzero(out["node_mask"][1:]) + 1
    drop = rng.permutation(valid)[keep:]
    for key in ("node_mask", "action_mask"):
        out[key][drop] = 0
    out["nodes"][drop] = 0.0
    out["adjacency"][drop, :] = 0
    out["adjacency"][:, drop] = 0
    if not out["action_mask"].any():
        out["action_mask"][0] = 1  # robot only: staying is the one action
    return out


def _episodes_with_padding(nav: NavConfig, steps: int, seed: int) -> list[list[dict]]:
    """Recorded episodes plus, every third step, a copy thinned to 0-3 candidates (masked / padded node sets)."""
    rng = np.random.default_rng(seed)
    episodes = record_observations(nav, steps, seed=seed)
    return [[_thin(o, rng, int(rng.integers(0, 4))) if i % 3 == 2 else o for i, o in enumerate(run)]
            for run in episodes]


CASES = [
    pytest.param("vit-scratch", {}, "paper", id="vit-default-arch"),
    pytest.param("none", {"arch": "paper"}, "paper", id="none-paper-arch"),
    pytest.param("none", {}, "extended", id="none-extended-features"),
    pytest.param("vit-scratch", {"prior_weight": 10.0}, "extended", id="vit-extended-prior"),
    pytest.param("none", {"prior_weight": 10.0, "prior_kind": "optimistic", "prior_step_scale": 8.5}, "extended",
                 id="none-extended-planner-prior"),
]


@pytest.mark.parametrize("encoder, overrides, features", CASES)
def test_export_matches_torch_on_recorded_observations(tmp_path, encoder, overrides, features):
    from macronav.envs.config import NODE_FEATURE_SETS

    if features not in NODE_FEATURE_SETS:
        pytest.skip(f"no {features!r} node-feature set in this tree")
    nav = NavConfig(**SMALL_MAP, node_features=features, max_steps=40)
    model = _random_model(nav, encoder, **overrides)
    manifest = export_model(model, nav, tmp_path)
    assert manifest["node_features"] == list(NODE_FEATURE_SETS[features])
    episodes = _episodes_with_padding(nav, 200, seed=1)
    assert sum(len(r) for r in episodes) >= 200 and any(len(r) > 5 for r in episodes)
    report = compare(model, tmp_path, episodes)
    assert report["steps"] >= 200
    assert report["max_abs_diff"] <= 1e-4, report["max_abs_diff"]
    assert report["actions_equal"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> Path:
    if not CHECKPOINT.is_file():
        pytest.skip("checkpoints/small-ssl.pt is not in this tree")
    out = tmp_path_factory.mktemp("onnx-small-ssl")
    export_checkpoint(CHECKPOINT, out)
    return out


def test_exported_checkpoint_matches_torch_and_manifest(exported):
    from macronav.rl.agent import CheckpointPolicy

    manifest = json.loads((exported / MANIFEST).read_text())
    policy = CheckpointPolicy(CHECKPOINT)
    assert manifest["source"]["sha256"] == __import__("hashlib").sha256(CHECKPOINT.read_bytes()).hexdigest()
    assert manifest["encoder_label"] == policy.label
    assert manifest["opset"] >= 17 and manifest["versions"]["onnxruntime"]
    for key in ("sensor_range_m", "num_candidates", "knn_k", "context_size", "utility_norm", "goal_distance_clip_m"):
        assert manifest["nav_config"][key] == policy.env_config[key]
    assert manifest["node_features"][:3] == ["goal_dir_x", "goal_dir_y", "utility"]
    nav = policy.nav_config.replace(**SMALL_MAP, max_steps=50)
    report = compare(policy.model, exported, _episodes_with_padding(nav, 200, seed=2))
    assert report["steps"] >= 200 and report["max_abs_diff"] <= 1e-4 and report["actions_equal"]


def test_planner_imports_no_torch(exported):
    code = f"""
import sys
import numpy as np
from macronav.deploy import Planner
p = Planner({str(exported)!r})
grid = np.full((120, 160), -1, np.int8); grid[40:80, 40:120] = 0
wp, info = p.plan(grid, 0.2, (0.0, 0.0), (16.1, 12.1), (20.0, 12.0))
assert np.isfinite(wp).all() and info["timings"]["network"] > 0
assert "torch" not in sys.modules, "torch was imported"
print("ok")
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout


def test_planner_reproduces_navenv_observations_and_actions(exported, monkeypatch):
    """Same belief, poses (in metres, with an origin offset), driven path and seed as NavEnv: identical
    observation fields and the same greedy action as the torch checkpoint, step after step."""
    from macronav.rl.agent import CheckpointPolicy

    seeds: list[int] = []
    build = ObservationBuilder.build

    def recording(self, *args, **kwargs):
        seeds.append(args[5])
        return build(self, *args, **kwargs)

    monkeypatch.setattr(ObservationBuilder, "build", recording)
    policy = CheckpointPolicy(CHECKPOINT)
    env = NavEnv(policy.nav_config.replace(**SMALL_MAP, max_steps=40))
    planner = Planner(exported)
    origin = np.array([-3.0, 7.0])
    checked = 0
    for episode in range(6):
        obs, _ = env.reset(seed=10 + episode)
        policy.reset(env)
        planner.reset()
        res, seen, done = env.resolution, 1, False
        while not done:
            env_seed = seeds[-1]
            traj = env.trajectory
            path = origin + traj[seen - 1:-1] * res if len(traj) > seen else None
            seen = len(traj)
            waypoint, info = planner.plan(env.belief, res, origin, origin + env.robot_xy * res,
                                          origin + env.goal_xy * res, path=path, seed=env_seed)
            for key, value in obs.items():
                assert np.array_equal(np.asarray(value), np.asarray(info["observation"][key])), (key, checked)
            action = policy.act(obs, env)
            assert info["action"] == action
            np.testing.assert_allclose(waypoint, origin + env.node_xy[action] * res, atol=1e-9)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            checked += 1
    assert checked >= 20


def _open_grid() -> np.ndarray:
    grid = np.full((100, 120), -1, np.int8)
    grid[20:80, 20:100] = 0
    grid[50, 60] = 100
    return grid


@pytest.mark.parametrize("change, argument", [
    (dict(grid=_open_grid().astype(np.float32)), "grid"),
    (dict(grid=_open_grid()[0]), "grid"),
    (dict(grid=[[0, 0], [0, 0]]), "grid"),
    (dict(resolution=0.0), "resolution"),
    (dict(resolution=-0.1), "resolution"),
    (dict(resolution=float("nan")), "resolution"),
    (dict(robot_xy=(-1.0, 5.0)), "robot_xy"),
    (dict(robot_xy=(5.0, 500.0)), "robot_xy"),
    (dict(robot_xy=(60.5 * 0.2, 50.5 * 0.2)), "robot_xy"),  # in the wall cell (50, 60)
    (dict(robot_xy=(float("nan"), 5.0)), "robot_xy"),
    (dict(robot_xy=(5.0, float("inf"))), "robot_xy"),
    (dict(goal_xy=(100.0, 5.0)), "goal_xy"),
    (dict(goal_xy=(float("nan"), 5.0)), "goal_xy"),
    (dict(origin=(0.0, float("nan"))), "origin"),
    (dict(robot_xy=(1.0, 2.0, 3.0)), "robot_xy"),
])
def test_planner_rejects_bad_inputs_naming_the_argument(exported, change, argument):
    planner = Planner(exported)
    args = dict(grid=_open_grid(), resolution=0.2, origin=(0.0, 0.0), robot_xy=(8.1, 8.1), goal_xy=(15.0, 12.0))
    args.update(change)
    with pytest.raises(ValueError, match=argument):
        planner.plan(args["grid"], args["resolution"], args["origin"], args["robot_xy"], args["goal_xy"])
    # the planner is still usable after a rejected call
    waypoint, _ = planner.plan(_open_grid(), 0.2, (0.0, 0.0), (8.1, 8.1), (15.0, 12.0))
    assert np.isfinite(waypoint).all()


def test_planner_episode_state_and_reset(exported):
    planner = Planner(exported, seed=5)
    grid = _open_grid()
    first, info = planner.plan(grid, 0.2, (0.0, 0.0), (8.1, 8.1), (15.0, 12.0))
    assert set(info["timings"]) == {*BREAKDOWN, "total"}
    assert info["timings"]["total"] == pytest.approx(sum(info["timings"][k] for k in BREAKDOWN), rel=1e-9)
    assert info["timings"]["features"] > 0 and info["timings"]["network"] > 0
    assert set(info) >= {"candidates", "nodes", "edges", "scores", "timings", "action"}
    assert info["scores"].sum() == pytest.approx(1.0) and info["scores"][info["action"]] == info["scores"].max()
    assert not np.allclose(planner.decider.state[0], 0.0)  # the LSTM state advanced
    planner.plan(grid, 0.2, (0.0, 0.0), first, (15.0, 12.0))
    assert len(planner.trail) == 2 and planner.decisions == 2
    planner.reset()
    assert np.allclose(planner.decider.state[0], 0.0) and len(planner.trail) == 0
    planner.plan(grid, 0.2, (0.0, 0.0), (8.1, 8.1), (15.0, 12.0))
    planner.plan(grid, 0.2, (0.0, 0.0), (8.1, 8.1), (16.0, 12.0))  # a new goal starts a new episode
    assert planner.decisions == 1
    # a grown map (new shape and origin) keeps the driven path in metres
    bigger = np.full((140, 160), -1, np.int8)
    bigger[20:120, 20:140] = 0
    planner.plan(bigger, 0.2, (-2.0, -2.0), (9.0, 8.1), (16.0, 12.0))
    assert planner.decisions == 2 and len(planner.trail) == 2


def test_eval_onnx_equals_checkpoint_episode_for_episode(exported):
    from macronav.evaluation.runner import EvalOptions, evaluate

    episodes = ROOT / "benchmarks" / "episodes" / "procedural_test.json"
    nav = NavConfig(map_source="episodes", episodes=str(episodes), max_steps=60)
    results = {}
    for spec in (f"checkpoint:{CHECKPOINT}", f"onnx:{exported}"):
        results[spec] = evaluate(EvalOptions(policy=spec, nav_config=nav, episode_indices=[0, 1, 200, 201],
                                             workers=1, progress=False))
    ref, got = results.values()
    for a, b in zip(ref, got):
        assert (a.episode_id, a.success, a.steps) == (b.episode_id, b.success, b.steps)
        assert a.path_length == pytest.approx(b.path_length, abs=1e-9) and a.spl == pytest.approx(b.spl, abs=1e-12)


def test_export_cli(tmp_path, capsys):
    from macronav.cli import main

    if not CHECKPOINT.is_file():
        pytest.skip("checkpoints/small-ssl.pt is not in this tree")
    assert main(["export", "--policy", f"checkpoint:{CHECKPOINT}", "--out", str(tmp_path), "--check", "5"]) == 0
    assert (tmp_path / MANIFEST).is_file()
    assert "greedy actions equal: True" in capsys.readouterr().out
    capsys.readouterr()
    # each input error: one line on stderr, exit 2, nothing written
    for argv, message in [
        (["--policy", "optimistic"], "--policy must be checkpoint:PATH"),
        (["--policy", f"checkpoint:{CHECKPOINT}", "--opset", "3"], "--opset must be an integer in 18.."),
        (["--policy", f"checkpoint:{CHECKPOINT}", "--check", "-1"], "--check must be >= 0"),
        (["--policy", "checkpoint:/dev/null"], "not a regular file"),
        (["--policy", f"checkpoint:{tmp_path / 'missing.pt'}"], "missing.pt"),
    ]:
        assert main(["export", *argv, "--out", str(tmp_path / "x")]) == 2
        captured = capsys.readouterr()
        assert captured.out == "" and captured.err.startswith("macronav: error:") and message in captured.err
        assert captured.err.count("\n") == 1
    assert not (tmp_path / "x" / MANIFEST).exists()


def test_bench_decide_smoke(capsys):
    from macronav.bench.__main__ import main

    assert main(["decide", "--presets", "small", "--decisions", "3", "--passes", "1", "--backends",
                 "onnxruntime,torch"]) == 0
    out = capsys.readouterr().out
    assert "| small | onnxruntime |" in out and "| small | torch |" in out and "Jetson Orin" in out
