"""benchmarks/learning/map_readout_planner.py: the optimistic planner with a ratio on each candidate's belief cost."""

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from conftest import load_benchmark

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "learning" / "map_readout_planner.py"


@pytest.fixture(scope="module")
def mod():
    return load_benchmark("learning/map_readout_planner.py")


class ConstantReadout:
    def __init__(self, r: float) -> None:
        self.r = r

    def ratios(self, context, goal, pix, unit):
        assert context.ndim == 2 and goal.ndim == 1 and pix.shape == unit.shape == (len(pix), 2)
        np.testing.assert_allclose(np.hypot(*unit.T), 1.0)
        return np.full(len(pix), self.r)


def small_env():
    from macronav.envs import NavConfig, NavEnv

    return NavEnv(NavConfig(map_width=120, map_height=90, min_goal_distance_m=4.0, max_steps=12))


def costs(planner, env, obs):
    """(h of optimistic, h of ``planner``, d, the slots the planner scores) at the current state."""
    from macronav.baselines.policies import OptimisticPolicy, _step_lengths

    base = OptimisticPolicy()
    base.reset(env)
    planner.reset(env)
    planner._obs = obs
    h = base.cost_to_go(env, env.node_xy)
    d = _step_lengths(env)
    scored = np.isfinite(h) & np.isfinite(d)
    scored[0] = False
    return h, planner.cost_to_go(env, env.node_xy), d, scored


def test_ratio_one_is_the_optimistic_planner(mod):
    from macronav.baselines.policies import OptimisticPolicy
    from macronav.envs.episode import run_episode

    env = small_env()
    for seed in range(3):
        plain, _ = run_episode(env, OptimisticPolicy(), seed=seed, options={"episode_seed": seed})
        same, _ = run_episode(env, mod.make_planner("ratio-ssl", ConstantReadout(1.0)), seed=seed,
                              options={"episode_seed": seed})
        assert (same.steps, same.path_length, same.success) == (plain.steps, plain.path_length, plain.success)


def test_a_ratio_scales_the_cost_through_each_scored_node_and_leaves_the_rest(mod):
    env = small_env()
    obs, _ = env.reset(seed=5, options={"episode_seed": 5})
    h, out, d, scored = costs(mod.make_planner("ratio-pixels", ConstantReadout(1.5)), env, obs)
    assert scored.any()
    np.testing.assert_allclose(d[scored] + out[scored], 1.5 * (d[scored] + h[scored]))
    np.testing.assert_array_equal(out[~scored], h[~scored])  # the robot's own node and padding


def test_known_ratio_ranks_as_the_oracle_and_known_dead_ends_follow_the_probe_label(mod):
    from macronav.envs.observation import field_at

    env = small_env()
    seen = 0
    for seed in range(6):
        obs, _ = env.reset(seed=seed, options={"episode_seed": seed})
        h, known, d, scored = costs(mod.make_planner("ratio-known"), env, obs)
        _, label, _, _ = costs(mod.make_planner("dead-end-known", excess=0.5), env, obs)
        truth = field_at(env.goal_field, env.node_xy[scored])
        np.testing.assert_allclose(known[scored], truth, atol=1e-9)
        is_dead = d[scored] + truth > 1.25 * (d[scored] + h[scored])
        np.testing.assert_allclose(d[scored] + label[scored], np.where(is_dead, 1.5, 1.0) * (d[scored] + h[scored]))
        seen += int(scored.sum())
    assert seen > 0


def test_ridge_recovers_a_linear_target_and_r_squared_is_one_minus_the_unexplained_share(mod):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(500, 4)) * [1.0, 10.0, 0.1, 3.0] + [0.0, 5.0, -2.0, 1.0]
    y = x @ [0.5, -0.1, 3.0, 0.0] + 2.0
    model = mod.fit_ridge(x, y, 1e-6)
    assert mod.r_squared(y, mod.predict(model, x)) == pytest.approx(1.0, abs=1e-6)
    assert mod.r_squared(y, np.full_like(y, y.mean())) == pytest.approx(0.0)
    assert mod.excess_ratio({"node_ratio": np.array([1.0, 1.5, 2.0, 9.0]),
                             "node_dead_end": np.array([False, True, True, True])},
                            np.array([True, True, True, False])) == pytest.approx(0.75)
    np.testing.assert_allclose(mod.log_ratio(np.array([0.0, 1.0, np.nan, 100.0])),
                               np.log([0.5, 1.0, 1.0, 10.0]))


def test_r_squared_within_scores_only_the_ranking_inside_each_group(mod):
    y = np.array([0.0, 1.0, 2.0, 5.0, 7.0])
    groups = np.array([4, 4, 4, 9, 9])
    assert mod.r_squared_within(y, y + np.array([3, 3, 3, -2, -2]), groups) == pytest.approx(1.0)  # offsets only
    # centred: y (-1, 0, 1 | -1, 1), pred (-1, -1, 2 | 0, 0); residuals 0, 1, -1 | -1, 1: 4 of 4 left
    assert mod.r_squared_within(y, np.array([1.0, 1.0, 4.0, 0.0, 0.0]), groups) == pytest.approx(0.0)
    assert mod.r_squared_within(y, np.array([0.0, 1.0, 2.0, 6.0, 6.0]), groups) == pytest.approx(1 - 2 / 4)
    assert mod.r_squared(y, y + 1.0) < 1.0  # the pooled R² does count an offset
    assert mod.r_squared_within(np.array([1.0, 2.0]), np.zeros(2), np.array([0, 1])) is None  # one node per group
    # within-group sums of squares: 2 (0, 1, 2) and 2 (5, 7)
    assert mod.within_share(y, groups) == pytest.approx(4.0 / np.sum((y - y.mean()) ** 2))
    assert mod.within_share(np.ones(4), np.array([0, 0, 1, 1])) is None


def test_a_readout_fitted_within_snapshots_gives_ratios_with_no_per_decision_level(mod, tmp_path):
    synthetic_probe_data(tmp_path / "probe.npz")
    from macronav.ssl.probe import load_probe_data

    data = load_probe_data(tmp_path / "probe.npz")
    within = mod.Readout(None, data, within=True)
    pooled = mod.Readout(None, data)
    goal = data["node_goal"][0]
    pix, unit = data["node_pix"][:5].astype(np.float64), data["node_dir"][:5].astype(np.float64)
    r = within.ratios(np.zeros((128, 128), np.float32), goal, pix, unit)
    assert np.mean(np.log(r)) == pytest.approx(0.0, abs=1e-9)  # centred per decision: only the ranking is fitted
    assert not np.allclose(np.log(pooled.ratios(np.zeros((128, 128), np.float32), goal, pix, unit)).mean(), 0.0)


def synthetic_probe_data(path: Path, n: int = 40, size: int = 128) -> None:
    rng = np.random.default_rng(0)
    nodes = 6 * n
    np.savez(path, format=np.array("macronav-probe-data-2"),
             context=rng.integers(-100, 101, (n, size, size)).astype(np.int8),
             truth=rng.integers(-100, 101, (n, size, size)).astype(np.int8),
             group=np.arange(n) // 2, node_sample=np.repeat(np.arange(n), 6),
             node_pix=rng.uniform(0, size, (nodes, 2)).astype(np.float32),
             node_dir=np.tile(np.array([[1.0, 0.0]], np.float32), (nodes, 1)),
             node_goal=rng.normal(size=(nodes, 6)).astype(np.float32),
             node_dead_end=rng.random(nodes) < 0.3, node_ratio=rng.uniform(1.0, 2.0, nodes).astype(np.float32),
             px_per_m=np.array(1.25))


def test_the_script_writes_evaluation_folders_and_refuses_bad_arguments(tmp_path):
    data = tmp_path / "probe.npz"
    synthetic_probe_data(data)
    episodes = ROOT / "benchmarks" / "episodes" / "procedural_val.json"
    cmd = [sys.executable, str(SCRIPT), "--encoder", "unused.pt", "--episodes", str(episodes), "--spread", "2",
           "--out", str(tmp_path / "out")]
    done = subprocess.run([*cmd, "--data", str(data), "--planners", "ratio-known,ratio-nomap"], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "mean excess m" in done.stdout and "R² of log r" in done.stdout
    for kind in ("ratio-known", "ratio-nomap"):
        rows = list(csv.DictReader(open(tmp_path / "out" / f"{kind}-procedural_val" / "episodes.csv")))
        assert len(rows) == 2 and all(0.0 <= float(r["spl"]) <= 1.0 for r in rows)
    assert (tmp_path / "out" / "summary-procedural_val.json").is_file()
    # 32 px probe contexts against the environment's 128 px: one clear error, not a wrong readout
    small = tmp_path / "small.npz"
    synthetic_probe_data(small, size=32)
    mismatch = subprocess.run([*cmd, "--data", str(small)], capture_output=True, text=True, timeout=60)
    assert mismatch.returncode == 2 and "32 px" in mismatch.stderr and "Traceback" not in mismatch.stderr
    for extra, needle in ((["--data", str(data), "--planners", "ratio-magic"], "ratio-magic"),
                          (["--data", str(tmp_path / "missing.npz")], "missing.npz"),
                          (["--data", str(data), "--spread", "0"], "--spread")):
        refused = subprocess.run([*cmd, *extra], capture_output=True, text=True, timeout=60)
        assert refused.returncode == 2 and needle in refused.stderr


def test_goal_frame_crops_put_the_node_a_quarter_along_facing_the_goal(mod):
    size, c = 128, mod.CROP_PX
    context = np.zeros((1, size, size), np.int8)
    context[0, 40, 70] = -127  # occupied, 10 px from the node (a pixel corner: col 60, row 40) along +col
    context[0, 30, 60] = 127  # free, 10 px from it along -row
    pix = np.array([[60.0, 40.0], [60.0, 40.0]])
    crops = mod.goal_frame_crops(context, np.zeros(2, np.int64), pix, np.array([[1.0, 0.0], [0.0, -1.0]])).numpy()
    assert crops.shape == (2, 2 * len(mod.CROP_SCALES), c, c)
    node_col = int(c * mod.CROP_BEHIND)  # crop column j samples (j + 0.5 - node_col) px ahead of the node
    assert crops[0, 0, c // 2, node_col + 10] == pytest.approx(-1.0)  # goal along +col: the wall is ahead
    assert crops[1, 0, c // 2, node_col + 9] == pytest.approx(1.0)  # goal along -row: the free pixel is
    assert crops[1, 0, c // 2 + 10, node_col - 1] == pytest.approx(-1.0)  # and the wall is beside the node
    assert np.count_nonzero(crops[:, 0]) == 4  # nothing else: both pixels fall on crop pixel centres
    np.testing.assert_allclose(crops[:, 1], np.abs(crops[:, 0]))  # the known channel is the magnitude
    # mirrored across the goal axis: the wall beside the node changes side, the across offset its sign
    scalars = torch.tensor([[0.5, 1.0, 0.2, 0.3], [0.5, 1.0, 0.2, 0.3]])
    flipped, flipped_scalars = mod.mirrored(torch.from_numpy(crops), scalars, torch.tensor([False, True]))
    assert flipped[1, 0, c // 2 - 11, node_col - 1] == pytest.approx(-1.0)
    np.testing.assert_array_equal(flipped[0].numpy(), crops[0])
    assert flipped_scalars[:, 3].tolist() == pytest.approx([0.3, -0.3]) and scalars[1, 3] == pytest.approx(0.3)
    # the second scale covers twice the distance: the wall is 5 crop px ahead there
    assert crops[0, 2, c // 2 - 1: c // 2 + 1, node_col + 4: node_col + 6].min() < -0.2
    # outside the context is unknown (0), not a copy of the border
    far = mod.goal_frame_crops(np.full((1, size, size), 127, np.int8), np.zeros(1, np.int64),
                               np.array([[size - 1.0, 64.0]]), np.array([[1.0, 0.0]])).numpy()
    assert far[0, 0, :, node_col + 1:].max() == 0.0 and far[0, 0, c // 2, node_col - 4] == pytest.approx(1.0)


def test_the_cnn_readout_learns_from_the_map_what_its_blanked_control_cannot(mod):
    """log r = log 2 where a wall lies 3-9 px ahead of the node toward the goal, else 0: only the map tells."""
    rng = np.random.default_rng(1)
    n, per, size = 150, 8, 128
    context = np.zeros((n, size, size), np.int8)
    pix = rng.uniform(30, 98, (n * per, 2)).astype(np.float32)
    angle = rng.uniform(0, 2 * np.pi, n * per)
    unit = np.stack([np.cos(angle), np.sin(angle)], 1).astype(np.float32)
    wall = rng.random(n * per) < 0.5
    sample = np.repeat(np.arange(n), per)
    for k in np.flatnonzero(wall):
        for step in np.linspace(3, 9, 13):
            col, row = (pix[k] + step * unit[k]).astype(int)
            context[sample[k], row - 1: row + 2, col - 1: col + 2] = -127
    data = {"context": context, "group": np.arange(n) // 3, "node_sample": sample, "node_pix": pix, "node_dir": unit,
            "node_goal": np.zeros((n * per, 6), np.float32), "node_ratio": np.where(wall, 2.0, 1.0).astype(np.float32),
            "px_per_m": np.array(1.25)}
    lines = []
    with_map = mod.CnnReadout(data, use_map=True, epochs=4, batch_size=32, lr=1e-3, log=lines.append)
    blank = mod.CnnReadout(data, use_map=False, epochs=2, batch_size=32, lr=1e-3, log=lines.append)
    assert len(lines) == 4 * (4 + 2) and 0 < with_map.epoch <= 4
    assert with_map.r2 > 0.5 and blank.r2 < 0.1, (with_map.r2, blank.r2)
    r = with_map.ratios(context[0].astype(np.float32) / 127, np.zeros(6), pix[:per], unit[:per])
    assert r.shape == (per,) and np.all((r >= mod.RATIO_RANGE[0]) & (r <= mod.RATIO_RANGE[1]))


def test_the_cnn_scalars_are_in_the_node_goal_frame(mod):
    """Turning the whole scene about the robot leaves a node's scalars unchanged; they hold no absolute position."""
    size = 128
    pix = np.array([[80.0, 64.0]], np.float32)  # 16 px east of the robot, the goal due north of the node
    unit = np.array([[0.0, -1.0]], np.float32)
    goal = np.array([[0.1, -0.4, 0.0, -1.0, 0.3, 1.0]], np.float32)
    base = mod.goal_frame_scalars({"node_pix": pix, "node_dir": unit, "node_goal": goal}, size)
    turned = mod.goal_frame_scalars({"node_pix": np.array([[64.0, 48.0]], np.float32),  # 90 degrees about the robot
                                     "node_dir": np.array([[-1.0, 0.0]], np.float32), "node_goal": goal}, size)
    np.testing.assert_allclose(base, turned, atol=1e-6)
    np.testing.assert_allclose(base[0], [0.3, 1.0, 0.0, -0.25], atol=1e-6)  # the robot lies beside the node
    # ... on the side where the crop shows it: a wall on the robot's pixel sits 16 crop rows above the node's
    context = np.zeros((1, size, size), np.int8)
    context[0, 64, 64] = -127
    crop = mod.goal_frame_crops(context, np.zeros(1, np.int64), pix, unit).numpy()[0, 0]
    node_row, node_col = mod.CROP_PX // 2, int(mod.CROP_PX * mod.CROP_BEHIND)
    assert crop[node_row + int(base[0, 3] * size / 2), node_col - 1] == pytest.approx(-1.0)
