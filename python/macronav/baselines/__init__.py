"""Classical baselines and the policy protocol shared with the learned policy.

    policy = make_policy("optimistic")
    obs, info = env.reset(seed=0); policy.reset(env)
    obs, reward, terminated, truncated, info = env.step(policy.act(obs, env))
"""

from __future__ import annotations

from macronav.baselines.policies import (
    POLICIES,
    FrontierPolicy,
    GreedyPolicy,
    OptimisticPolicy,
    OraclePolicy,
    Policy,
    RandomPolicy,
)


def make_policy(name: str, **kwargs) -> Policy:
    """A baseline by name (greedy, optimistic, frontier, random, oracle), or ``checkpoint:PATH`` for a trained
    policy loaded with ``macronav.rl.agent.load_policy``, or ``onnx:DIR`` for a policy exported by
    ``macronav export`` (``macronav.deploy.policy``)."""
    if name.startswith("checkpoint:"):
        from macronav.rl.agent import load_policy  # noqa: PLC0415  (torch only when asked for)

        return load_policy(name.split(":", 1)[1], **kwargs)
    if name.startswith("onnx:"):
        from macronav.deploy.policy import load_policy as load_onnx  # noqa: PLC0415  (onnxruntime, no torch)

        return load_onnx(name.split(":", 1)[1], **kwargs)
    try:
        cls = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown policy {name!r}; choose one of {sorted(POLICIES)}, "
                         "checkpoint:PATH or onnx:DIR") from None
    return cls(**kwargs)


__all__ = [
    "POLICIES",
    "FrontierPolicy",
    "GreedyPolicy",
    "OptimisticPolicy",
    "OraclePolicy",
    "Policy",
    "RandomPolicy",
    "make_policy",
]
