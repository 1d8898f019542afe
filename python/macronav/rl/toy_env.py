"""A tiny obstacle-free navigation environment with exactly the ``NavEnv`` observation contract.

It exists so the SAC machinery (replay, rollouts, checkpoints) can be tested in milliseconds without the C++ core or
the real simulator. It is *not* a benchmark: the world is an empty square, "frontiers" do not exist (utility 0), and
the context map only shows the explored disk around visited poses.

Observation (``K_max = num_candidates + 2``, node 0 = robot, 1..K candidates, K+1 goal when within ``local_radius``):
``context`` (1, S, S) float32 in [-1, 1], ``nodes`` (K_max, 7) float32, ``node_mask``, ``action_mask`` (K_max,) int8,
``adjacency`` (K_max, K_max) int8 (kNN, symmetric), ``robot_index`` int. Rewards follow docs/method.md §4 with
Euclidean distance standing in for the geodesic one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


@dataclass
class ToyNavConfig:
    """Knobs of :class:`ToyNavEnv` (metres).

    world_size: side of the square world. num_candidates: K. local_radius: sampling radius and goal-visibility
    radius. knn_k: graph degree. success_radius, max_steps: episode end. context_size: side of the context map.
    min_goal_distance: start-goal distance lower bound. reward_*: docs/method.md §4 weights. episode_seeds: a fixed
    list of reset seeds that ``reset(options={"episode_index": i})`` picks from (validation lists); ``None`` = any.
    """

    world_size: float = 16.0
    num_candidates: int = 8
    local_radius: float = 3.0
    knn_k: int = 4
    success_radius: float = 0.2
    max_steps: int = 24
    context_size: int = 16
    min_goal_distance: float = 4.0
    reward_goal: float = 20.0
    reward_step_weight: float = 1.0
    reward_progress_weight: float = 2.0
    episode_seeds: list[int] | None = None

    @property
    def max_nodes(self) -> int:
        return self.num_candidates + 2

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ToyNavConfig":
        return cls(**data)


class ToyNavEnv(gym.Env):
    """See the module docstring."""

    NODE_FEATURES = ("goal_dir_x", "goal_dir_y", "utility", "visited", "rel_x", "rel_y", "goal_distance")
    metadata = {"render_modes": []}

    def __init__(self, config: ToyNavConfig | None = None, render_mode: str | None = None) -> None:
        self.config = config or ToyNavConfig()
        c = self.config
        k_max = c.max_nodes
        s = c.context_size
        self.observation_space = spaces.Dict(
            {
                "context": spaces.Box(-1.0, 1.0, (1, s, s), np.float32),
                "goal": spaces.Box(-1.0, 1.0, (6,), np.float32),
                "nodes": spaces.Box(-np.inf, np.inf, (k_max, len(self.NODE_FEATURES)), np.float32),
                "node_mask": spaces.MultiBinary(k_max),
                "action_mask": spaces.MultiBinary(k_max),
                "adjacency": spaces.MultiBinary((k_max, k_max)),
                "robot_index": spaces.Discrete(k_max),
            }
        )
        self.action_space = spaces.Discrete(k_max)
        self._rng = np.random.default_rng(0)
        self._positions = np.zeros((k_max, 2))
        self._obs: dict[str, Any] | None = None

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        options = options or {}
        if "episode_index" in options:
            seeds = self.config.episode_seeds
            if seeds is None:
                raise ValueError("episode_index needs ToyNavConfig.episode_seeds")
            seed = int(seeds[int(options["episode_index"]) % len(seeds)])
        super().reset(seed=seed)
        self._rng = np.random.default_rng(seed)
        c = self.config
        while True:
            self._robot = self._rng.uniform(0.5, c.world_size - 0.5, 2)
            self._goal = self._rng.uniform(0.5, c.world_size - 0.5, 2)
            if np.linalg.norm(self._goal - self._robot) >= c.min_goal_distance:
                break
        self._visited = [self._robot.copy()]
        self._steps = 0
        self._path_length = 0.0
        self._optimal = float(np.linalg.norm(self._goal - self._robot))
        self._obs = self._observe()
        return self._obs, {"optimal_length": self._optimal}

    def step(self, action: int):
        if self._obs is None:
            raise RuntimeError("call reset() before step()")
        action = int(action)
        if not (0 <= action < self.config.max_nodes) or not self._obs["action_mask"][action]:
            raise ValueError(f"invalid action {action}: not a valid candidate node")
        c = self.config
        before = np.linalg.norm(self._goal - self._robot)
        target = self._positions[action]
        self._path_length += float(np.linalg.norm(target - self._robot))
        self._robot = target.copy()
        self._visited.append(self._robot.copy())
        self._steps += 1
        after = np.linalg.norm(self._goal - self._robot)
        success = bool(after <= c.success_radius)
        reward = -c.reward_step_weight + c.reward_progress_weight * (before - after) + c.reward_goal * success
        truncated = (not success) and self._steps >= c.max_steps
        self._obs = self._observe()
        info = {
            "path_length": self._path_length,
            "optimal_length": self._optimal,
            "is_success": success,
            "timings": {},
        }
        return self._obs, float(reward), success, truncated, info

    # ------------------------------------------------------------------ internals
    def _observe(self) -> dict[str, Any]:
        c = self.config
        k_max = c.max_nodes
        positions = np.zeros((k_max, 2))
        node_mask = np.zeros(k_max, np.int8)
        positions[0] = self._robot
        node_mask[0] = 1
        radius = c.local_radius * np.sqrt(self._rng.uniform(0.05, 1.0, c.num_candidates))
        angle = self._rng.uniform(0, 2 * np.pi, c.num_candidates)
        cand = self._robot + np.stack([radius * np.cos(angle), radius * np.sin(angle)], 1)
        inside = np.all((cand >= 0) & (cand <= c.world_size), axis=1)
        n = int(inside.sum())
        positions[1 : 1 + n] = cand[inside]
        node_mask[1 : 1 + n] = 1
        if np.linalg.norm(self._goal - self._robot) <= c.local_radius:
            positions[k_max - 1] = self._goal
            node_mask[k_max - 1] = 1
        action_mask = node_mask.copy()
        action_mask[0] = 0
        if not action_mask.any():  # never strand the robot: the goal direction, clipped to the world, is a node
            step = self._goal - self._robot
            positions[1] = self._robot + step * min(1.0, c.local_radius / max(np.linalg.norm(step), 1e-9))
            node_mask[1] = action_mask[1] = 1
        self._positions = positions
        valid = np.flatnonzero(node_mask)
        adjacency = np.zeros((k_max, k_max), np.int8)
        d = np.linalg.norm(positions[valid, None] - positions[None, valid], axis=-1)
        for row, i in enumerate(valid):
            for j in valid[np.argsort(d[row])[1 : c.knn_k + 1]]:
                adjacency[i, j] = adjacency[j, i] = 1
        to_goal = self._goal - positions
        dist = np.linalg.norm(to_goal, axis=1)
        direction = to_goal / np.maximum(dist, 1e-9)[:, None]
        visited = np.array(
            [min(np.linalg.norm(np.array(self._visited) - p, axis=1)) < 0.5 for p in positions], np.float32
        )
        nodes = np.zeros((k_max, len(self.NODE_FEATURES)), np.float32)
        nodes[:, 0:2] = direction
        nodes[:, 3] = visited
        nodes[:, 4:6] = (positions - self._robot) / c.local_radius
        nodes[:, 6] = np.clip(dist / c.world_size, 0, 1)
        nodes[node_mask == 0] = 0.0
        gap = float(np.linalg.norm(self._goal - self._robot))
        rel = (self._goal - self._robot) / (c.world_size / 2)
        goal = np.array([*np.clip(rel, -1, 1), *((self._goal - self._robot) / max(gap, 1e-9)),
                         min(gap / c.world_size, 1.0), 1.0], np.float32)
        return {
            "context": self._context(),
            "goal": goal,
            "nodes": nodes,
            "node_mask": node_mask,
            "action_mask": action_mask,
            "adjacency": adjacency,
            "robot_index": 0,
        }

    def _context(self) -> np.ndarray:
        c = self.config
        s = c.context_size
        centres = (np.arange(s) + 0.5) * c.world_size / s
        xx, yy = np.meshgrid(centres, centres)
        grid = np.zeros((s, s), np.float32)
        for p in self._visited:
            grid[(xx - p[0]) ** 2 + (yy - p[1]) ** 2 <= c.local_radius**2] = 1.0
        grid[[0, -1], :] = -1.0
        grid[:, [0, -1]] = -1.0
        return grid[None]


def random_success_rate(config: ToyNavConfig, episodes: int, seed: int = 0) -> float:
    """SR of the uniformly random policy on the first ``episodes`` of ``config.episode_seeds``: the baseline a
    training run on the toy environment must beat."""
    env, rng, wins = ToyNavEnv(config), np.random.default_rng(seed), []
    for i in range(episodes):
        obs, _ = env.reset(seed=config.episode_seeds[i])
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(obs["action_mask"]))))
            done = terminated or truncated
        wins.append(info["is_success"])
    return float(np.mean(wins))
