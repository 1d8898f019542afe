"""Policies by name, for the command line and the evaluation: the one place that knows every kind of policy.

It sits above every package that provides one, so that none of them imports upward: the classical baselines
(``macronav.baselines``), trained checkpoints (``macronav.rl.agent``) and exported ONNX policies
(``macronav.deploy.policy``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from macronav.envs.episode import Policy


def resolve_policy(name: str, **kwargs) -> Policy:
    """A baseline by name (greedy, optimistic, frontier, random, oracle), ``checkpoint:PATH`` for a trained policy
    (``macronav.rl.agent.load_policy``), or ``onnx:DIR`` for a policy exported by ``macronav export``."""
    if name.startswith("checkpoint:"):
        from macronav.rl.agent import load_policy  # noqa: PLC0415  (torch only when asked for)

        return load_policy(name.split(":", 1)[1], **kwargs)
    if name.startswith("onnx:"):
        from macronav.deploy.policy import load_policy as load_onnx  # noqa: PLC0415  (onnxruntime, no torch)

        return load_onnx(name.split(":", 1)[1], **kwargs)
    from macronav.baselines import POLICIES, make_policy  # noqa: PLC0415

    if name not in POLICIES:
        raise ValueError(f"unknown policy {name!r}; choose one of {sorted(POLICIES)}, checkpoint:PATH or onnx:DIR")
    return make_policy(name, **kwargs)


def blank_map_fields(obs: dict[str, Any]) -> dict[str, np.ndarray]:
    """The observation fields that blank ``obs``'s map: its context image all unknown (zeros). The one definition of
    a blanked map, shared by ``macronav diagnose`` (its probe and its blanked re-runs) and :class:`BlankMapPolicy`."""
    return {"context": np.zeros_like(obs["context"])}


class BlankMapPolicy:
    """``policy`` with its context map all unknown (zeros) at every decision, the goal token and the nodes unchanged:
    the ``blank`` probe of ``macronav diagnose`` played through whole episodes (``macronav eval --blank-map``), so
    that what the map is worth can be paired episode by episode over a full list."""

    def __init__(self, policy: Policy) -> None:
        model = getattr(policy, "model", None)
        if model is None or not getattr(model, "uses_context", False):
            raise ValueError(f"--blank-map: {getattr(policy, 'name', policy)!r} reads no context map (only a "
                             "checkpoint:PATH policy with a context encoder does)")
        self.policy = policy
        self.name = f"{policy.name} (map blanked)"

    def __getattr__(self, name: str) -> Any:  # nav_config, check_env, label, ...: the wrapped policy's
        if name == "policy":
            raise AttributeError(name)
        return getattr(self.policy, name)

    def reset(self, env: Any) -> None:
        self.policy.reset(env)

    def act(self, obs: dict[str, Any], env: Any = None) -> int:
        return self.policy.act({**obs, **blank_map_fields(obs)}, env)
