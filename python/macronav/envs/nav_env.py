"""The MacroNav navigation episode (docs/method.md §4) as a Gymnasium environment.

At every decision step the robot drives the shortest known-free path to the chosen node, scanning along the way;
then the belief, frontiers, candidates, kNN graph, utilities and context map are recomputed for the next choice.
All map work happens in ``macronav.core``; this module glues it together and keeps the bookkeeping.
"""

from __future__ import annotations

import math
import time
import weakref
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from macronav import core
from macronav.envs.config import GOAL_FEATURES, NODE_FEATURE_SETS, PAPER_NODE_FEATURES, PRIVILEGED_FEATURES, NavConfig
from macronav.envs.observation import NodeSet, ObservationBuilder, VisitedMask, cost_to_go_features, field_at
from macronav.envs.sources import (
    DungeonSource,
    EpisodeListSource,
    EpisodeSetup,
    ProceduralSource,
    cell_value,
    clearance_cells,
    custom_setup,
    difficulty_level,
)

UNKNOWN = -1


def _polyline_length(path: np.ndarray) -> float:
    """Length of the (m, 2) polyline ``path`` in its units (0 for one vertex)."""
    if len(path) == 2:  # the common straight drive, without the array machinery (same float operations)
        (x0, y0), (x1, y1) = path.tolist()
        dx, dy = x1 - x0, y1 - y0
        return math.sqrt(dx * dx + dy * dy)
    if len(path) < 2:
        return 0.0
    seg = np.diff(path, axis=0)
    return float(np.sqrt((seg**2).sum(axis=1)).sum())


class NodeActionSpace(spaces.Discrete):
    """``Discrete(K_max)`` whose ``sample()`` without a mask draws among the currently valid nodes.

    A plain ``Discrete.sample()`` would often pick padding or the robot, which ``step`` rejects; random rollouts
    (and gymnasium's ``check_env``) want a valid node. An explicit ``mask`` behaves as in ``Discrete``.
    """

    def __init__(self, n: int, env: "NavEnv | None" = None, seed: int | None = None):
        super().__init__(n, seed=seed)
        self._env_ref = weakref.ref(env) if env is not None else None

    def sample(self, mask: np.ndarray | None = None, probability: np.ndarray | None = None) -> np.int64:
        if mask is None and probability is None and self._env_ref is not None:
            env = self._env_ref()
            current = None if env is None else env._action_mask
            if current is not None and current.any():
                mask = current.astype(np.int8)
        return super().sample(mask=mask, probability=probability)

    def __getstate__(self):  # weak references do not pickle (vector envs, Ray send spaces between processes)
        state = dict(self.__dict__)
        state["_env_ref"] = None
        return state


class NavEnv(gym.Env):
    """Navigation among sampled waypoints toward a goal in an initially unknown map.

    Observation (``spaces.Dict``), with ``K_max = K + 2`` node slots (0 robot, 1..K candidates, K+1 goal):

    - ``context``: float32 (1, S, S) in [-1, 1], the belief in a ``context_window_m`` square centred on the robot,
      area-resampled to S x S (free +1, unknown 0, occupied -1; outside the map counts as unknown). Image rows run
      along +y, columns along +x.
    - ``goal``: float32 (6,), the goal token named by ``GOAL_FEATURES``: its position in the context frame (clipped
      to the window border when outside), the unit direction, the clipped distance and an in-window flag.
    - ``nodes``: float32 (K_max, F), features named by :attr:`node_features` (zeros in padding slots).
    - ``node_mask``: int8 (K_max,), 1 where a node exists (robot included).
    - ``action_mask``: int8 (K_max,), 1 where the node may be chosen (candidates, and the goal when visible).
    - ``adjacency``: int8 (K_max, K_max), symmetric, the line-of-sight kNN edges on the belief.
    - ``robot_index``: always 0.

    Action: a node index; one that ``action_mask`` forbids raises ``ValueError``. If no candidate survives (the robot
    is boxed in by what it knows), the robot node becomes the only valid action: stay and scan again.

    ``terminated`` is True only on success (ending a step within ``success_radius_m`` of the goal); ``truncated`` is
    True at ``max_steps`` without success. A success on the last step is a success.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    NODE_FEATURES: tuple[str, ...] = PAPER_NODE_FEATURES  # the default ("paper") feature set; see node_features

    def __init__(self, config: NavConfig | None = None, render_mode: str | None = None):
        self.config = config if config is not None else NavConfig()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.render_mode = render_mode
        cfg = self.config
        k_max = cfg.max_nodes
        f = len(self.node_features)
        s = cfg.context_size
        self.observation_space = spaces.Dict(
            {
                "context": spaces.Box(-1.0, 1.0, shape=(1, s, s), dtype=np.float32),
                "goal": spaces.Box(-1.0, 1.0, shape=(len(GOAL_FEATURES),), dtype=np.float32),
                "nodes": spaces.Box(-1.0, 1.0, shape=(k_max, f), dtype=np.float32),
                "node_mask": spaces.MultiBinary(k_max),
                "action_mask": spaces.MultiBinary(k_max),
                "adjacency": spaces.MultiBinary((k_max, k_max)),
                "robot_index": spaces.Discrete(k_max),
                **({"privileged": spaces.Box(-1.0, 1.0, shape=(k_max, len(PRIVILEGED_FEATURES)), dtype=np.float32)}
                   if cfg.privileged_features else {}),
            }
        )
        self.action_space = NodeActionSpace(k_max, env=self)
        if cfg.map_source == "procedural":
            self._source: Any = ProceduralSource(cfg)
        elif cfg.map_source == "dungeon":
            self._source = DungeonSource(cfg)
        else:
            self._source = EpisodeListSource(cfg)
        self._next_index = 0
        self._action_mask: np.ndarray | None = None
        self._setup: EpisodeSetup | None = None
        self._done = True

    # ------------------------------------------------------------------ public read-only state (for baselines)
    @property
    def truth(self) -> np.ndarray:
        """Ground truth int8 (H, W) of the current episode (privileged: oracle baselines and rendering only)."""
        return self._setup.truth

    @property
    def belief(self) -> np.ndarray:
        """The robot's belief int8 (H, W) (do not modify)."""
        return self._belief

    @property
    def goal_field(self) -> np.ndarray:
        """float32 (H, W): ground-truth geodesic distance to the goal in cells, with robot clearance (privileged)."""
        return self._goal_field

    @property
    def frontier(self) -> np.ndarray:
        """bool (H, W): frontier cells of the belief (known free with an unknown 8-neighbour; do not modify)."""
        return self._frontier

    @property
    def resolution(self) -> float:
        return self._res

    @property
    def robot_xy(self) -> np.ndarray:
        """Robot position (x, y), cells."""
        return self._robot.copy()

    @property
    def goal_xy(self) -> np.ndarray:
        return self._setup.goal.copy()

    @property
    def node_xy(self) -> np.ndarray:
        """float64 (K_max, 2) node positions in cells (NaN in padding slots)."""
        return self._node_xy.copy()

    @property
    def nodes(self) -> NodeSet:
        """The current decision's nodes: positions, utilities, graph, action mask (read-only snapshot)."""
        return self._nodes

    @property
    def node_features(self) -> tuple[str, ...]:
        """Names of the ``nodes`` observation columns for this config's feature set."""
        return NODE_FEATURE_SETS[self.config.node_features]

    @property
    def trajectory(self) -> np.ndarray:
        """float64 (n, 2): the vertices of the driven path, start first."""
        return self._traj[: self._n_traj].copy()

    @property
    def episode(self) -> EpisodeSetup:
        return self._setup

    @property
    def clearance_cells(self) -> float:
        """Minimum distance_to_obstacle (cells, centre to centre) of robot poses: robot radius + half a cell."""
        return clearance_cells(self.config.robot_radius_m, self._res)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Starts an episode. ``seed`` seeds the candidate sampling and picks the episode: the procedural map
        ``procedural_seed_offset + seed``, dungeon map ``seed % n``, or, for episode lists, restarts the cycle at
        ``seed % n``. ``options``:

        - ``episode_index``: the episode of the list to run (episode lists);
        - ``episode_seed``: the procedural / dungeon episode, independent of the sampling seed;
        - ``grid`` (int8 (H, W) ground truth), ``start``, ``goal`` ((x, y) cells), optional ``resolution``,
          ``episode_id``, ``level``: a custom world, whatever the configured source.
        """
        super().reset(seed=seed)
        options = options or {}
        cfg = self.config
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        if "grid" in options:
            setup = custom_setup(options, cfg.resolution)
        elif isinstance(self._source, EpisodeListSource):
            if "episode_index" in options:
                index = int(options["episode_index"])
                if not 0 <= index < len(self._source):
                    raise ValueError(f"options['episode_index'] must be in [0, {len(self._source)}), got {index}")
            elif seed is not None:
                index = int(seed) % len(self._source)
            else:
                index = self._next_index
            self._next_index = (index + 1) % len(self._source)
            setup = self._source.setup(index)
        else:
            if "episode_seed" in options:
                episode_seed = int(options["episode_seed"])
            elif seed is not None:
                episode_seed = int(seed)
            else:
                episode_seed = int(self.np_random.integers(0, 2**31 - 1))
            setup = self._source.setup(episode_seed, self.np_random)
        self._setup = setup
        self._res = setup.resolution
        res = self._res
        # per episode: the resolution may change between maps; the builder holds the lengths in cells
        self._builder = builder = ObservationBuilder(cfg, res)
        self._range_cells, self._local_cells = builder.range_cells, builder.local_cells
        self._success_cells, self._clearance = builder.success_cells, builder.clearance
        if setup.goal_field is None:
            setup.goal_field = core.geodesic_field(setup.truth, setup.goal, False, self.clearance_cells)
        self._goal_field = setup.goal_field
        self._loose_goal_field: np.ndarray | None = None
        self._optimal_length = setup.optimal_length_m
        if self._optimal_length is None:
            self._optimal_length = self._truth_distance_m(setup.start)
        if setup.level is None:
            setup.level = difficulty_level(self._optimal_length, float(np.hypot(*(setup.goal - setup.start))) * res)
        timings["setup"] = time.perf_counter() - t0

        self._belief = np.full(setup.truth.shape, UNKNOWN, dtype=np.int8)
        self._frontier = np.zeros(setup.truth.shape, dtype=bool)
        self._robot = setup.start.astype(np.float64).copy()
        self._traj = np.empty((64, 2))  # vertices of the driven path, first _n_traj rows
        self._traj[0] = self._robot
        self._n_traj = 1
        self._visited = VisitedMask(setup.truth.shape, cfg.visited_radius_m / res)
        self._visited.mark(self._robot[None, :])
        self._path_length_m = 0.0
        self._steps = 0
        self._success = False
        self._done = False
        self._last_reward = 0.0
        self._robot_goal_m: float | None = None  # ground-truth distance of the robot to the goal, once computed

        t = time.perf_counter()
        core.simulate_scan(setup.truth, self._belief, self._robot, self._range_cells, cfg.n_beams)
        timings["scan"] = time.perf_counter() - t
        t = time.perf_counter()
        self._frontier = core.frontier_mask(self._belief)
        timings["frontiers"] = time.perf_counter() - t
        obs = self._observe(timings)
        return obs, self._info(timings)

    def step(self, action):
        if self._done:
            raise RuntimeError("episode is over: call reset() before step()")
        try:
            index = int(action)
        except (TypeError, ValueError):
            raise ValueError(f"action must be an integer node index, got {action!r}") from None
        if type(action) is not int and (np.ndim(action) != 0 or index != action):  # plain ints pass at once
            raise ValueError(f"action must be an integer node index, got {action!r}")
        if not 0 <= index < self.config.max_nodes or not self._action_mask[index]:
            raise ValueError(
                f"action {index} is not a valid node (valid: {np.flatnonzero(self._action_mask).tolist()})"
            )
        cfg = self.config
        timings: dict[str, float] = {}
        t = time.perf_counter()
        target = self._node_xy[index].copy()
        path = self._drive_path(index, target)
        length_cells = _polyline_length(path)
        poses = self._scan_poses(path)
        timings["drive"] = time.perf_counter() - t

        t = time.perf_counter()
        changed = 0
        for pose in poses:
            changed += core.simulate_scan(self._setup.truth, self._belief, pose, self._range_cells, cfg.n_beams)
        timings["scan"] = time.perf_counter() - t
        t = time.perf_counter()
        if changed:
            self._update_frontiers(poses)
        timings["frontiers"] = time.perf_counter() - t

        d_before = self._robot_goal_m if self._robot_goal_m is not None else self._truth_distance_m(self._robot)
        self._robot = target
        self._extend_trajectory(path[1:])
        self._visited.mark(path)
        self._path_length_m += length_cells * self._res
        self._steps += 1
        d_after = self._truth_distance_m(self._robot)
        self._robot_goal_m = d_after  # the next step's d_before (the robot stays here until then)
        self._success = bool(np.hypot(*(self._robot - self._setup.goal)) <= self._success_cells + 1e-9)
        reward = (
            cfg.reward_goal * float(self._success)
            - cfg.reward_step_weight
            + cfg.reward_progress_weight * (d_before - d_after)
        )
        terminated = self._success
        truncated = (not terminated) and self._steps >= cfg.max_steps
        self._done = terminated or truncated
        self._last_reward = reward
        obs = self._observe(timings)
        return obs, float(reward), terminated, truncated, self._info(timings)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.render_frame()

    def render_frame(self, scale: int | None = None) -> np.ndarray:
        """RGB uint8 (H', W', 3) picture of the current state, whatever ``render_mode`` is."""
        from macronav.envs.render import render_state  # noqa: PLC0415

        return render_state(self, scale=scale)

    # ------------------------------------------------------------------ internals
    def _loose_field(self) -> np.ndarray:
        """The ground-truth goal field without robot clearance, computed on first use in an episode."""
        if self._loose_goal_field is None:
            self._loose_goal_field = core.geodesic_field(self._setup.truth, self._setup.goal, False, 0.0)
        return self._loose_goal_field

    def _truth_distance_m(self, point: np.ndarray) -> float:
        """Ground-truth geodesic distance (m) from ``point`` to the goal. Falls back to the field without clearance
        for the rare point closer to a wall than the robot radius (e.g. a goal reached on a straight line)."""
        d = cell_value(self._goal_field, point)
        if not math.isfinite(d):
            d = cell_value(self._loose_field(), point)
        if not math.isfinite(d):
            raise RuntimeError(f"robot at {point} cannot reach the goal in the ground truth")
        return d * self._res

    def _drive_path(self, index: int, target: np.ndarray) -> np.ndarray:
        """float64 (m, 2) polyline from the robot to ``target``: straight when the segment is known free, else
        the geodesic on the belief (unknown blocks) in a local window, with robot clearance."""
        start = self._robot
        if index == 0 or (start[0] == target[0] and start[1] == target[1]):
            return start[None, :].copy()
        if core.line_of_sight(self._belief, start, target):
            return np.array((start, target))
        h, w = self._belief.shape
        margin = self._local_cells + 4.0
        c0 = max(int(math.floor(min(start[0], target[0]) - margin)), 0)
        c1 = min(int(math.ceil(max(start[0], target[0]) + margin)), w)
        r0 = max(int(math.floor(min(start[1], target[1]) - margin)), 0)
        r1 = min(int(math.ceil(max(start[1], target[1]) + margin)), h)
        window = np.ascontiguousarray(self._belief[r0:r1, c0:c1])
        offset = np.array([c0, r0], dtype=np.float64)
        for clearance in (self._clearance, 0.0):
            field = core.geodesic_field(window, target - offset, False, clearance)
            if math.isfinite(cell_value(field, start - offset)):
                path = core.shortest_path(field, start - offset) + offset
                path[0] = start
                path[-1] = target
                return path
        # Candidates are sampled reachable through known free space, so this only happens on a core inconsistency.
        raise RuntimeError(f"no known-free path from {start} to node {index} at {target}")

    def _extend_trajectory(self, vertices: np.ndarray) -> None:
        n = self._n_traj + len(vertices)
        if n > len(self._traj):
            grown = np.empty((max(2 * len(self._traj), n), 2))
            grown[: self._n_traj] = self._traj[: self._n_traj]
            self._traj = grown
        self._traj[self._n_traj : n] = vertices
        self._n_traj = n

    def _scan_poses(self, path: np.ndarray) -> list[np.ndarray]:
        """Scan poses along ``path`` (start excluded, it was scanned): every vertex, plus interpolated poses at most
        ``scan_spacing_m`` apart; the end pose always."""
        if len(path) == 1:
            return [path[0].copy()]
        spacing = self.config.scan_spacing_m / self._res
        poses = []
        for a, b in zip(path[:-1], path[1:]):
            d = b - a
            length = float(np.hypot(d[0], d[1]))
            n = max(int(math.ceil(length / spacing - 1e-9)), 1)
            for i in range(1, n + 1):
                poses.append(a + d * (i / n))
        return poses

    def _update_frontiers(self, poses: list[np.ndarray]) -> None:
        """Recompute the frontier mask only in the bounding box the scans could have changed (+1 cell)."""
        h, w = self._belief.shape
        pts = np.asarray(poses)
        reach = self._range_cells + 2.0
        c0 = max(int(math.floor(pts[:, 0].min() - reach)), 0)
        c1 = min(int(math.ceil(pts[:, 0].max() + reach)) + 1, w)
        r0 = max(int(math.floor(pts[:, 1].min() - reach)), 0)
        r1 = min(int(math.ceil(pts[:, 1].max() + reach)) + 1, h)
        # compute on a window one cell larger so every written cell sees all its 8 neighbours
        a0, a1, b0, b1 = max(r0 - 1, 0), min(r1 + 1, h), max(c0 - 1, 0), min(c1 + 1, w)
        local = core.frontier_mask(np.ascontiguousarray(self._belief[a0:a1, b0:b1]))
        self._frontier[r0:r1, c0:c1] = local[r0 - a0 : r1 - a0, c0 - b0 : c1 - b0]

    def _observe(self, timings: dict[str, float]) -> dict[str, np.ndarray]:
        seed = int(self.np_random.integers(0, 2**31 - 1))
        obs, nodes = self._builder.build(self._belief, self._frontier, self._visited, self._robot, self._setup.goal,
                                         seed, timings)
        self._nodes = nodes
        self._node_xy = nodes.node_xy
        self._adjacency = nodes.adjacency
        self._action_mask = nodes.action_mask
        if self.config.privileged_features:
            obs["privileged"] = self._privileged_features(nodes.node_xy)
        return obs

    def _privileged_features(self, node_xy: np.ndarray) -> np.ndarray:
        """``PRIVILEGED_FEATURES`` (K_max, 2) float32 of the nodes (0 in padding slots): the ground-truth
        cost-to-go, normalised as ``belief_cost_to_go`` / ``belief_progress`` are. A node closer to a wall than the
        robot radius reads the field without clearance, as the reward does."""
        cfg = self.config
        real = np.isfinite(node_xy).all(axis=1)
        h = field_at(self._goal_field, node_xy)
        if not np.isfinite(h[real]).all():
            h = np.where(np.isfinite(h), h, field_at(self._loose_field(), node_xy))
        out = np.zeros((len(node_xy), len(PRIVILEGED_FEATURES)), dtype=np.float32)
        out[:, 0], out[:, 1] = cost_to_go_features(h, self._res / cfg.goal_distance_clip_m, 2.0 * self._local_cells)
        out[~real] = 0.0
        return out

    def _info(self, timings: dict[str, float]) -> dict[str, Any]:
        info = {
            "path_length": self._path_length_m,
            "optimal_length": float(self._optimal_length),
            "is_success": self._success,
            "steps": self._steps,
            "episode_id": self._setup.episode_id,
        }
        if self.config.record_timings:
            info["timings"] = dict(timings)
        if self._setup.level is not None:
            info["level"] = self._setup.level
        return info
