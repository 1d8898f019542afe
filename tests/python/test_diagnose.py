"""macronav diagnose on toy policies whose sensitivities are known by construction."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from macronav.evaluation.diagnose import diagnose
from macronav.rl.toy_env import ToyNavConfig, ToyNavEnv

FIELDS = ("nodes", "node_mask", "action_mask", "adjacency", "robot_index", "goal", "context")


class FeatureScorer(torch.nn.Module):
    """Greedy on node feature 0 (goal_dir_x), optionally multiplied by the sign of the map's mean."""

    observation_fields = FIELDS

    def __init__(self, reads_map: bool = False) -> None:
        super().__init__()
        self.reads_map = reads_map

    def initial_state(self, batch: int):
        return torch.zeros(1, batch, 2), torch.zeros(1, batch, 2)

    def forward(self, obs, state):
        logits = obs["nodes"][..., 0].clone()
        if self.reads_map:
            sign = torch.where(obs["context"].mean(dim=(-1, -2, -3)) > 0, 1.0, -1.0)  # (B, T)
            logits = logits * sign.unsqueeze(-1)
        return logits, state


def env_and_episodes(n: int = 4):
    env = ToyNavEnv(ToyNavConfig(episode_seeds=list(range(100, 100 + n)), max_steps=12))
    return env, list(range(n))


def expected_feature_changes(env, episodes, score) -> tuple[int, int]:
    """Decisions where zeroing feature 0 changes the greedy action (argmax of the score vs the first valid node)."""
    changed = total = 0
    for i in episodes:
        obs, _ = env.reset(seed=i, options={"episode_index": i})
        done = False
        while not done:
            valid = np.flatnonzero(obs["action_mask"])
            values = score(obs)
            action = int(valid[np.argmax(values[valid])])
            changed += int(action != int(valid[0]))  # all-zero logits: argmax is the first valid node
            total += 1
            obs, _, term, trunc, _ = env.step(action)
            done = term or trunc
    return changed, total


def test_policy_that_ignores_the_map_has_zero_map_sensitivity():
    env, episodes = env_and_episodes()
    result = diagnose(FeatureScorer(), env, episodes, ToyNavEnv.NODE_FEATURES)
    row = result.summary()["all"]
    assert row["sens_blank"] == 0.0 and row["sens_other_map"] == 0.0 and row["sens_lstm"] == 0.0
    assert row["sr"] == row["sr_blank"] and row["spl"] == row["spl_blank"]
    assert (row["spl_blank_cost"], row["spl_blank_cost_lo"], row["spl_blank_cost_hi"]) == (0.0, 0.0, 0.0)
    changed, total = expected_feature_changes(env, episodes, lambda o: o["nodes"][:, 0])
    assert row["sens_feature:goal_dir_x"] == changed / total
    assert changed > 0
    for other in ToyNavEnv.NODE_FEATURES[1:]:
        assert row[f"sens_feature:{other}"] == 0.0


def test_policy_that_reads_the_map_is_caught_by_blanking():
    env, episodes = env_and_episodes()
    result = diagnose(FeatureScorer(reads_map=True), env, episodes, ToyNavEnv.NODE_FEATURES)
    row = result.summary()["all"]
    # Replay: the greedy action uses the sign of the real map's mean; blanked (all 0) the sign is -1.
    changed = total = 0
    for i in episodes:
        obs, _ = env.reset(seed=i, options={"episode_index": i})
        done = False
        while not done:
            valid = np.flatnonzero(obs["action_mask"])
            f = obs["nodes"][:, 0]
            sign = 1.0 if obs["context"].mean() > 0 else -1.0
            action = int(valid[np.argmax(sign * f[valid])])
            changed += int(action != int(valid[np.argmax(-f[valid])]))
            total += 1
            obs, _, term, trunc, _ = env.step(action)
            done = term or trunc
    assert changed > 0
    assert row["sens_blank"] == changed / total
    assert row["sens_lstm"] == 0.0
    # what blanking costs: the per-episode paired difference, with its bootstrap interval around it
    for key in ("sr", "spl"):
        seen = [x for level in sorted(result.episodes) for x in result.episodes[level][key]]
        blank = [x for level in sorted(result.episodes) for x in result.episodes[level][key + "_blank"]]
        assert len(seen) == len(blank) == len(episodes)
        assert row[f"{key}_blank_cost"] == pytest.approx(np.mean(np.subtract(seen, blank)))
        assert row[f"{key}_blank_cost_lo"] <= row[f"{key}_blank_cost"] <= row[f"{key}_blank_cost_hi"]
    assert "SPL − SPL blank [95 %]" in result.table().splitlines()[0]
