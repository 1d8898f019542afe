"""What acts in an environment, and the one episode loop.

- :class:`Policy`: the protocol every decision maker implements, classical baselines (``macronav.baselines``),
  trained checkpoints (``macronav.rl.agent``) and exported ONNX policies (``macronav.deploy``) alike.
- :func:`run_episode`: reset, then act and step until the episode ends, for evaluation, the demo and training
  validation.
- :class:`EpisodeResult` and :func:`spl_term`: what one episode contributes to SR and SPL (docs/method.md §9);
  ``macronav.evaluation.metrics`` aggregates them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Protocol, runtime_checkable


@runtime_checkable
class Policy(Protocol):
    """What the evaluation harness, the demo and training validation call.

    - ``name``: short identifier used in tables and file names.
    - ``reset(env)``: called after ``env.reset()``, at the start of every episode.
    - ``act(obs, env) -> int``: the node index to drive to; must be allowed by ``obs["action_mask"]``.
    """

    name: str

    def reset(self, env) -> None: ...

    def act(self, obs: dict, env) -> int: ...


def spl_term(success: bool, optimal_length: float, path_length: float) -> float:
    """``S · L / max(P, L)`` for one episode.

    Raises ValueError when ``L`` is not a positive finite number or ``P`` is negative / NaN, since an
    unknown optimal length would silently zero the metric.
    """
    if not (math.isfinite(optimal_length) and optimal_length > 0):
        raise ValueError(f"optimal_length must be positive and finite, got {optimal_length!r}")
    if not (path_length >= 0):  # rejects NaN
        raise ValueError(f"path_length must be >= 0, got {path_length!r}")
    if not success:
        return 0.0
    return optimal_length / max(path_length, optimal_length)


@dataclass(frozen=True)
class EpisodeResult:
    """What one evaluated episode contributes to the metrics (lengths in metres)."""

    episode_id: str
    level: str | None
    success: bool
    path_length: float
    optimal_length: float
    steps: int

    @property
    def spl(self) -> float:
        return spl_term(self.success, self.optimal_length, self.path_length)


def run_episode(
    env,
    policy: Policy,
    *,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    on_step: Callable[[Any], None] | None = None,
) -> tuple[EpisodeResult, float]:
    """Plays one episode: ``env.reset(seed=seed, options=options)``, ``policy.reset(env)``, then
    ``env.step(policy.act(obs, env))`` until the episode terminates or is truncated. ``on_step(env)`` runs after the
    reset and after every step (frames, logs). Returns the result, read from the final ``info``, and the
    undiscounted return."""
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(env)
    if on_step is not None:
        on_step(env)
    total, steps, terminated, truncated = 0.0, 0, False, False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, env))
        total += float(reward)
        steps += 1
        if on_step is not None:
            on_step(env)
    result = EpisodeResult(
        episode_id=str(info.get("episode_id", "")),
        level=info.get("level"),
        success=bool(info.get("is_success", terminated)),
        path_length=float(info["path_length"]),
        optimal_length=float(info["optimal_length"]),
        steps=steps,
    )
    return result, total
