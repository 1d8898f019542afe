"""Classical baselines: policies that plan on the belief (or, the oracle, on the truth) instead of learning.

They implement the :class:`Policy` protocol of ``macronav.envs.episode`` (re-exported here). Trained and exported
policies are loaded by name through ``macronav.evaluation.policies.resolve_policy``.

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
    """A baseline by name: greedy, optimistic, frontier, random or oracle (ValueError for anything else)."""
    try:
        cls = POLICIES[name]
    except KeyError:
        raise ValueError(f"unknown baseline {name!r}; choose one of {sorted(POLICIES)} (trained policies: "
                         "macronav.evaluation.policies.resolve_policy)") from None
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
