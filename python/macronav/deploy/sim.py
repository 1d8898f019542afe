"""A simulated robot for loopback tests and demos of the planner node: our simulator's LiDAR on a ground-truth map,
driving to whatever waypoint it is sent (straight when the belief shows the segment free, else the geodesic on the
belief), scanning along the way as ``NavEnv.step`` does. Everything is metric in a map frame with ``origin``."""

from __future__ import annotations

import math

import numpy as np

from macronav import core
from macronav.envs.config import NavConfig
from macronav.envs.sources import clearance_cells


class SimRobot:
    """truth: int8 (H, W) ground truth; start, goal: (x, y) cells; origin: metric (x, y) of cell (0, 0)."""

    def __init__(self, truth: np.ndarray, start, goal, resolution: float, config: NavConfig | None = None,
                 origin=(0.0, 0.0)) -> None:
        self.config = config or NavConfig()
        self.truth = np.ascontiguousarray(truth, dtype=np.int8)
        self.resolution = float(resolution)
        self.origin = np.asarray(origin, dtype=np.float64)
        self.belief = np.full(self.truth.shape, -1, dtype=np.int8)
        self.cell = np.asarray(start, dtype=np.float64).copy()
        self.goal_cell = np.asarray(goal, dtype=np.float64).copy()
        self.range_cells = self.config.sensor_range_m / self.resolution
        self.clearance = clearance_cells(self.config.robot_radius_m, self.resolution)
        self.path_length_m = 0.0
        self.moves = 0
        self._scan(self.cell)

    @classmethod
    def from_episode(cls, episodes: str, index: int, origin=(0.0, 0.0), config: NavConfig | None = None
                     ) -> "SimRobot":
        """The ``index``-th episode of an episode list (``macronav episodes``), as ``macronav eval`` runs it."""
        from macronav.envs import NavEnv  # noqa: PLC0415

        nav = (config or NavConfig()).replace(map_source="episodes", episodes=str(episodes))
        env = NavEnv(nav)
        env.reset(seed=index, options={"episode_index": index})
        return cls(env.truth, env.episode.start, env.goal_xy, env.resolution, nav, origin)

    # metric views
    @property
    def xy(self) -> np.ndarray:
        return self.origin + self.cell * self.resolution

    @property
    def goal_xy(self) -> np.ndarray:
        return self.origin + self.goal_cell * self.resolution

    def at_goal(self, tolerance_m: float) -> bool:
        return float(np.hypot(*(self.xy - self.goal_xy))) <= tolerance_m + 1e-9

    def _scan(self, cell: np.ndarray) -> None:
        core.simulate_scan(self.truth, self.belief, cell, self.range_cells, self.config.n_beams)

    def drive_to(self, waypoint_xy) -> np.ndarray:
        """Drive to the metric ``waypoint_xy``; returns the driven polyline (metres)."""
        target = np.round((np.asarray(waypoint_xy, dtype=np.float64) - self.origin) / self.resolution, 9)
        h, w = self.truth.shape
        if not (0 <= target[0] < w and 0 <= target[1] < h):
            raise ValueError(f"waypoint {waypoint_xy} is off the map")
        start = self.cell
        if np.allclose(start, target) or core.line_of_sight(self.belief, start, target):
            path = np.array([start, target])
        else:
            path = None
            for clearance in (self.clearance, 0.0):
                field = core.geodesic_field(self.belief, target, False, clearance)
                r, c = int(start[1]), int(start[0])
                if math.isfinite(float(field[r, c])):
                    path = np.asarray(core.shortest_path(field, start), dtype=np.float64)
                    path[0], path[-1] = start, target
                    break
            if path is None:
                raise ValueError(f"waypoint {waypoint_xy} is not reachable through known free space")
        spacing = self.config.scan_spacing_m / self.resolution
        for a, b in zip(path[:-1], path[1:]):
            d = b - a
            n = max(int(math.ceil(float(np.hypot(*d)) / spacing - 1e-9)), 1)
            for i in range(1, n + 1):
                self._scan(a + d * (i / n))
        self.path_length_m += core.path_length(path) * self.resolution
        self.cell = target
        self.moves += 1
        return self.origin + path * self.resolution
