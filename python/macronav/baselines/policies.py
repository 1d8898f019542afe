"""Classical baselines on the NavEnv observation and environment API.

Every policy chooses among the nodes that ``obs["action_mask"]`` allows. Those that need more than the observation
read the environment's public state (``env.unwrapped.belief``, ``node_xy``, ``robot_xy``, ``goal_xy``); only the
oracle reads the ground truth.
"""

from __future__ import annotations

import zlib
from typing import Protocol, runtime_checkable

import numpy as np

from macronav import core


@runtime_checkable
class Policy(Protocol):
    """What the evaluation harness and the trainer call.

    - ``name``: short identifier used in tables and file names.
    - ``reset(env)``: called after ``env.reset()``, at the start of every episode.
    - ``act(obs, env) -> int``: the node index to drive to; must be allowed by ``obs["action_mask"]``.
    """

    name: str

    def reset(self, env) -> None: ...

    def act(self, obs: dict, env) -> int: ...


def _valid(obs: dict) -> np.ndarray:
    return np.flatnonzero(np.asarray(obs["action_mask"]))


def _pick_min(obs: dict, cost: np.ndarray) -> int:
    """The valid node of lowest cost (ties: lowest index; non-finite costs lose to finite ones)."""
    valid = _valid(obs)
    c = np.where(np.isfinite(cost[valid]), cost[valid], np.inf)
    if np.isinf(c).all():
        return int(valid[0])
    return int(valid[np.argmin(c)])


def _field_at(field: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Field values at the cells containing ``points`` (NaN rows -> inf)."""
    h, w = field.shape
    out = np.full(len(points), np.inf)
    ok = np.isfinite(points).all(axis=1)
    cols = np.clip(np.floor(points[ok, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.floor(points[ok, 1]).astype(int), 0, h - 1)
    out[ok] = field[rows, cols]
    return out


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


def coarsen_blocking(grid: np.ndarray, factor: int) -> np.ndarray:
    """int8 (ceil(H/f), ceil(W/f)): OCCUPIED where any cell of the f x f block is occupied, else UNKNOWN
    (traversable for ``unknown_is_free``). Blocks past the map edge count their missing cells as free."""
    h, w = grid.shape
    hp, wp = -(-h // factor) * factor, -(-w // factor) * factor
    occupied = np.zeros((hp, wp), dtype=bool)
    occupied[:h, :w] = grid >= 65
    blocked = occupied.reshape(hp // factor, factor, wp // factor, factor).any(axis=(1, 3))
    return np.where(blocked, np.int8(100), np.int8(-1)).astype(np.int8)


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
        self._occupied = -1
        self._field = None

    def cost_to_go(self, env, points: np.ndarray) -> np.ndarray:
        occupied = int(np.count_nonzero(env.belief >= 65))
        if self._field is None or occupied != self._occupied:
            self._field, self._field_factor = self._compute(env)
            self._occupied = occupied
        if self._field_factor == 1:
            return _field_at(self._field, points)
        return _coarse_lookup(self._field, self._field_factor, points)

    def _compute(self, env) -> tuple[np.ndarray, int]:
        f = self.coarsen
        if f > 1:
            coarse = core.geodesic_field(coarsen_blocking(env.belief, f), env.goal_xy / f, True, 0.0)
            if np.isfinite(_coarse_lookup(coarse, f, env.robot_xy[None, :])[0]):
                return coarse, f
        full = core.geodesic_field(env.belief, env.goal_xy, True, env.clearance_cells)
        if not np.isfinite(_field_at(full, env.robot_xy[None, :])[0]):
            full = core.geodesic_field(env.belief, env.goal_xy, True, 0.0)  # the robot sits in a tight spot
        return full, 1


def _coarse_lookup(coarse: np.ndarray, factor: int, points: np.ndarray) -> np.ndarray:
    """Cost-to-go (fine cells) of fine-grid points from a field on ``factor``-coarsened blocks: the best of the
    3 x 3 surrounding blocks, ``factor * (field + distance to the block centre)``, so a point in a blocked block
    (next to a wall) still gets a finite value through its free neighbours."""
    out = np.full(len(points), np.inf)
    ok = np.isfinite(points).all(axis=1)
    if not ok.any():
        return out
    p = points[ok] / factor
    base = np.floor(p).astype(int)
    h, w = coarse.shape
    best = np.full(len(p), np.inf)
    for dr in (-1, 0, 1):
        for dc in (-1, 0, 1):
            r = np.clip(base[:, 1] + dr, 0, h - 1)
            c = np.clip(base[:, 0] + dc, 0, w - 1)
            hop = np.hypot(c + 0.5 - p[:, 0], r + 0.5 - p[:, 1])
            best = np.minimum(best, coarse[r, c] + hop)
    out[ok] = best * factor
    return out


class OraclePolicy(_CostToGoPolicy):
    """Ground-truth cost-to-go: the SPL ceiling of this action space (candidates on the known free space)."""

    name = "oracle"
    loop_penalty = 0.0

    def cost_to_go(self, env, points: np.ndarray) -> np.ndarray:
        return _field_at(env.goal_field, points)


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
        if np.isfinite(_field_at(to_goal, env.robot_xy[None, :])[0]):
            return _pick_min(obs, step + _field_at(to_goal, nodes))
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
        return _pick_min(obs, step + _field_at(to_target, nodes))


POLICIES = {
    "greedy": GreedyPolicy,
    "optimistic": OptimisticPolicy,
    "frontier": FrontierPolicy,
    "random": RandomPolicy,
    "oracle": OraclePolicy,
}
