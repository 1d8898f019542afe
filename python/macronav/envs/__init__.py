"""The navigation environment (docs/method.md §4). ``import macronav`` registers ``macronav/Nav-v0``:

    import gymnasium as gym, macronav
    env = gym.make("macronav/Nav-v0", config=NavConfig(...))
"""

from __future__ import annotations

from macronav import ENV_ID  # importing macronav registers it
from macronav.envs.config import TRAINING_SEED_OFFSET, NavConfig
from macronav.envs.nav_env import NavEnv

__all__ = ["ENV_ID", "NavConfig", "NavEnv", "TRAINING_SEED_OFFSET"]
