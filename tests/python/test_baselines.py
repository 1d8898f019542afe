"""Baselines: the protocol, each one solving an easy procedural map, the oracle's SPL near 1 on open maps."""

from __future__ import annotations

import numpy as np
import pytest

from macronav.baselines import POLICIES, Policy, make_policy
from macronav.envs import NavConfig, NavEnv
from macronav.evaluation.runner import run_episode


def easy_env() -> NavEnv:
    """Small open-field procedural maps (40 x 30 m at 0.2 m/px), goals 5..12 m away."""
    return NavEnv(NavConfig(map_width=200, map_height=150, map_style="field", min_goal_distance_m=5.0,
                            max_goal_distance_m=12.0))


def open_room(size: int = 100) -> np.ndarray:
    g = np.full((size, size), 100, dtype=np.int8)
    g[2:-2, 2:-2] = 0
    return g


def test_make_policy_and_protocol():
    for name in POLICIES:
        policy = make_policy(name)
        assert isinstance(policy, Policy) and policy.name == name
    with pytest.raises(ValueError, match="unknown baseline"):
        make_policy("teleport")
    from macronav.evaluation.policies import resolve_policy

    assert isinstance(resolve_policy("greedy"), Policy) and resolve_policy("oracle").name == "oracle"
    with pytest.raises(ValueError, match="unknown policy"):
        resolve_policy("teleport")


@pytest.mark.parametrize("name", ["greedy", "optimistic", "frontier", "oracle"])
def test_baseline_solves_an_easy_procedural_map(name):
    env = easy_env()
    policy = make_policy(name)
    results = [run_episode(env, policy, index, seed=index)[0] for index in range(3)]
    assert all(r.success for r in results), [(r.episode_id, r.steps) for r in results]
    assert all(0 < r.spl <= 1 for r in results)


def test_random_policy_solves_a_tiny_room_and_is_deterministic():
    # in a 2 x 2 m room the goal is always a node, so a uniform choice finds it quickly
    g = open_room(14)
    env = NavEnv(NavConfig())
    options = {"grid": g, "start": (3.5, 3.5), "goal": (10.5, 10.5), "episode_id": "tiny-room"}
    runs = []
    for _ in range(2):
        policy = make_policy("random")
        obs, _ = env.reset(seed=0, options=options)
        policy.reset(env)
        actions, done, info = [], False, {}
        while not done:
            action = policy.act(obs, env)
            assert obs["action_mask"][action] == 1
            actions.append(action)
            obs, _, terminated, truncated, info = env.step(action)
            done = terminated or truncated
        assert info["is_success"]
        runs.append(actions)
    assert runs[0] == runs[1]


def test_oracle_spl_is_near_one_on_open_maps():
    env = NavEnv(NavConfig())
    policy = make_policy("oracle")
    spls = []
    for seed, (start, goal) in enumerate([((5.5, 5.5), (90.5, 80.5)), ((50.5, 10.5), (45.5, 92.5)),
                                          ((92.5, 50.5), (8.5, 55.5))]):
        obs, info = env.reset(seed=seed, options={"grid": open_room(), "start": start, "goal": goal})
        policy.reset(env)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, env))
            done = terminated or truncated
        assert info["is_success"]
        spls.append(info["optimal_length"] / max(info["path_length"], info["optimal_length"]))
    assert min(spls) >= 0.95, spls


def test_optimistic_beats_greedy_around_a_wall():
    """A wall with a gap at one end: greedy heads straight for the goal and gets stuck behind the wall;
    planning on the optimistic belief goes round."""
    g = open_room(100)
    g[48:52, 2:85] = 100  # wall across, gap at the right end
    env = NavEnv(NavConfig())
    options = {"grid": g, "start": (20.5, 20.5), "goal": (20.5, 80.5)}
    outcome = {}
    for name in ("greedy", "optimistic"):
        policy = make_policy(name)
        obs, _ = env.reset(seed=0, options=options)
        policy.reset(env)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.act(obs, env))
            done = terminated or truncated
        outcome[name] = (info["is_success"], info["path_length"], info["optimal_length"])
    assert not outcome["greedy"][0], "greedy should be trapped behind the wall"
    success, driven, optimal = outcome["optimistic"]
    assert success and driven <= 1.25 * optimal
