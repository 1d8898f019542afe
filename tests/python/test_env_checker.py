"""NavEnv passes gymnasium's own checker, and is registered as macronav/Nav-v0."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
from gymnasium.utils.env_checker import check_env

import macronav.envs  # noqa: F401  (registers the id)
from macronav.envs import ENV_ID, NavConfig


def small_config() -> NavConfig:
    # wall-clock timings differ between the checker's two identical runs, so they are off here
    return NavConfig(map_width=160, map_height=120, map_style="field", record_timings=False)


def test_registered_and_passes_check_env():
    assert ENV_ID in gym.registry
    env = gym.make(ENV_ID, config=small_config(), render_mode="rgb_array")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure too
        check_env(env.unwrapped)
    env.close()


def test_passes_check_env_with_the_privileged_features():
    env = gym.make(ENV_ID, config=small_config().replace(privileged_features=True))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_action_space_samples_valid_nodes_and_pickles():
    env = gym.make(ENV_ID, config=small_config()).unwrapped
    obs, _ = env.reset(seed=1)
    valid = set(np.flatnonzero(obs["action_mask"]).tolist())
    env.action_space.seed(0)
    assert {int(env.action_space.sample()) for _ in range(50)} <= valid
    mask = np.zeros(env.action_space.n, dtype=np.int8)
    mask[3] = 1
    assert env.action_space.sample(mask=mask) == 3
    space = pickle.loads(pickle.dumps(env.action_space))
    assert space.n == env.action_space.n
