"""Replay buffer of whole episodes, sampled as fixed-length windows for the recurrent (LSTM) networks.

Storage is a ring of *entries*. An episode of ``T`` transitions occupies ``T + 1`` consecutive entries: entry ``t``
holds observation ``o_t`` and, for ``t < T``, the transition ``(a_t, r_t, terminated_t)`` taken from it; the last
entry holds the final observation (needed to bootstrap a time-out) and ``action = -1``. The oldest entries are
overwritten first, so an entry whose episode id and step number still match is intact.

A sample is a window of ``W = burn_in + seq_len + horizon`` entries starting ``b <= burn_in`` steps before a uniformly
drawn transition (fewer when the episode starts, or its start was overwritten, closer than that). The LSTM is unrolled
from zeros over the whole window; the first ``b`` steps only warm its state up (burn-in), the next ``seq_len``
transitions carry the loss (``loss_mask``), and every transition's next observation is the following entry. The last
``horizon - 1`` transitions only feed the n-step targets of the loss transitions (``horizon = n``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from macronav._atomic import atomic_write

# Observation fields and their storage dtypes. Contexts are stored as float16 (halves memory, error < 1e-3 on [-1, 1]).
OBS_DTYPES: dict[str, Any] = {
    "context": np.float16,
    "context_tokens": np.float16,  # (N, C) tokens of a frozen encoder, stored instead of the context
    "goal": np.float32,
    "nodes": np.float32,
    "node_mask": np.bool_,
    "action_mask": np.bool_,
    "adjacency": np.bool_,
    "robot_index": np.int16,
    "privileged": np.float32,  # ground-truth node features for an asymmetric critic (NavConfig.privileged_features)
}


class SequenceReplay:
    """Ring buffer of episode entries; see the module docstring.

    capacity: number of entries (observations). obs_shapes: per-field shape of one observation (``context`` may be
    omitted when the policy has no context encoder; it is then neither stored nor returned).
    """

    def __init__(self, capacity: int, obs_shapes: dict[str, tuple[int, ...]], seed: int = 0) -> None:
        if capacity < 2:
            raise ValueError(f"capacity must be >= 2, got {capacity}")
        unknown = set(obs_shapes) - set(OBS_DTYPES)
        if unknown:
            raise ValueError(f"unknown observation fields {sorted(unknown)}")
        self.capacity = int(capacity)
        self.obs_shapes = {k: tuple(v) for k, v in obs_shapes.items()}
        self.obs = {k: np.zeros((capacity, *shape), OBS_DTYPES[k]) for k, shape in self.obs_shapes.items()}
        self.action = np.full(capacity, -1, np.int64)
        self.reward = np.zeros(capacity, np.float32)
        self.terminated = np.zeros(capacity, np.bool_)
        self.episode_id = np.full(capacity, -1, np.int64)
        self.step = np.zeros(capacity, np.int64)
        self.cursor = 0  # next entry to write
        self.next_episode_id = 0
        self.total_transitions = 0  # ever added
        self.rng = np.random.default_rng(seed)

    # ------------------------------------------------------------------ writing
    def add_episode(
        self, observations: dict[str, np.ndarray], actions: np.ndarray, rewards: np.ndarray, terminated: bool
    ) -> int:
        """Append one episode and return its id.

        observations: field -> (T+1, ...) array, the observations ``o_0..o_T``; actions, rewards: (T,);
        terminated: whether ``o_T`` is a true terminal (success). A time-out passes ``False`` so it bootstraps.
        """
        actions = np.asarray(actions, np.int64)
        rewards = np.asarray(rewards, np.float32)
        steps = len(actions)
        if steps < 1 or rewards.shape != (steps,):
            raise ValueError(f"need T >= 1 actions and T rewards, got {actions.shape} and {rewards.shape}")
        if steps + 1 > self.capacity:
            raise ValueError(f"episode of {steps} steps does not fit a buffer of {self.capacity} entries")
        if np.any(actions < 0):
            raise ValueError("actions must be >= 0")
        for key in self.obs_shapes:
            if key not in observations:
                raise ValueError(f"observations lack field {key!r}")
            shape = np.shape(observations[key])
            if shape != (steps + 1, *self.obs_shapes[key]):
                raise ValueError(f"observations[{key!r}] has shape {shape}, expected {(steps + 1, *self.obs_shapes[key])}")
        idx = (self.cursor + np.arange(steps + 1)) % self.capacity
        for key in self.obs_shapes:
            self.obs[key][idx] = observations[key]
        self.action[idx[:-1]] = actions
        self.action[idx[-1]] = -1
        self.reward[idx[:-1]] = rewards
        self.reward[idx[-1]] = 0.0
        self.terminated[idx] = False
        self.terminated[idx[-2]] = bool(terminated)
        episode = self.next_episode_id
        self.episode_id[idx] = episode
        self.step[idx] = np.arange(steps + 1)
        self.cursor = int((idx[-1] + 1) % self.capacity)
        self.next_episode_id += 1
        self.total_transitions += steps
        return episode

    # ------------------------------------------------------------------ reading
    def __len__(self) -> int:
        """Number of stored transitions that can be sampled."""
        return int(np.count_nonzero(self.action >= 0))

    def sample(self, batch_size: int, seq_len: int, burn_in: int, horizon: int = 1) -> dict[str, Any]:
        """A batch of windows.

        Returns ``obs``: field -> (B, W, ...) with ``W = burn_in + seq_len + horizon``; ``action``, ``reward``,
        ``terminated``, ``valid``, ``loss_mask``: (B, W-1) for the transition leaving each entry (``valid``: the
        transition and its next observation exist; ``loss_mask``: valid and inside the loss part); plus
        ``episode_id``, ``step`` (B, W) for checks (``-1`` episode id on entries outside the sampled episode).
        """
        if seq_len < 1 or burn_in < 0 or horizon < 1:
            raise ValueError(f"need seq_len >= 1, burn_in >= 0 and horizon >= 1, got {seq_len}, {burn_in}, {horizon}")
        candidates = np.flatnonzero(self.action >= 0)
        if len(candidates) == 0:
            raise ValueError("the replay buffer is empty")
        chosen = self.rng.choice(candidates, size=batch_size, replace=True)
        width = burn_in + seq_len + horizon
        cap = self.capacity
        episodes = self.episode_id[chosen]
        steps = self.step[chosen]
        # How far back the window may start: burn_in, the episode start, or the oldest entry still intact.
        back_offsets = np.arange(burn_in, 0, -1)  # burn_in, ..., 1
        back_idx = (chosen[:, None] - back_offsets[None, :]) % cap
        intact_back = (self.episode_id[back_idx] == episodes[:, None]) & (
            self.step[back_idx] == steps[:, None] - back_offsets[None, :]
        )
        # count the intact offsets 1, 2, ... going back, stopping at the first broken one
        back = np.cumprod(intact_back[:, ::-1], axis=1).sum(axis=1).astype(np.int64)
        start = chosen - back
        idx = (start[:, None] + np.arange(width)[None, :]) % cap
        in_episode = (self.episode_id[idx] == episodes[:, None]) & (
            self.step[idx] == (steps - back)[:, None] + np.arange(width)[None, :]
        )
        has_action = self.action[idx[:, :-1]] >= 0
        valid = in_episode[:, :-1] & in_episode[:, 1:] & has_action
        offsets = np.arange(width - 1)[None, :]
        loss_mask = valid & (offsets >= back[:, None]) & (offsets < back[:, None] + seq_len)
        obs = {k: v[idx] for k, v in self.obs.items()}
        # Entries outside the episode: no nodes, no actions (the networks treat them as padding).
        for key in ("node_mask", "action_mask", "adjacency"):
            if key in obs:
                obs[key] = obs[key] & in_episode.reshape(in_episode.shape + (1,) * (obs[key].ndim - 2))
        return {
            "obs": obs,
            "action": np.where(valid, self.action[idx[:, :-1]], 0),
            "reward": np.where(valid, self.reward[idx[:, :-1]], 0.0).astype(np.float32),
            "terminated": self.terminated[idx[:, :-1]] & valid,
            "valid": valid,
            "loss_mask": loss_mask,
            "burn_in": back,
            "episode_id": np.where(in_episode, self.episode_id[idx], -1),
            "step": self.step[idx],
        }

    # ------------------------------------------------------------------ persistence
    def state_arrays(self) -> dict[str, np.ndarray]:
        arrays = {f"obs_{k}": v for k, v in self.obs.items()}
        arrays.update(
            action=self.action,
            reward=self.reward,
            terminated=self.terminated,
            episode_id=self.episode_id,
            step=self.step,
            counters=np.array([self.cursor, self.next_episode_id, self.total_transitions, self.capacity], np.int64),
        )
        return arrays

    def save(self, path: str | Path, token: str = "") -> None:
        """Write the whole buffer atomically (``path`` ends in ``.npz``), compressed (contexts are mostly constant).
        ``token`` identifies the training state saved with it."""
        path = Path(path)
        with atomic_write(path) as f:
            np.savez_compressed(f, token=np.array(token), **self.state_arrays())

    def load(self, path: str | Path, expect_token: str | None = None) -> None:
        """Restore a buffer written by :meth:`save`; shapes and capacity must match this one, and its token must
        equal ``expect_token`` when one is given (ValueError otherwise)."""
        with np.load(path, allow_pickle=False) as data:
            if expect_token is not None:
                token = str(data["token"]) if "token" in data else ""
                if token != expect_token:
                    raise ValueError(f"{path} was not written with this training state (token {token!r}, the state "
                                     f"expects {expect_token!r}); remove it to resume with an empty buffer")
            cursor, next_id, total, capacity = (int(x) for x in data["counters"])
            if capacity != self.capacity:
                raise ValueError(f"{path}: replay capacity {capacity} != configured {self.capacity}")
            for key in self.obs:
                stored = data[f"obs_{key}"]
                if stored.shape != self.obs[key].shape:
                    raise ValueError(f"{path}: field {key} has shape {stored.shape}, expected {self.obs[key].shape}")
                self.obs[key][...] = stored
            for key in ("action", "reward", "terminated", "episode_id", "step"):
                getattr(self, key)[...] = data[key]
        self.cursor, self.next_episode_id, self.total_transitions = cursor, next_id, total
