"""The onboard planner: one decision from plain inputs, with the C++ core, numpy and onnxruntime only.

    from macronav.deploy import Planner
    planner = Planner("out/policy-small")            # a folder written by `macronav export`
    waypoint, info = planner.plan(grid, resolution, origin, robot_xy, goal_xy)
    planner.reset()                                  # a new goal

``grid`` is an int8 (H, W) occupancy grid with the ROS values (-1 unknown, 0..100 occupancy; row r is y, column c
is x), ``resolution`` metres per cell, ``origin`` the metric (x, y) of cell (0, 0)'s corner, ``robot_xy`` and
``goal_xy`` metric (x, y) in the map frame. The observation comes from the same
:class:`macronav.envs.observation.ObservationBuilder` that ``NavEnv`` uses, so the robot sees what the policy saw in
training. The planner keeps its episode state: the driven path (visited marks) and the LSTM state.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from macronav import core
from macronav.deploy.runtime import BaselineDecider, OnnxDecider, TorchDecider
from macronav.envs.config import NavConfig
from macronav.envs.observation import ObservationBuilder, VisitedMask

BREAKDOWN = ("candidates", "graph", "utilities", "context", "features", "network", "glue")


class _View:
    """The env-like read-only state the classical baselines read (``env.unwrapped.belief``, ``node_xy``...)."""

    def __init__(self, planner: "Planner", grid, robot, goal, nodes) -> None:
        self.unwrapped = self
        self.config = planner.nav_config
        self.belief = grid
        self.frontier = planner._frontier
        self.resolution = planner._resolution
        self.robot_xy = robot.copy()
        self.goal_xy = goal.copy()
        self.node_xy = nodes.node_xy.copy()
        self.nodes = nodes
        self.clearance_cells = planner._builder.clearance


def _point(value: Any, name: str) -> np.ndarray:
    try:
        p = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (x, y) pair of numbers, got {value!r}") from None
    if p.shape != (2,):
        raise ValueError(f"{name} must be an (x, y) pair, got shape {np.shape(value)}")
    if not np.isfinite(p).all():
        raise ValueError(f"{name} must be finite, got {tuple(p.tolist())}")
    return p


def to_cells(xy_m: np.ndarray, origin: np.ndarray, resolution: float) -> np.ndarray:
    """Metric (x, y) -> cell coordinates, rounded to 1e-9 cells so that a metric round trip of a cell-centre pose
    (``origin + (c + 0.5) * resolution``) gives back exactly ``c + 0.5``: the core's sampling window starts at
    ``floor(x - r - 0.5)``, so one ulp below a centre would draw different candidates than NavEnv."""
    return np.round((np.asarray(xy_m, dtype=np.float64) - origin) / resolution, 9)


class Planner:
    """One MacroNav decision at a time on a robot's map.

    source: a folder written by ``macronav export`` (onnxruntime), or a spec ``onnx:DIR``, ``checkpoint:PATH``
    (torch, the reference) or a baseline name such as ``optimistic`` (then ``nav_config`` sets the observation,
    default ``NavConfig()``). seed: seeds the candidate draws (one draw per decision, as ``NavEnv`` does).
    threads: onnxruntime intra-op threads.
    """

    def __init__(self, source: str | Path, *, seed: int = 0, threads: int = 1,
                 nav_config: NavConfig | None = None) -> None:
        spec = str(source)
        if spec.startswith("onnx:"):
            spec = spec[len("onnx:"):]
        if spec.startswith("checkpoint:"):
            self.decider: Any = TorchDecider(spec.split(":", 1)[1])
            self.nav_config = self.decider.nav_config
        elif Path(spec).is_dir():
            self.decider = OnnxDecider(spec, threads=threads)
            self.nav_config = NavConfig.from_dict(self.decider.manifest["nav_config"])
        elif "/" not in spec and "." not in spec:
            self.decider = BaselineDecider(spec)
            self.nav_config = nav_config or NavConfig()
        else:
            raise FileNotFoundError(f"source {source!r}: no exported policy folder there")
        if nav_config is not None and not isinstance(self.decider, BaselineDecider):
            raise ValueError("nav_config is fixed by the policy; pass it only with a baseline")
        self._start(str(source), seed)

    @classmethod
    def from_decider(cls, decider: Any, nav_config: NavConfig, *, seed: int = 0, source: str = "") -> "Planner":
        """A planner around any decider (``decide(obs, view)``, ``reset()``), e.g. ``TorchDecider(model=...)``."""
        self = cls.__new__(cls)
        self.decider, self.nav_config = decider, nav_config
        self._start(source or type(decider).__name__, seed)
        return self

    def _start(self, source: str, seed: int) -> None:
        self.source = source
        self.seed = int(seed)
        self._rng = np.random.default_rng(self.seed)
        self._builder: ObservationBuilder | None = None
        self._resolution = 0.0
        self.reset()

    # ------------------------------------------------------------------ episode state
    def reset(self) -> None:
        """Start a new goal: forget the driven path and zero the LSTM state."""
        self.decider.reset()
        self._trail: list[np.ndarray] = []  # metric poses driven since the episode began
        self._frame: tuple | None = None  # (shape, resolution, origin) the visited mask was built for
        self._visited: VisitedMask | None = None
        self._goal_m: np.ndarray | None = None
        self._frontier: np.ndarray | None = None
        self.decisions = 0
        if self._builder is not None:
            self._builder.new_episode()

    @property
    def trail(self) -> np.ndarray:
        """float64 (n, 2): the metric robot poses of this episode (the visited marks follow them)."""
        return np.array(self._trail).reshape(-1, 2)

    # ------------------------------------------------------------------ validation
    def check_inputs(self, grid: Any, resolution: Any, origin: Any, robot_xy: Any, goal_xy: Any
                     ) -> tuple[np.ndarray, float, np.ndarray, np.ndarray, np.ndarray]:
        """Validated (grid, resolution, origin, robot cells, goal cells); ValueError naming the bad argument."""
        if not isinstance(grid, np.ndarray):
            raise ValueError(f"grid must be a numpy int8 array (H, W), got {type(grid).__name__}")
        if grid.dtype != np.int8:
            raise ValueError(f"grid must have dtype int8 (ROS values -1, 0..100), got {grid.dtype}")
        if grid.ndim != 2 or grid.shape[0] < 2 or grid.shape[1] < 2:
            raise ValueError(f"grid must be 2-D (H, W) with H, W >= 2, got shape {grid.shape}")
        try:
            res = float(resolution)
        except (TypeError, ValueError):
            raise ValueError(f"resolution must be a number of metres per cell, got {resolution!r}") from None
        if not (res > 0 and math.isfinite(res)):
            raise ValueError(f"resolution must be a finite number > 0, got {resolution!r}")
        origin = _point(origin, "origin")
        robot_m = _point(robot_xy, "robot_xy")
        goal_m = _point(goal_xy, "goal_xy")
        h, w = grid.shape
        robot = to_cells(robot_m, origin, res)
        goal = to_cells(goal_m, origin, res)
        extent = f"the map spans x in [{origin[0]:.3f}, {origin[0] + w * res:.3f}], y in [{origin[1]:.3f}, " \
                 f"{origin[1] + h * res:.3f}] m"
        for name, cell, metres in (("robot_xy", robot, robot_m), ("goal_xy", goal, goal_m)):
            if not (0 <= cell[0] < w and 0 <= cell[1] < h):
                raise ValueError(f"{name} {tuple(np.round(metres, 3).tolist())} m is off the map: {extent}")
            value = int(grid[int(cell[1]), int(cell[0])])
            if value >= core.OCCUPIED_THRESHOLD:
                raise ValueError(f"{name} {tuple(np.round(metres, 3).tolist())} m is in a wall (cell row "
                                 f"{int(cell[1])}, col {int(cell[0])} has occupancy {value})")
        return np.ascontiguousarray(grid), res, origin, robot, goal

    # ------------------------------------------------------------------ one decision
    def plan(self, grid: np.ndarray, resolution: float, origin: Any, robot_xy: Any, goal_xy: Any, *,
             path: Any = None, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """The next waypoint (x, y) in metres and an info dict.

        path: optional metric (m, 2) polyline driven since the last decision (odometry); the visited marks follow
        it from the previous pose, else the straight segment from the previous pose to ``robot_xy``. seed: the
        candidate-sampling seed of this decision (default: drawn from the planner's generator). A goal different
        from the current one starts a new episode (as :meth:`reset`).

        info: ``action`` (node slot), ``waypoint_is_goal``, ``candidates`` (m, 2) metric positions of the valid
        candidate nodes, ``nodes`` (K_max, 2) metric node positions (NaN padding, slot 0 the robot, last the goal),
        ``node_mask``, ``action_mask``, ``edges`` (e, 2) node-slot pairs of the kNN graph, ``scores`` (K_max,)
        action probabilities, ``utility`` (K_max,), ``observation`` (the policy input), ``timings`` (seconds per
        stage of ``BREAKDOWN`` plus ``total``).
        """
        t_start = time.perf_counter()
        grid, res, origin, robot, goal = self.check_inputs(grid, resolution, origin, robot_xy, goal_xy)
        goal_m = origin + goal * res
        if self._goal_m is not None and not np.allclose(goal_m, self._goal_m, rtol=0.0, atol=1e-9):
            self.reset()
        self._goal_m = goal_m
        if self._builder is None or res != self._resolution:
            self._builder = ObservationBuilder(self.nav_config, res)
            self._resolution = res
        self._mark(grid.shape, res, origin, origin + robot * res, path)
        seed = int(self._rng.integers(0, 2**31 - 1)) if seed is None else int(seed)

        stage: dict[str, float] = {}
        t = time.perf_counter()
        self._frontier = core.frontier_mask(grid)
        t_frontier = time.perf_counter() - t
        obs, nodes = self._builder.build(grid, self._frontier, self._visited, robot, goal, seed, stage)
        t = time.perf_counter()
        action, scores = self.decider.decide(obs, _View(self, grid, robot, goal, nodes))
        t_network = time.perf_counter() - t
        if not nodes.action_mask[action]:
            raise RuntimeError(f"the policy chose node {action}, which the action mask forbids")
        node_m = origin + nodes.node_xy * res
        waypoint = node_m[action].copy()
        self.decisions += 1
        total = time.perf_counter() - t_start
        timings = {
            "candidates": stage.get("sample", 0.0),
            "graph": stage.get("graph", 0.0),
            "utilities": stage.get("utility", 0.0) + t_frontier,
            "context": stage.get("context", 0.0),
            "features": stage.get("features", 0.0),  # node features; with "extended", the cost-to-go field
            "network": t_network,
        }
        timings["glue"] = max(total - sum(timings.values()), 0.0)
        timings["total"] = total
        adjacency = nodes.adjacency
        i, j = np.nonzero(np.triu(adjacency, 1))
        k_max = len(nodes.node_xy)
        candidates = node_m[1:k_max - 1][np.asarray(nodes.action_mask[1:k_max - 1], bool)]
        info = {
            "action": int(action),
            "waypoint_is_goal": bool(action == k_max - 1),
            "candidates": candidates,
            "nodes": node_m,
            "node_mask": np.asarray(obs["node_mask"], bool),
            "action_mask": np.asarray(nodes.action_mask, bool),
            "edges": np.stack([i, j], axis=1),
            "scores": scores,
            "utility": nodes.utility,
            "seed": seed,
            "observation": obs,
            "timings": timings,
        }
        return waypoint, info

    def _mark(self, shape: tuple[int, int], res: float, origin: np.ndarray, robot_m: np.ndarray, path: Any) -> None:
        """Extend the metric trail to ``robot_m`` (through ``path`` when given) and update the visited mask; a new
        map frame (shape, resolution or origin) rebuilds the mask from the whole trail."""
        segment = [robot_m]
        if path is not None:
            pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
            if not np.isfinite(pts).all():
                raise ValueError("path must hold finite (x, y) metres")
            segment = [p for p in pts] + [robot_m]
        previous = len(self._trail)
        self._trail.extend(np.array(p, dtype=np.float64) for p in segment)
        frame = (shape, res, tuple(origin.tolist()))
        if frame != self._frame or self._visited is None:
            self._visited = VisitedMask(shape, self.nav_config.visited_radius_m / res)
            new = np.array(self._trail)
            self._frame = frame
        else:
            new = np.array(self._trail[max(previous - 1, 0):])
        cells = to_cells(new, origin, res)
        if len(cells) > 1:
            cells = cells[np.r_[True, np.any(np.diff(cells, axis=0) != 0, axis=1)]]  # drop repeated poses
        self._visited.mark(cells)
