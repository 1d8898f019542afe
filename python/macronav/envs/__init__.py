"""The navigation environment (SPEC §4). Importing this package registers ``macronav/Nav-v0``:

    import gymnasium as gym, macronav.envs
    env = gym.make("macronav/Nav-v0", config=NavConfig(...))
"""

from __future__ import annotations

import gymnasium as gym

from macronav.envs.config import TRAINING_SEED_OFFSET, NavConfig
from macronav.envs.nav_env import NavEnv

ENV_ID = "macronav/Nav-v0"

if ENV_ID not in gym.registry:
    # the environment enforces its own step limit (truncated at NavConfig.max_steps), so no TimeLimit wrapper
    gym.register(id=ENV_ID, entry_point="macronav.envs.nav_env:NavEnv", disable_env_checker=False)

__all__ = ["ENV_ID", "NavConfig", "NavEnv", "TRAINING_SEED_OFFSET"]
