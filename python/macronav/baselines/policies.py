"""Classical baselines on the NavEnv observation and environment API.

Every policy chooses among the nodes that ``obs["action_mask"]`` allows. Those that need more than the observation
read the environment's public state (``env.unwrapped.belief``, ``node_xy``, ``robot_xy``, ``goal_xy``); only the
oracle reads the ground truth.
"""

from __future__ import annotations

import zlib

import numpy as np

from macronav import core
from macronav.envs.episode import Policy  # noqa: F401  (the protocol, re-exported)
from macronav.envs.observation import OptimisticCostToGo, field_at


def _valid(obs: dict) -> np.ndarray:
    return np.flatnonzero(np.asarray(obs["action_mask"]))


def _pick_min(obs: dict, cost: np.ndarray) -> int:
    """The valid node of lowest cost (ties: lowest index; non-finite costs lose to finite ones)."""
    valid = _valid(obs)
    c = np.where(np.isfinite(cost[valid]), cost[valid], np.inf)
    if np.isinf(c).all():
        return int(valid[0])
    return int(valid[np.argmin(c)])


def _step_lengths(env) -> np.ndarray:
    """Straight-line length from the robot to every node slot, cells (inf in padding)."""
    d = np.hypot(*(env.node_xy - env.robot_xy[None, :]).T)
    return np.where(np.isfinite(d), d, np.inf)


class GreedyPolicy:
    """The candidate closest to the goal in straight-line distance."""

    name = "greedy"

    def reset(self, env) -> None:
        pass

    def act(self, obs: dict, env) -> int:
        env = env.unwrapped
        return _pick_min(obs, np.hypot(*(env.node_xy - env.goal_xy[None, :]).T))


class RandomPolicy:
    """A uniformly random valid node; reseeded per episode from the episode id, so evaluation is deterministic."""

    name = "random"

    def __init__(self, seed: int = 0):
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def reset(self, env) -> None:
        episode_id = env.unwrapped.episode.episode_id
        self.rng = np.random.default_rng([self.seed, zlib.crc32(episode_id.encode())])

    def act(self, obs: dict, env) -> int:
        return int(self.rng.choice(_valid(obs)))


class _CostToGoPolicy:
    """Picks the node minimising ``|robot - node| + h(node)`` for a cost-to-go field ``h`` (cells).

    A revisit penalty breaks the loops that a stale field could otherwise cause: each time the robot returns within
    ``loop_radius`` of a pose it already chose from, nodes there get more expensive.
    """

    name = "cost-to-go"
    loop_penalty = 2.0  # cells per earlier visit
    tie_tolerance = 0.5  # cells: costs this close to the best count as ties

    def reset(self, env) -> None:
        self._history: list[np.ndarray] = []

    def cost_to_go(self, env, points: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        """h at each point (cells; inf where unreachable or NaN)."""
        raise NotImplementedError

    def act(self, obs: dict, env) -> int:
        env = env.unwrapped
        nodes = env.node_xy
        if obs["action_mask"][-1]:  # the goal is visible and in reach
            return len(nodes) - 1
        h = self.cost_to_go(env, nodes)
        cost = _step_lengths(env) + h
        if self._history:
            past = np.asarray(self._history)
            ok = np.isfinite(nodes).all(axis=1)
            near = np.zeros(len(nodes))
            d2 = ((nodes[ok, None, :] - past[None, :, :]) ** 2).sum(axis=2)
            near[ok] = (d2 <= (0.5 * env.config.local_radius_m / env.resolution) ** 2).sum(axis=1)
            cost = cost + self.loop_penalty * near
        self._history.append(env.robot_xy)
        # Nodes on one shortest path tie on d + h; of those, the one furthest along it saves steps.
        valid = _valid(obs)
        c = np.where(np.isfinite(cost[valid]), cost[valid], np.inf)
        if np.isinf(c).all():
            return int(valid[0])
        near_best = valid[c <= c.min() + self.tie_tolerance]
        return int(near_best[np.argmin(h[near_best])])


class OptimisticPolicy(_CostToGoPolicy):
    """The classical planner: a geodesic field to the goal on the belief with unknown treated as free, and picks
    the candidate minimising path-to-node + optimistic cost-to-go (planning under the free-space assumption, as
    D* Lite / FAR-style planners do).

    ``coarsen`` > 1 plans on blocks of ``coarsen`` x ``coarsen`` cells (a block is blocked when any cell in it is
    occupied, which also keeps a margin of up to a block from walls), for speed on large maps; where that blocks
    the goal or the robot it falls back to the full-resolution field with robot clearance. The field is reused
    while no new occupied cell appears (only obstacles change a field that treats unknown as free)."""

    name = "optimistic"

    def __init__(self, coarsen: int = 2):
        if coarsen < 1:
            raise ValueError(f"coarsen must be >= 1, got {coarsen}")
        self.coarsen = coarsen

    def reset(self, env) -> None:
        super().reset(env)
        self._cost = OptimisticCostToGo(self.coarsen)

    def cost_to_go(self, env, points: np.ndarray) -> np.ndarray:
        return self._cost(env.belief, env.goal_xy, env.robot_xy, env.clearance_cells, points)


class OraclePolicy(_CostToGoPolicy):
    """Ground-truth cost-to-go: the SPL ceiling of this action space (candidates on the known free space)."""

    name = "oracle"
    loop_penalty = 0.0

    def cost_to_go(self, env, points: np.ndarray) -> np.ndarray:
        return field_at(env.goal_field, points)


class FrontierPolicy:
    """Goal-biased frontier exploration. Once the goal is reachable through known free space it follows that path;
    until then it heads for the frontier cell ``f`` minimising the known-free geodesic distance robot -> f plus
    ``goal_weight`` x the straight-line distance f -> goal, through the candidate that is closest to ``f`` along
    known free space. Takes the goal as soon as it is a node."""

    name = "frontier"
    goal_weight = 1.0
    # A frontier the robot reached without clearing it (unknown cells hidden behind a wall corner) is dropped:
    # frontier cells this close to an earlier target that the robot got this close to are ignored.
    exhausted_radius_m = 1.0

    def reset(self, env) -> None:
        self._target: np.ndarray | None = None
        self._exhausted: list[np.ndarray] = []

    def act(self, obs: dict, env) -> int:
        env = env.unwrapped
        nodes = env.node_xy
        if obs["action_mask"][-1]:
            return len(nodes) - 1
        belief = env.belief
        step = _step_lengths(env)
        to_goal = core.geodesic_field(belief, env.goal_xy, False, 0.0)
        if np.isfinite(field_at(to_goal, env.robot_xy[None, :])[0]):
            return _pick_min(obs, step + field_at(to_goal, nodes))
        radius = self.exhausted_radius_m / env.resolution
        if self._target is not None and np.hypot(*(env.robot_xy - self._target)) <= radius:
            self._exhausted.append(self._target)
        rows, cols = np.divmod(np.flatnonzero(env.frontier), env.frontier.shape[1])
        if self._exhausted and rows.size:
            pts = np.column_stack([cols + 0.5, rows + 0.5])
            done = np.asarray(self._exhausted)
            keep = (((pts[:, None, :] - done[None, :, :]) ** 2).sum(axis=2) > radius**2).all(axis=1)
            rows, cols = rows[keep], cols[keep]
        from_robot = core.geodesic_field(belief, env.robot_xy, False, 0.0)
        reach = from_robot[rows, cols]
        cells = np.column_stack([cols + 0.5, rows + 0.5])
        score = reach + self.goal_weight * np.hypot(*(cells - env.goal_xy[None, :]).T)
        if rows.size == 0 or not np.isfinite(score).any():  # nothing left to explore: fall back to greedy
            return _pick_min(obs, np.hypot(*(nodes - env.goal_xy[None, :]).T))
        target = cells[np.argmin(np.where(np.isfinite(score), score, np.inf))]
        self._target = target
        to_target = core.geodesic_field(belief, target, False, 0.0)
        return _pick_min(obs, step + field_at(to_target, nodes))


POLICIES = {
    "greedy": GreedyPolicy,
    "optimistic": OptimisticPolicy,
    "frontier": FrontierPolicy,
    "random": RandomPolicy,
    "oracle": OraclePolicy,
}
