"""Recorded observations and an onnxruntime-versus-torch comparison (``macronav export --check``, the tests)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from macronav import seeds


def record_observations(nav_config: Any, steps: int, *, seed: int = 0, model: Any = None,
                        rng_actions: bool = True) -> list[list[dict[str, np.ndarray]]]:
    """Episodes of NavEnv observations with at least ``steps`` observations in all, on procedural maps of
    ``nav_config`` (small maps for speed are the caller's choice). Actions: uniformly random valid nodes
    (``rng_actions``) so the node sets vary, else greedy ``model`` actions. Returns a list of episodes."""
    from macronav.envs import NavEnv  # noqa: PLC0415

    env = NavEnv(nav_config)
    rng = np.random.default_rng(seed)
    episodes, total, episode = [], 0, 0
    while total < steps:
        obs, _ = env.reset(seed=seed + episode)
        run = [obs]
        done = False
        state = None
        while not done and total + len(run) < steps + 1:
            if rng_actions or model is None:
                action = int(rng.choice(np.flatnonzero(obs["action_mask"])))
            else:
                action, state = model.act(obs, state, greedy=True)
            obs, _, terminated, truncated, _ = env.step(action)
            done = terminated or truncated
            run.append(obs)
        episodes.append(run)
        total += len(run)
        episode += 1
    return episodes


def compare(model: Any, directory: str | Path, episodes: list[list[dict[str, np.ndarray]]]) -> dict[str, Any]:
    """Run torch (``model``) and onnxruntime (``directory``) side by side over each episode, the LSTM state carried
    across its steps; max |logit difference| over valid nodes and whether every greedy action agrees."""
    import torch  # noqa: PLC0415

    from macronav.deploy.export import model_fields  # noqa: PLC0415
    from macronav.deploy.runtime import OnnxDecider, masked_argmax  # noqa: PLC0415
    from macronav.rl.sac import obs_to_tensors  # noqa: PLC0415

    torch.set_num_threads(1)  # one observation at a time: extra threads only contend (CheckpointPolicy does the same)
    decider = OnnxDecider(directory)
    worst, equal, n, diffs = 0.0, True, 0, []
    for run in episodes:
        decider.reset()
        state = None
        for obs in run:
            fields = model_fields(model, list(obs))
            batch = obs_to_tensors({k: np.asarray(obs[k])[None, None] for k in fields})
            with torch.no_grad():
                logits_t, state = model(batch, state)
            ref = logits_t[0, 0].numpy()
            got = decider.logits(obs)
            mask = np.asarray(obs["node_mask"], bool)  # padding slots: meaningless logits, never chosen
            diff = float(np.max(np.abs(ref[mask] - got[mask])))
            diffs.append(diff)
            worst = max(worst, diff)
            equal &= masked_argmax(ref, obs["action_mask"]) == masked_argmax(got, obs["action_mask"])
            n += 1
    return {"steps": n, "max_abs_diff": worst, "actions_equal": bool(equal), "diffs": diffs}


def compare_on_env(checkpoint: str | Path, directory: str | Path, steps: int = 20) -> dict[str, Any]:
    """:func:`compare` on ``steps`` observations of the checkpoint's own environment (procedural maps)."""
    from macronav.rl.agent import CheckpointPolicy  # noqa: PLC0415

    policy = CheckpointPolicy(checkpoint)
    nav = policy.nav_config.replace(map_source="procedural", episodes=None, procedural_seed_offset=seeds.EVALUATION.start)
    return compare(policy.model, directory, record_observations(nav, steps))
