"""Where the environment's worlds come from: procedural maps, the dungeon-nav folder, or an episode list.

Each source turns a reset into an :class:`EpisodeSetup` (ground truth, start, goal, resolution). Sources that do
not carry a start and goal (procedural maps) draw them with the environment's seeded generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from macronav import core
from macronav.envs.config import NavConfig


@dataclass
class EpisodeSetup:
    """One episode's world. Points are (x, y) in cell units; lengths in metres."""

    episode_id: str
    truth: np.ndarray  # int8 (H, W), ground truth occupancy
    resolution: float  # m / cell
    start: np.ndarray  # float64 (2,)
    goal: np.ndarray  # float64 (2,)
    level: str | None = None
    optimal_length_m: float | None = None  # ground-truth geodesic start-goal length when the source knows it
    goal_field: np.ndarray | None = None  # float32 (H, W) geodesic field to the goal (cells), if already computed


def difficulty_level(geodesic_m: float, euclidean_m: float) -> str | None:
    """The episode level (easy / medium / hard) by the thresholds of ``macronav.maps.episodes`` on geodesic length
    and tortuosity, so that self-drawn episodes are labelled like the shipped lists; None if unavailable."""
    try:
        from macronav.maps.episodes import DEFAULT_THRESHOLDS  # noqa: PLC0415
    except ImportError:
        return None
    if not (math.isfinite(geodesic_m) and euclidean_m > 0):
        return None
    return DEFAULT_THRESHOLDS.level(geodesic_m, geodesic_m / euclidean_m)


def clearance_cells(robot_radius_m: float, resolution: float) -> float:
    """Minimum ``distance_to_obstacle`` (centre to centre, cells) of a cell the robot may stand in: the robot
    radius plus half a cell, because a blocking cell's edge lies half a cell before its centre."""
    return robot_radius_m / resolution + 0.5


def cell_value(field: np.ndarray, point: np.ndarray) -> float:
    """``field`` at the cell containing ``point`` (x, y), clamped to the grid."""
    h, w = field.shape
    col = min(max(int(math.floor(point[0])), 0), w - 1)
    row = min(max(int(math.floor(point[1])), 0), h - 1)
    return float(field[row, col])


def has_clearance(grid: np.ndarray, col: int, row: int, clearance: float) -> bool:
    """True when no blocking cell (not known free; the map border counts too) has its centre closer than
    ``clearance`` cells to the centre of cell (row, col): ``distance_to_obstacle >= clearance`` for one cell."""
    h, w = grid.shape
    reach = int(math.ceil(clearance))
    dr, dc = np.mgrid[-reach : reach + 1, -reach : reach + 1]
    inside_disk = dr * dr + dc * dc < clearance * clearance
    rows, cols = row + dr[inside_disk], col + dc[inside_disk]
    on_map = (rows >= 0) & (rows < h) & (cols >= 0) & (cols < w)
    if not on_map.all():
        return False
    values = grid[rows, cols]
    return bool(core.free_mask(values).all())


def draw_start_goal(
    truth: np.ndarray, clearance: float, min_dist: float, max_dist: float | None, rng: np.random.Generator, tries: int = 8
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A reachable (start, goal) pair of cell centres with robot clearance whose ground-truth geodesic length (cells)
    lies in ``[min_dist, max_dist]``; returns ``(start, goal, goal_field)``.

    The goal is drawn uniformly among free cells with clearance, then the start uniformly among the cells at an
    admissible geodesic distance from it (finite field values already imply clearance); the goal is redrawn when
    none qualifies. Raises RuntimeError when the map has no such pair after ``tries`` goals.
    """
    free = np.flatnonzero(core.free_mask(truth))
    if free.size < 2:
        raise RuntimeError("map has fewer than two free cells")
    w = truth.shape[1]
    for _ in range(tries):
        for _ in range(1000):  # rejection sampling of a clear goal cell
            row, col = divmod(int(free[rng.integers(free.size)]), w)
            if has_clearance(truth, col, row, clearance):
                break
        else:
            raise RuntimeError("no free cell with robot clearance found")
        goal = np.array([col + 0.5, row + 0.5])
        field = core.geodesic_field(truth, goal, False, clearance)
        ok = np.isfinite(field) & (field >= min_dist)
        if max_dist is not None:
            ok &= field <= max_dist
        flat = np.flatnonzero(ok)
        if flat.size:
            r, c = divmod(int(flat[rng.integers(flat.size)]), w)
            return np.array([c + 0.5, r + 0.5]), goal, field
    raise RuntimeError(f"no start-goal pair with geodesic length in [{min_dist}, {max_dist}] cells after {tries} goals")


def custom_setup(options: dict, default_resolution: float) -> EpisodeSetup:
    """An episode on a caller-supplied ground truth (``reset(options={"grid": ..., "start": ..., "goal": ...})``)."""
    grid = options["grid"]
    if not isinstance(grid, np.ndarray) or grid.dtype != np.int8 or grid.ndim != 2 or grid.size == 0:
        raise ValueError("options['grid'] must be a non-empty int8 (H, W) array")
    points = {}
    for name in ("start", "goal"):
        if name not in options:
            raise ValueError(f"options['{name}'] is required with options['grid']")
        p = np.asarray(options[name], dtype=np.float64)
        if p.shape != (2,) or not np.isfinite(p).all():
            raise ValueError(f"options['{name}'] must be a finite (x, y) point, got {options[name]!r}")
        if not (0 <= p[0] < grid.shape[1] and 0 <= p[1] < grid.shape[0]):
            raise ValueError(f"options['{name}'] {tuple(p)} lies outside the {grid.shape[1]} x {grid.shape[0]} map")
        if not core.free_mask(grid[int(p[1]), int(p[0])]):
            raise ValueError(f"options['{name}'] {tuple(p)} is not on a free cell")
        points[name] = p
    res = float(options.get("resolution", default_resolution))
    if not res > 0:
        raise ValueError(f"options['resolution'] must be > 0, got {res!r}")
    return EpisodeSetup(
        episode_id=str(options.get("episode_id", "custom")),
        truth=np.ascontiguousarray(grid).copy(),
        resolution=res,
        start=points["start"],
        goal=points["goal"],
        level=options.get("level"),
    )


class ProceduralSource:
    """``generate_map`` worlds; map seed = ``procedural_seed_offset + episode seed``, start and goal drawn by the env."""

    def __init__(self, config: NavConfig):
        self.config = config

    def setup(self, episode_seed: int, rng: np.random.Generator) -> EpisodeSetup:
        cfg = self.config
        map_seed = cfg.procedural_seed_offset + int(episode_seed)
        truth = core.generate_map(cfg.map_width, cfg.map_height, map_seed, cfg.map_style, **cfg.map_params)
        res = cfg.resolution
        max_cells = None if cfg.max_goal_distance_m is None else cfg.max_goal_distance_m / res
        clearance = clearance_cells(cfg.robot_radius_m, res)
        start, goal, field = draw_start_goal(truth, clearance, cfg.min_goal_distance_m / res, max_cells, rng)
        return EpisodeSetup(
            episode_id=f"procedural-{cfg.map_style}-{map_seed}",
            truth=truth,
            resolution=res,
            start=start,
            goal=goal,
            level=None,
            optimal_length_m=cell_value(field, start) * res,
            goal_field=field,
        )


class DungeonSource:
    """A random dungeon-nav map of ``dungeon_root/dungeon_split`` with its marked start and goal."""

    def __init__(self, config: NavConfig):
        from macronav.maps import dungeon_root  # noqa: PLC0415

        root = Path(config.dungeon_root) if config.dungeon_root else dungeon_root()
        if root is None or not (root / config.dungeon_split).is_dir():
            raise FileNotFoundError(
                f"dungeon-nav folder not found (dungeon_root={config.dungeon_root!r}); set NavConfig.dungeon_root "
                "or MACRONAV_DUNGEON_ROOT"
            )
        self.files = sorted((root / config.dungeon_split).glob("*.png"), key=lambda p: (len(p.stem), p.stem))
        if not self.files:
            raise FileNotFoundError(f"no PNG maps in {root / config.dungeon_split}")
        self.split = config.dungeon_split

    def setup(self, episode_seed: int, rng: np.random.Generator) -> EpisodeSetup:
        from macronav.maps import read_dungeon  # noqa: PLC0415

        path = self.files[int(episode_seed) % len(self.files)]
        gridmap, start, goal = read_dungeon(path)
        return EpisodeSetup(
            episode_id=f"dungeon-{self.split}-{path.stem}",
            truth=np.ascontiguousarray(gridmap.grid, dtype=np.int8),
            resolution=float(gridmap.resolution),
            start=np.asarray(start, dtype=np.float64),
            goal=np.asarray(goal, dtype=np.float64),
        )


class EpisodeListSource:
    """An episode list of ``macronav.maps.episodes``; reset(seed=s) restarts the cycle at episode ``s % n``."""

    def __init__(self, config: NavConfig):
        from macronav.maps.episodes import load_episodes  # noqa: PLC0415

        self.episodes = load_episodes(config.episodes)
        if not self.episodes:
            raise ValueError(f"episode list {config.episodes} is empty")
        self.dungeon_root = config.dungeon_root

    def __len__(self) -> int:
        return len(self.episodes)

    def setup(self, index: int) -> EpisodeSetup:
        ep = self.episodes[index]
        gridmap = ep.load_map(self.dungeon_root) if self.dungeon_root else ep.load_map()
        truth = np.ascontiguousarray(gridmap.grid, dtype=np.int8)
        return EpisodeSetup(
            episode_id=str(ep.id),
            truth=truth,
            resolution=float(ep.resolution),
            start=np.asarray(ep.start, dtype=np.float64),
            goal=np.asarray(ep.goal, dtype=np.float64),
            level=getattr(ep, "level", None),
            optimal_length_m=float(ep.geodesic) if getattr(ep, "geodesic", None) else None,
        )
