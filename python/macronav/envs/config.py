"""Configuration of the navigation environment (docs/method.md §4, metric defaults from docs/method.md §2).

Every length is in metres; the environment converts to cells with ``resolution``. Checkpoints store this dataclass
(``NavConfig.to_dict`` / ``NavConfig.from_dict``) so evaluation uses the sensor range and feature normalisation the
policy was trained with (docs/method.md §12).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from macronav import seeds

MAP_SOURCES = ("procedural", "dungeon", "episodes")

# Node features of each feature set, in observation order (``NavEnv.node_features``).
PAPER_NODE_FEATURES: tuple[str, ...] = (
    "goal_dir_x",  # n_i: x of the unit vector from the node toward the goal (0 at the goal)
    "goal_dir_y",  # n_i: y of that unit vector
    "utility",  # u_i: frontier cells within sensor range with line of sight, / utility_norm, clipped to [0, 1]
    "visited",  # δ_i: 1 when the driven path passes within visited_radius_m of the node's cell centre
    "context_x",  # position in the context-map frame: (x - robot_x) / (context_window_m / 2), in [-1, 1]
    "context_y",  # (y - robot_y) / (context_window_m / 2), same frame as the context map's rows
    "goal_distance",  # Euclidean node-goal distance / goal_distance_clip_m, clipped to [0, 1]
    "is_robot",  # 1 for the robot node
    "is_goal",  # 1 for the goal node
)
NODE_FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "paper": PAPER_NODE_FEATURES,
    "extended": PAPER_NODE_FEATURES + (
        "belief_cost_to_go",  # geodesic node-goal distance on the belief, unknown as free, / goal_distance_clip_m
        "belief_progress",  # (robot's belief cost-to-go - node's) / (2 local_radius_m), clipped to [-1, 1]
    ),
}
# Ground-truth node features of ``obs["privileged"]`` (NavConfig.privileged_features), in [-1, 1]; NaN-free.
PRIVILEGED_FEATURES: tuple[str, ...] = (
    "true_cost_to_go",  # geodesic node-goal distance on the ground truth / goal_distance_clip_m, clipped to [0, 1]
    "true_progress",  # (robot's true cost-to-go - node's) / (2 local_radius_m), clipped to [-1, 1]
)
# NavConfig fields that change what a policy observes: they must match between training and evaluation.
OBSERVATION_FIELDS: tuple[str, ...] = (
    "resolution", "sensor_range_m", "n_beams", "robot_radius_m", "num_candidates", "local_radius_m", "knn_k",
    "visited_radius_m", "context_size", "context_window_m", "context_obstacles", "node_features", "utility_norm", "goal_distance_clip_m",
)
# NavConfig fields that define an evaluation's episodes (maps, goals, time limit): evaluating a trained policy takes
# these from the evaluation's config and every other field from the policy's training config.
EPISODE_FIELDS: tuple[str, ...] = (
    "map_source", "episodes", "dungeon_root", "dungeon_split", "map_width", "map_height", "map_style", "map_params",
    "procedural_seed_offset", "min_goal_distance_m", "max_goal_distance_m", "max_steps",
)
CONTEXT_OBSTACLES = ("keep", "average")
# Fields of the goal token (observation ``goal``), all in [-1, 1].
GOAL_FEATURES: tuple[str, ...] = (
    "window_x",  # goal position in the context frame, clipped to the window border: (x - robot_x) / (window / 2)
    "window_y",
    "dir_x",  # unit vector robot -> goal (0 at the goal)
    "dir_y",
    "distance",  # Euclidean robot-goal distance / goal_distance_clip_m, clipped to [0, 1]
    "in_window",  # 1 when the goal lies inside the context window
)

# Bounds of NavConfig fields (inclusive): far beyond any sensible run, they stop a typo from asking for terabytes.
CONFIG_LIMITS: dict[str, tuple[float, float]] = {
    "resolution": (1e-3, 100.0),
    "map_width": (1, 1 << 14),
    "map_height": (1, 1 << 14),
    "n_beams": (1, 1 << 24),  # the core's limit for one scan
    "num_candidates": (1, 4096),
    "knn_k": (1, 4096),
    "max_steps": (1, 1_000_000),
    "context_size": (1, 4096),  # the core's kMaxContextSide
}
MAX_SENSOR_RANGE_CELLS = 1 << 16

# Procedural training maps use seeds >= this, so they never overlap test / validation seeds (CONTRACTS.md).
TRAINING_SEED_OFFSET = seeds.TRAINING.start  # the seed table: macronav/seeds.py


@dataclass
class NavConfig:
    """All knobs of :class:`macronav.envs.NavEnv`.

    Map source
    ----------
    map_source:
        ``"procedural"`` (default): a fresh ``macronav.core.generate_map`` map per episode, seeded from the reset
        seed as ``procedural_seed_offset + episode seed``; ``"dungeon"``: a random map of the dungeon-nav folder
        ``dungeon_root/dungeon_split`` with its marked start and goal; ``"episodes"``: the episode list ``episodes``
        (a JSON file of ``macronav.maps.episodes``), iterated in order unless ``reset(options={"episode_index": i})``.
        Setting ``episodes`` implies ``map_source="episodes"``.
    episodes:
        Path of an episode list, or ``None``.
    dungeon_root:
        dungeon-nav folder; ``None`` uses ``macronav.maps.dungeon_root()``.
    dungeon_split:
        ``"train"`` or ``"test"`` sub-folder of the dungeon-nav data.
    map_width, map_height:
        Size in cells of procedural maps (640 x 480 matches dungeon-nav).
    map_style:
        ``generate_map`` style (``"dungeon"`` by default).
    map_params:
        Extra ``generate_map`` keyword parameters.
    procedural_seed_offset:
        Added to the episode seed to get the map seed; training seeds start at 1_000_000 (never test seeds).
    min_goal_distance_m, max_goal_distance_m:
        Range of ground-truth geodesic start-goal lengths when the environment draws its own start and goal
        (procedural maps); ``max_goal_distance_m=None`` means no upper bound.

    Robot and sensor
    ----------------
    resolution:
        Metres per cell (0.2 m/px like DungeonMaps). Episode lists and map files override it per map.
    sensor_range_m:
        LiDAR range (20 m).
    n_beams:
        LiDAR beams over 360 degrees (720, i.e. 0.5 degree).
    robot_radius_m:
        Robot radius (0.2 m), applied as clearance when sampling candidates and planning paths: a robot pose needs
        ``distance_to_obstacle >= robot_radius_m / resolution + 0.5`` cells (that distance is centre to centre).
    scan_spacing_m:
        The robot scans at the end of every step, at every vertex of the driven path, and at interpolated poses no
        more than this far apart along it. The default, 3.0 m = ``r_local``, gives one scan per straight step: with
        a 20 m range an extra scan half-way adds almost nothing, while bends of the path are scanned at their
        vertices anyway. Lower it for a denser sweep.

    Graph
    -----
    num_candidates:
        ``K``, candidate waypoints sampled per step (20).
    local_radius_m:
        ``r_local``, sampling radius around the robot (3.0 m). The goal becomes a node when it is this close and
        visible through known free space.
    knn_k:
        ``k`` of the line-of-sight kNN graph (10).
    visited_radius_m:
        A node is flagged visited (``δ_i = 1``) when the path the robot has driven passes this close.

    Episode
    -------
    success_radius_m:
        Success when the robot ends a step this close to the goal (0.2 m).
    max_steps:
        Decision steps before truncation (128).

    Reward ``r = r_goal·1[success] + λ_s·r_s + λ_h·r_h`` with ``r_s = -1`` and ``r_h`` the decrease of the
    ground-truth geodesic distance to the goal, in metres
    ---------------------------------------------------------------------------------------------------------
    reward_goal:
        ``r_goal`` (20).
    reward_step_weight:
        ``λ_s`` (1).
    reward_progress_weight:
        ``λ_h`` (2).

    Observation
    -----------
    context_size:
        Side ``S`` of the context map, pixels (128 for the small encoder preset; the paper uses 224).
    context_window_m:
        Side of the square belief window, centred on the robot, that the context map shows: 102.4 m = 512 cells at
        0.2 m/px, so a 128 px map has 0.8 m pixels (4 x 4 cells). Hard episodes are >= 95 m long, so a window of
        51.2 m showed neither the goal nor most of the explored map; 102.4 m shows the whole sensor disk from any
        pose within 30 m of the robot, i.e. the last ten decisions' worth of exploration (docs/method.md).
    context_obstacles:
        How obstacles survive the downsampling to the context map. ``"keep"`` (default): a pixel whose footprint
        holds any occupied cell is occupied (-1), otherwise the area mean of free (+1) and unknown (0), so 1-cell
        walls stay visible at 0.8 m pixels (as an inflated costmap keeps them). ``"average"``: the plain area mean,
        in which a 1-cell wall across a 4 x 4 footprint reads +0.5, nearly free (0.3 % of pixels read occupied
        against 8 % of known cells: measured on the SSL data); checkpoints from before this field use it.
    node_features:
        ``"paper"``: the paper's node feature ``(n_i, u_i, δ_i)`` plus the position in the context frame, the goal
        distance and the robot / goal flags (``NODE_FEATURE_SETS["paper"]``); ``"extended"`` adds a classical prior,
        the node's belief cost-to-go to the goal (geodesic on the belief with unknown as free) and its decrease
        from the robot's own.
    utility_norm:
        Utilities (visible frontier cells) are divided by this and clipped to [0, 1] in the node features.
    goal_distance_clip_m:
        Euclidean goal distances are divided by this and clipped to [0, 1] in the node features.

    Training only
    -------------
    privileged_features:
        Add ``obs["privileged"]`` (``K_max`` x 2, ``PRIVILEGED_FEATURES``): each node's ground-truth cost-to-go, in
        the units of the extended features. It is for an asymmetric critic during training (``SACConfig.
        privileged_critic``), which learns what the map hides; no policy reads it, so it is not an observation
        field and evaluation, export and the planner never compute it. Off by default.

    Diagnostics
    -----------
    record_timings:
        Put per-stage wall-clock seconds of each reset/step into ``info["timings"]``. Off by default: they differ
        between two otherwise identical runs, so infos would not compare equal (gymnasium's ``check_env``);
        ``python -m macronav.bench env`` switches them on.
    """

    # map source
    map_source: str = "procedural"
    episodes: str | None = None
    dungeon_root: str | None = None
    dungeon_split: str = "train"
    map_width: int = 640
    map_height: int = 480
    map_style: str = "dungeon"
    map_params: dict[str, Any] = field(default_factory=dict)
    procedural_seed_offset: int = TRAINING_SEED_OFFSET
    min_goal_distance_m: float = 10.0
    max_goal_distance_m: float | None = None
    # robot and sensor
    resolution: float = 0.2
    sensor_range_m: float = 20.0
    n_beams: int = 720
    robot_radius_m: float = 0.2
    scan_spacing_m: float = 3.0
    # graph
    num_candidates: int = 20
    local_radius_m: float = 3.0
    knn_k: int = 10
    visited_radius_m: float = 0.5
    # episode
    success_radius_m: float = 0.2
    max_steps: int = 128
    # reward
    reward_goal: float = 20.0
    reward_step_weight: float = 1.0
    reward_progress_weight: float = 2.0
    # observation
    context_size: int = 128
    context_window_m: float = 102.4
    context_obstacles: str = "keep"
    node_features: str = "paper"
    utility_norm: float = 200.0
    goal_distance_clip_m: float = 100.0
    # training only
    privileged_features: bool = False
    # diagnostics
    record_timings: bool = False

    def __post_init__(self) -> None:
        if self.episodes is not None and self.map_source == "procedural":
            self.map_source = "episodes"
        if self.map_source not in MAP_SOURCES:
            raise ValueError(f"map_source must be one of {MAP_SOURCES}, got {self.map_source!r}")
        if self.map_source == "episodes" and self.episodes is None:
            raise ValueError("map_source='episodes' needs episodes=<path of an episode list>")
        if self.context_obstacles not in CONTEXT_OBSTACLES:
            raise ValueError(f"context_obstacles must be one of {CONTEXT_OBSTACLES}, got {self.context_obstacles!r}")
        if self.node_features not in NODE_FEATURE_SETS:
            raise ValueError(f"node_features must be one of {sorted(NODE_FEATURE_SETS)}, got {self.node_features!r}")
        if self.dungeon_split not in ("train", "test"):
            raise ValueError(f"dungeon_split must be 'train' or 'test', got {self.dungeon_split!r}")
        positive = (
            "resolution", "sensor_range_m", "robot_radius_m", "scan_spacing_m", "local_radius_m", "visited_radius_m",
            "success_radius_m", "context_window_m", "utility_norm", "goal_distance_clip_m",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value < math.inf):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")  # also rejects NaN
        for name in ("map_width", "map_height", "n_beams", "num_candidates", "knn_k", "max_steps", "context_size"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        for name, (low, high) in CONFIG_LIMITS.items():  # beyond these a run only exhausts memory or time
            value = getattr(self, name)
            if not (low <= value <= high):
                raise ValueError(f"{name} must lie in [{low:g}, {high:g}], got {value!r}")
        if self.sensor_range_m / self.resolution > MAX_SENSOR_RANGE_CELLS:
            raise ValueError(f"sensor_range_m / resolution must be at most {MAX_SENSOR_RANGE_CELLS} cells, got "
                             f"{self.sensor_range_m!r} / {self.resolution!r}")
        if isinstance(self.min_goal_distance_m, bool) or not (0 <= self.min_goal_distance_m < math.inf):
            raise ValueError(f"min_goal_distance_m must be a finite number >= 0, got {self.min_goal_distance_m!r}")
        diagonal_m = math.hypot(self.map_width, self.map_height) * self.resolution
        if self.map_source == "procedural" and self.min_goal_distance_m >= diagonal_m:
            raise ValueError(f"min_goal_distance_m {self.min_goal_distance_m!r} is beyond the {diagonal_m:.1f} m "
                             f"diagonal of a {self.map_width} x {self.map_height} procedural map")
        if self.max_goal_distance_m is not None and self.max_goal_distance_m < self.min_goal_distance_m:
            raise ValueError("max_goal_distance_m must be >= min_goal_distance_m")

    @property
    def max_nodes(self) -> int:
        """``K_max = K + 2``: robot, ``K`` candidate slots, goal slot."""
        return self.num_candidates + 2

    def replace(self, **changes: Any) -> "NavConfig":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form, e.g. for checkpoints."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "NavConfig":
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``. A stored config from before
        ``context_obstacles`` existed (it has ``context_size`` but not that field) keeps its area-mean context."""
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown NavConfig fields: {unknown}")
        if "context_size" in data and "context_obstacles" not in data:
            data = {**data, "context_obstacles": "average"}
        return cls(**data)
