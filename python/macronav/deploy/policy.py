"""``macronav eval --policy onnx:DIR``: an exported policy in the normal evaluation harness.

The harness's environment builds each observation (with its own candidate-sampling seeds, drawn from
``env.np_random``); this adapter runs the exported network on it with onnxruntime, carrying the LSTM state through
the episode, so it chooses what ``checkpoint:PATH`` chooses, episode for episode. That :class:`Planner` builds the
same observation as ``NavEnv`` from the same belief, poses and seed is tested separately
(``tests/python/test_deploy.py``). No torch is imported.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from macronav.deploy.runtime import OnnxDecider
from macronav.envs.config import NavConfig


class OnnxPolicy:
    """Greedy policy of an exported folder. ``nav_config``: the training environment's config (from the
    manifest), so the harness simulates exactly what ``checkpoint:PATH`` would."""

    def __init__(self, directory: str | Path, threads: int = 1) -> None:
        self.decider = OnnxDecider(directory, threads=threads)
        manifest = self.decider.manifest
        self.name = f"onnx:{directory}"
        self.label = manifest.get("encoder_label", "")
        self.observation_config = dict(manifest["nav_config"])
        env_config = dict(manifest.get("training_env_config") or manifest["nav_config"])
        self.nav_config = NavConfig.from_dict(env_config)

    def check_env(self, env: Any) -> None:
        """ValueError if ``env`` builds observations differently from the exported policy's training."""
        config = getattr(getattr(env, "unwrapped", env), "config", None)
        if config is None or not hasattr(config, "to_dict"):
            return
        current = config.to_dict()
        diffs = [f"{k}: trained {v!r}, env {current.get(k)!r}" for k, v in self.observation_config.items()
                 if k in current and current[k] != v]
        if diffs:
            raise ValueError(f"{self.name}: environment differs from training ({'; '.join(diffs)}); "
                             "build it from policy.nav_config")

    def reset(self, env: Any) -> None:
        self.check_env(env)
        self.decider.reset()

    def act(self, obs: dict[str, Any], env: Any = None) -> int:
        action, _ = self.decider.decide(obs)
        return action


def load_policy(directory: str | Path) -> OnnxPolicy:
    return OnnxPolicy(directory)
