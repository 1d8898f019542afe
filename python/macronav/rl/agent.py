"""Trained checkpoints as :class:`macronav.baselines.Policy` objects (``macronav eval --policy checkpoint:PATH``).

A checkpoint stores the environment config it was trained with. :class:`CheckpointPolicy` exposes it as
``env_config`` / ``nav_config`` so the evaluation builds its environment with the same sensor range and feature
normalisation, and ``reset`` refuses an environment whose observation-defining fields differ (docs/method.md §12).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

from macronav.envs.config import OBSERVATION_FIELDS
from macronav.models.checkpoint import check_metadata_sizes
from macronav.rl.sac import PolicyModel


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """Load a policy (``best.pt`` / ``final.pt``) or training-state (``last.pt``) checkpoint; ValueError if it is
    neither."""
    from macronav.rl.trainer import CHECKPOINT_FORMAT

    from macronav.models.checkpoint import read_checkpoint as read_weights_only

    path = Path(path)
    data = read_weights_only(path)  # weights_only=True: a crafted pickle runs nothing, it is refused
    if data.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path}: not a MacroNav SAC checkpoint (format {CHECKPOINT_FORMAT})")
    if data.get("kind") == "train-state":
        learner = data.get("learner")
        if not isinstance(learner, dict) or "policy" not in learner:
            raise ValueError(f"{path}: training state without learner policy weights")
        data = {**data, "policy_state": learner["policy"]}
    elif data.get("kind") != "policy":
        raise ValueError(f"{path}: unknown checkpoint kind {data.get('kind')!r}")
    return data


def check_architecture(model_meta: dict[str, Any], state: Any, path: str | Path) -> None:
    """ValueError unless the model that ``model_meta`` describes has exactly the tensors of ``state`` (names and
    shapes). The model is first built on the ``meta`` device (no memory), so metadata asking for a gigantic
    network cannot exhaust memory: the weights, which the file really holds, must match it."""
    if not isinstance(state, dict):
        raise ValueError(f"{path}: policy weights are a {type(state).__name__}, not a state dict")
    check_metadata_sizes(model_meta, path)
    with torch.device("meta"):
        skeleton = PolicyModel.from_metadata(model_meta)
    expected = skeleton.state_dict()
    missing = [k for k in expected if k not in state]
    unexpected = [k for k in state if k not in expected]
    wrong = [k for k, v in expected.items() if k in state
             and (not isinstance(state[k], torch.Tensor) or tuple(state[k].shape) != tuple(v.shape))]
    if missing or unexpected or wrong:
        raise ValueError(f"{path}: the model metadata and the stored weights disagree (missing {missing[:3]}, "
                         f"unexpected {unexpected[:3]}, other shape {wrong[:3]})")


class ModelPolicy:
    """A :class:`PolicyModel` as a :class:`macronav.envs.episode.Policy`: argmax actions (sampled ones when
    ``greedy=False``), with its LSTM state carried through the episode (training validation uses it as it is)."""

    def __init__(self, model: PolicyModel, *, name: str = "model", greedy: bool = True) -> None:
        self.model, self.name, self.greedy = model, name, greedy
        self._state = None

    def reset(self, env: Any) -> None:
        self._state = None

    def act(self, obs: dict[str, Any], env: Any = None) -> int:
        action, self._state = self.model.act(obs, self._state, greedy=self.greedy)
        return action


class CheckpointPolicy(ModelPolicy):
    """Greedy (argmax) policy from a checkpoint, with its LSTM state carried through the episode.

    name: ``"checkpoint:<path>"``. label: the encoder's honest description. env_config: training env config dict;
    nav_config: the same as a ``NavConfig`` for the real simulator (``None`` for the toy environment).
    """

    def __init__(self, path: str | Path, *, greedy: bool = True) -> None:
        data = read_checkpoint(path)
        # One observation at a time never profits from intra-op threads; on a busy machine extra OpenMP threads
        # make each step ~10x slower (measured), so inference uses one.
        torch.set_num_threads(1)
        self.path = str(path)
        self.name = f"checkpoint:{path}"
        try:
            check_architecture(data["model"], data["policy_state"], path)
            self.model = PolicyModel.from_metadata(data["model"])
            self.model.load_state_dict(data["policy_state"])
            self.env_kind = data["env"]["kind"]
            self.env_config = dict(data["env"]["config"])
        except (KeyError, TypeError, ValueError, RuntimeError, AttributeError, IndexError) as exc:  # damaged metadata
            text = str(exc)
            raise ValueError(text if text.startswith(f"{path}:") else
                             f"{path}: malformed MacroNav checkpoint ({type(exc).__name__}: {text})") from None
        self.model.eval()
        self.label = data.get("encoder_label", "")
        self.greedy = greedy
        self.metadata = {k: data.get(k) for k in ("env_steps", "updates", "validation")}
        self._state = None

    @property
    def nav_config(self):
        if self.env_kind != "nav":
            return None
        from macronav.envs import NavConfig

        return NavConfig.from_dict(self.env_config)

    def check_env(self, env: Any) -> None:
        """ValueError if ``env``'s config differs from training in a field that changes observations."""
        config = getattr(env, "config", None)
        if config is None or self.env_kind != "nav" or not hasattr(config, "to_dict"):
            return
        current = config.to_dict()
        diffs = [f"{k}: trained {self.env_config.get(k)!r}, env {current.get(k)!r}"
                 for k in OBSERVATION_FIELDS if k in current and k in self.env_config
                 and current[k] != self.env_config[k]]
        if diffs:
            raise ValueError(f"{self.name}: environment differs from training ({'; '.join(diffs)}); "
                             "build it from policy.nav_config")

    def reset(self, env: Any) -> None:
        self.check_env(env)
        super().reset(env)


def load_policy(path: str | Path) -> CheckpointPolicy:
    """The Policy-protocol object for ``macronav eval --policy checkpoint:PATH``."""
    return CheckpointPolicy(path)
