"""Policies by name, for the command line and the evaluation: the one place that knows every kind of policy.

It sits above every package that provides one, so that none of them imports upward: the classical baselines
(``macronav.baselines``), trained checkpoints (``macronav.rl.agent``) and exported ONNX policies
(``macronav.deploy.policy``).
"""

from __future__ import annotations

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
