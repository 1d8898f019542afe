"""benchmarks/learning/calibrated_ratio_planner.py: a synthetic readout of the hidden cost with a chosen R²."""

import json
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import load_benchmark

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "learning" / "calibrated_ratio_planner.py"


@pytest.fixture(scope="module")
def mod():
    return load_benchmark("learning/calibrated_ratio_planner.py")


def fake_env(episode_id: str, shape=(200, 300), resolution: float = 0.2):
    inner = SimpleNamespace(episode=SimpleNamespace(episode_id=episode_id), belief=np.zeros(shape, np.int8),
                            resolution=resolution)
    return SimpleNamespace(unwrapped=inner)


def gaussian_log_ratios(n: int, mu: float, sigma: float, seed: int = 0) -> np.ndarray:
    return np.exp(np.random.default_rng(seed).normal(mu, sigma, n))


@pytest.mark.parametrize("q", [0.15, 0.5, 0.85])
@pytest.mark.parametrize("noise", ["fresh", "persistent"])
def test_the_readout_has_the_target_r2_and_errors_uncorrelated_with_its_prediction(mod, q, noise):
    mu, sigma, n = 0.2, 0.3, 20_000
    ratio = gaussian_log_ratios(n, mu, sigma)
    readout = mod.CalibratedReadout(q, noise, mu, sigma, seed=3, cell_m=0.2)  # one cell per point: independent
    readout.reset(fake_env("ep", shape=(1000, 1000)))
    points = np.stack(np.divmod(np.random.default_rng(1).permutation(10**6)[:n], 1000), 1).astype(float)
    estimate = np.log(readout.ratios_given_truth(ratio, np.ones(len(ratio)), points, None))
    L = np.log(ratio)
    assert readout.realised_r2() == pytest.approx(q, abs=0.02)
    assert np.corrcoef(estimate, L - estimate)[0, 1] == pytest.approx(0.0, abs=0.03)
    assert estimate.std() == pytest.approx(np.sqrt(q) * sigma, rel=0.03)  # shrunk toward the mean, as a fit is


def test_r2_one_is_the_clipped_true_ratio_and_r2_zero_the_mean(mod):
    ratio = np.array([0.2, 1.0, 1.3, 50.0])
    points = np.zeros((4, 2))
    exact = mod.CalibratedReadout(1.0)
    exact.reset(fake_env("a"))
    np.testing.assert_allclose(exact.ratios_given_truth(ratio, np.ones(len(ratio)), points, None), [0.5, 1.0, 1.3, 10.0])
    assert exact.realised_r2() == pytest.approx(1.0)
    flat = mod.CalibratedReadout(0.0, mu=0.1, sigma=2.0)
    flat.reset(fake_env("a"))
    np.testing.assert_allclose(flat.ratios_given_truth(ratio, np.ones(len(ratio)), points, None), np.exp(0.1))


def test_persistent_errors_repeat_at_a_place_and_fresh_ones_do_not(mod):
    ratio = np.ones(3)
    points = np.array([[10.0, 10.0], [14.0, 12.0], [150.0, 90.0]])  # the first two share a 2 m (10-cell) square
    persistent = mod.CalibratedReadout(0.5, "persistent", sigma=1.0, cell_m=2.0)
    persistent.reset(fake_env("a"))
    first = persistent.ratios_given_truth(ratio, np.ones(len(ratio)), points, None)
    again = persistent.ratios_given_truth(ratio, np.ones(len(ratio)), points, None)
    np.testing.assert_array_equal(first, again)
    assert first[0] == first[1] != first[2]
    persistent.reset(fake_env("b"))  # another episode: another error field
    assert not np.array_equal(persistent.ratios_given_truth(ratio, np.ones(len(ratio)), points, None), first)
    persistent.reset(fake_env("a"))  # the same episode again: the same field (common random numbers)
    np.testing.assert_array_equal(persistent.ratios_given_truth(ratio, np.ones(len(ratio)), points, None), first)
    fresh = mod.CalibratedReadout(0.5, "fresh", sigma=1.0)
    fresh.reset(fake_env("a"))
    assert not np.array_equal(fresh.ratios_given_truth(ratio, np.ones(len(ratio)), points, None), fresh.ratios_given_truth(ratio, np.ones(len(ratio)), points, None))
    with pytest.raises(ValueError, match="q must be"):
        mod.CalibratedReadout(1.5)
    with pytest.raises(ValueError, match="noise"):
        mod.CalibratedReadout(0.5, "sticky")


def test_within_decision_r2_ignores_an_error_common_to_one_decision(mod):
    readout = mod.CalibratedReadout(1.0)
    readout.truth = [np.array([0.0, 0.1, 0.4]), np.array([0.2, 0.3])]
    readout.estimate = [t + offset for t, offset in zip(readout.truth, (0.5, -0.3))]  # one offset per decision
    assert readout.realised_r2_within() == pytest.approx(1.0)
    assert readout.realised_r2() < 0.0
    # the second decision (0.2, 0.3) has a within sum of squares of 0.005
    every = np.array([0.0, 0.1, 0.4, 0.2, 0.3])
    expected = (np.sum((every[:3] - every[:3].mean()) ** 2) + 0.005) / np.sum((every - every.mean()) ** 2)
    assert readout.within_share() == pytest.approx(expected)
    assert 0.0 < readout.within_share() < 1.0
    readout.estimate = [np.full(3, 0.2), np.full(2, 0.1)]  # no ranking at all within a decision
    assert readout.realised_r2_within() == pytest.approx(0.0)
    readout.truth, readout.estimate = [np.array([0.3])], [np.array([0.1])]  # a lone candidate ranks nothing
    assert readout.realised_r2_within() is None


def test_the_tie_band_keeps_the_choice_among_near_ties(mod):
    ratio = np.array([2.0, 1.0, 1.0, 1.0])
    through = np.array([100.0, 104.0, 106.0, 150.0])
    banded = mod.CalibratedReadout(1.0, tie_band=0.05)
    banded.reset(fake_env("a"))
    r = banded.ratios_given_truth(ratio, through, np.zeros((4, 2)), None)
    np.testing.assert_allclose(r[:2], [2.0, 1.0])  # within 5 % of the best belief cost: ranked by the truth
    assert np.isinf(r[2:]).all()  # beyond it: not chosen, however cheap the truth says they are
    assert int(np.argmin(r * through)) == 1
    with pytest.raises(ValueError, match="tie_band"):
        mod.CalibratedReadout(1.0, tie_band=-0.1)


def test_the_planner_with_the_exact_readout_ranks_by_the_true_cost(mod):
    from macronav.baselines.policies import OptimisticPolicy, _step_lengths
    from macronav.envs import NavConfig, NavEnv
    from macronav.envs.observation import field_at

    env = NavEnv(NavConfig(map_width=120, map_height=90, min_goal_distance_m=4.0, max_steps=12))
    seen = 0
    for seed in range(4):
        obs, _ = env.reset(seed=seed, options={"episode_seed": seed})
        planner = mod.M.make_planner("calibrated", mod.CalibratedReadout(1.0))
        planner.reset(env)
        planner._obs = obs
        base = OptimisticPolicy()
        base.reset(env)
        h = base.cost_to_go(env, env.node_xy)
        d = _step_lengths(env)
        scored = np.isfinite(h) & np.isfinite(d)
        scored[0] = False
        out = planner.cost_to_go(env, env.node_xy)
        truth = d[scored] + field_at(env.goal_field, env.node_xy[scored])
        through = d[scored] + h[scored]
        expected = np.clip(truth / through, 0.5, 10.0) * through
        np.testing.assert_allclose(d[scored] + out[scored], expected, rtol=1e-9)
        seen += int(scored.sum())
    assert seen > 0


def test_the_script_writes_evaluation_folders_and_refuses_bad_arguments(tmp_path):
    episodes = ROOT / "benchmarks" / "episodes" / "procedural_val.json"
    cmd = [sys.executable, str(SCRIPT), "--episodes", str(episodes), "--out", str(tmp_path / "out"), "--spread", "2"]
    done = subprocess.run([*cmd, "--level", "hard", "--r2", "1,0.5", "--noise", "persistent"], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "out" / "summary-procedural_val.json").read_text())
    assert list(summary["planners"]) == ["optimistic", "r2-1", "r2-0.5-persistent"]
    assert len(summary["indices"]) == 2 and summary["sigma"] >= 0 and 0 <= summary["within_decision_share"] <= 1
    assert summary["planners"]["r2-1"]["r2_realised"] == pytest.approx(1.0)
    assert summary["planners"]["r2-1"]["r2_realised_within_decisions"] == pytest.approx(1.0)
    assert (tmp_path / "out" / "r2-0.5-persistent-procedural_val" / "episodes.csv").is_file()
    for extra, needle in ((["--r2", "0.5,2"], "--r2"), (["--r2", "a"], "--r2"), (["--noise", "sticky"], "sticky"),
                          (["--spread", "0"], "--spread"), (["--cell-m", "0"], "--cell-m"),
                          (["--tie-band", "-1"], "--tie-band"),
                          (["--episodes", str(tmp_path / "missing.json")], "missing.json")):
        refused = subprocess.run([*cmd, *extra], capture_output=True, text=True, timeout=60)
        assert refused.returncode == 2 and needle in refused.stderr and "Traceback" not in refused.stderr, extra
