"""The policy's observation, built from plain inputs: a belief, its frontier and visited masks, robot and goal.

:class:`NavEnv` and the deployment planner (``macronav.deploy``) both call :class:`ObservationBuilder`, so a robot sees
exactly what the policy saw in training. The builder runs named stages, each timed:

1. ``sample``: collision-free candidates around the robot (``core.sample_waypoints``), plus the goal when it is in
   reach and visible;
2. ``graph``: the line-of-sight kNN graph (``core.knn_graph``);
3. ``utility``: visible frontier cells per node (``core.count_visible_mask``);
4. ``context``: the robot-centred context map (``core.render_context``) and the goal token;
5. ``features``: the node feature rows of :data:`macronav.envs.config.NODE_FEATURE_SETS`.

Coordinates are cells (``(x, y)``, cell ``(r, c)`` covers ``[c, c+1) x [r, r+1)``); metres enter through
``resolution``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from macronav import core
from macronav.envs.config import GOAL_FEATURES, NODE_FEATURE_SETS, NavConfig
from macronav.envs.sources import clearance_cells


@dataclass(frozen=True)
class NodeSet:
    """What a decision chooses from (read-only copies).

    node_xy: float64 (K_max, 2) node positions in cells, NaN in padding slots (0 robot, 1..K candidates, K+1 goal).
    utility: float64 (K_max,) visible frontier cells per node (0 in padding). adjacency: int8 (K_max, K_max).
    action_mask: int8 (K_max,). cost_to_go: float64 (K_max,) belief cost-to-go in cells (``extended`` features
    only, else None).
    """

    node_xy: np.ndarray
    utility: np.ndarray
    adjacency: np.ndarray
    action_mask: np.ndarray
    cost_to_go: np.ndarray | None = None


def field_at(field: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Field values at the cells containing ``points`` (NaN rows -> inf)."""
    h, w = field.shape
    out = np.full(len(points), np.inf)
    ok = np.isfinite(points).all(axis=1)
    cols = np.clip(np.floor(points[ok, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.floor(points[ok, 1]).astype(int), 0, h - 1)
    out[ok] = field[rows, cols]
    return out


def cost_to_go_features(h: np.ndarray, scale: float, step_cells: float) -> tuple[np.ndarray, np.ndarray]:
    """Cost-to-go ``h`` (cells, inf where unreachable) of nodes whose first is the robot -> the two normalised
    columns ``(min(h · scale, 1), clip((h_robot - h) / step_cells, -1, 1))``: the ``extended`` node features on the
    belief, and the privileged ones on the ground truth."""
    cost = np.minimum(np.where(np.isfinite(h), h * scale, 1.0), 1.0)
    with np.errstate(invalid="ignore"):  # inf - inf: neither robot nor node reaches the goal
        gain = (h[0] - h) / step_cells
    return cost, np.clip(np.nan_to_num(gain, nan=0.0, posinf=1.0, neginf=-1.0), -1.0, 1.0)


def lookup_cells(shape: tuple[int, int], factor: int, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The coarse cells :func:`coarse_lookup` reads for ``points`` (finite rows only): the 3 x 3 blocks around each
    point's block, clipped to the grid; rows and columns, int arrays (n_finite, 9)."""
    return _blocks_around(shape, points[np.isfinite(points).all(axis=1)] / factor)


def _blocks_around(shape: tuple[int, int], p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`lookup_cells` of finite points ``p`` (n, 2) already in coarse-block units."""
    base = np.floor(p).astype(int)
    offsets = np.array([-1, 0, 1])
    rows = np.clip(base[:, 1, None, None] + offsets[None, :, None], 0, shape[0] - 1)
    cols = np.clip(base[:, 0, None, None] + offsets[None, None, :], 0, shape[1] - 1)
    return np.broadcast_to(rows, (len(p), 3, 3)).reshape(-1, 9), np.broadcast_to(cols, (len(p), 3, 3)).reshape(-1, 9)


def coarse_lookup(coarse: np.ndarray, factor: int, points: np.ndarray) -> np.ndarray:
    """Cost-to-go (fine cells) of fine-grid points from a field on ``factor``-coarsened blocks: the best of the
    3 x 3 surrounding blocks, ``factor * (field + distance to the block centre)``, so a point in a blocked block
    (next to a wall) still gets a finite value through its free neighbours."""
    out = np.full(len(points), np.inf)
    ok = np.isfinite(points).all(axis=1)
    if not ok.any():
        return out
    p = points[ok] / factor
    rows, cols = _blocks_around(coarse.shape, p)
    hop = np.hypot(cols + 0.5 - p[:, :1], rows + 0.5 - p[:, 1:])
    out[ok] = (coarse[rows, cols] + hop).min(axis=1) * factor
    return out


class OptimisticCostToGo:
    """Geodesic distance to the goal on the belief with unknown treated as free (the classical planner's prior).

    ``coarsen`` > 1 plans on blocks of ``coarsen`` x ``coarsen`` cells (a block is blocked when any cell in it is
    occupied, which also keeps a margin of up to a block from walls); where that blocks the goal or the robot it falls
    back to the full-resolution field with robot clearance. The coarse field is marched only as far as the queried
    points need plus ``margin`` cells (``core.geodesic_field_to``: the values it computes are exactly the full
    field's), and reused while no new occupied cell appears (only obstacles change a field that treats unknown as
    free) and the queried points lie within what it computed. One instance serves one episode (one goal).
    """

    def __init__(self, coarsen: int = 2, margin: float = 32.0) -> None:
        if coarsen < 1:
            raise ValueError(f"coarsen must be >= 1, got {coarsen}")
        if not (math.isfinite(margin) and margin >= 0):
            raise ValueError(f"margin must be a non-negative number of cells, got {margin}")
        self.coarsen = coarsen
        self.margin = float(margin)
        self.reset()

    def reset(self) -> None:
        self._occupied = -1
        self._field: np.ndarray | None = None
        self._factor = 1
        self._complete = True
        self._open: np.ndarray | None = None  # traversable coarse cells, for an incomplete field

    def __call__(self, belief: np.ndarray, goal: np.ndarray, robot: np.ndarray, clearance: float,
                 points: np.ndarray) -> np.ndarray:
        """Cost-to-go in cells at ``points`` (float64 (n, 2); inf where unreachable or NaN)."""
        occupied = int(np.count_nonzero(belief >= core.OCCUPIED_THRESHOLD))
        if self._field is None or occupied != self._occupied or not self._covers(points):
            self._field, self._factor = self._compute(belief, goal, robot, clearance, points)
            self._occupied = occupied
        if self._factor == 1:
            return field_at(self._field, points)
        return coarse_lookup(self._field, self._factor, points)

    def _covers(self, points: np.ndarray) -> bool:
        """Whether the field holds every value the lookup of ``points`` reads (always, once complete)."""
        if self._complete:
            return True
        rows, cols = lookup_cells(self._field.shape, self._factor, points)
        return bool(np.isfinite(self._field[rows, cols])[self._open[rows, cols]].all())

    def _compute(self, belief, goal, robot, clearance, points) -> tuple[np.ndarray, int]:
        f = self.coarsen
        self._complete, self._open = True, None
        if f > 1:
            grid = core.coarsen_obstacles(belief, f)
            rows, cols = lookup_cells(grid.shape, f, np.vstack([robot[None, :], points]))
            targets = np.stack([cols.ravel() + 0.5, rows.ravel() + 0.5], axis=1).astype(np.float64)
            coarse, complete = core.geodesic_field_to(grid, goal / f, targets, self.margin / f, True, 0.0)
            if np.isfinite(coarse_lookup(coarse, f, robot[None, :])[0]):
                self._complete = complete
                self._open = None if complete else grid < core.OCCUPIED_THRESHOLD
                return coarse, f
        full = core.geodesic_field(belief, goal, True, clearance)
        if not np.isfinite(field_at(full, robot[None, :])[0]):
            full = core.geodesic_field(belief, goal, True, 0.0)  # the robot sits in a tight spot
        return full, 1


class VisitedMask:
    """bool (H, W) cells whose centre lies within ``radius`` cells of the driven path (node visited flags are a
    lookup). :meth:`mark` adds a polyline, one window per segment."""

    def __init__(self, shape: tuple[int, int], radius_cells: float) -> None:
        self.mask = np.zeros(shape, dtype=bool)
        self.radius = float(radius_cells)
        self._centres = np.arange(max(shape)) + 0.5  # float64 cell-centre coordinates

    def mark(self, path: np.ndarray) -> None:
        """Mark the cells near the (m, 2) polyline ``path`` (cells); one vertex marks a disk."""
        radius = self.radius
        h, w = self.mask.shape
        segments = zip(path[:-1], path[1:]) if len(path) > 1 else [(path[0], path[0])]
        for a, b in segments:
            (ax, ay), (bx, by) = a.tolist(), b.tolist()  # Python floats: cheaper scalar arithmetic, same values
            c0 = max(int(math.floor(min(ax, bx) - radius)), 0)
            c1 = min(int(math.ceil(max(ax, bx) + radius)) + 1, w)
            r0 = max(int(math.floor(min(ay, by) - radius)), 0)
            r1 = min(int(math.ceil(max(ay, by) + radius)) + 1, h)
            if c0 >= c1 or r0 >= r1:
                continue
            centres = self._centres
            px = centres[c0:c1] - ax  # (w,) cell-centre offsets, broadcast against the (h, 1) rows
            py = centres[r0:r1, None] - ay
            ab = b - a
            ab_x, ab_y = bx - ax, by - ay
            t = px * ab_x + py * ab_y  # (h, w)
            t /= max(float(ab @ ab), 1e-12)
            np.minimum(np.maximum(t, 0.0, out=t), 1.0, out=t)  # clip to the segment
            dx = px - t * ab_x
            dy = py - t * ab_y
            dx *= dx
            dy *= dy
            dx += dy
            self.mask[r0:r1, c0:c1] |= dx <= radius * radius

    def flags(self, points: np.ndarray) -> np.ndarray:
        """bool (n,) for points inside the map (truncation is the floor there)."""
        return self.mask[points[:, 1].astype(np.intp), points[:, 0].astype(np.intp)]


def goal_token(robot: np.ndarray, goal: np.ndarray, window_cells: float, resolution: float,
               goal_distance_clip_m: float) -> np.ndarray:
    """float32 (len(GOAL_FEATURES),): the goal in the context frame, clipped to the window border when outside."""
    rel = (goal - robot) / (window_cells / 2.0)
    gap = float(np.hypot(*(goal - robot)))
    unit = (goal - robot) / gap if gap > 1e-9 else np.zeros(2)
    inside = float(abs(rel[0]) <= 1.0 and abs(rel[1]) <= 1.0)
    return np.array(
        [np.clip(rel[0], -1, 1), np.clip(rel[1], -1, 1), unit[0], unit[1],
         min(gap * resolution / goal_distance_clip_m, 1.0), inside], dtype=np.float32)


class ObservationBuilder:
    """Builds :class:`NavEnv` observations (see its docstring for the fields) for one map resolution.

    ``config`` fixes the observation (sensor range, K, k, window, feature set, normalisation); ``resolution`` is
    the map's (metres per cell). Call :meth:`new_episode` when the goal changes.
    """

    def __init__(self, config: NavConfig, resolution: float) -> None:
        if not (resolution > 0 and math.isfinite(resolution)):
            raise ValueError(f"resolution must be a positive finite number, got {resolution!r}")
        self.config = config
        self.resolution = float(resolution)
        self.feature_names = NODE_FEATURE_SETS[config.node_features]
        self.extended = config.node_features == "extended"
        self.range_cells = config.sensor_range_m / resolution
        self.local_cells = config.local_radius_m / resolution
        self.success_cells = config.success_radius_m / resolution
        self.window_cells = max(int(round(config.context_window_m / resolution)), 1)
        self.clearance = clearance_cells(config.robot_radius_m, resolution)
        self.cost_to_go = OptimisticCostToGo() if self.extended else None

    def new_episode(self) -> None:
        if self.cost_to_go is not None:
            self.cost_to_go.reset()

    def build(self, belief: np.ndarray, frontier: np.ndarray, visited: VisitedMask, robot: np.ndarray,
              goal: np.ndarray, seed: int, timings: dict[str, float] | None = None) -> tuple[dict, NodeSet]:
        """The observation dict and its :class:`NodeSet`. ``seed`` seeds the candidate draw; ``timings`` (if given)
        receives seconds per stage."""
        cfg = self.config
        k = cfg.num_candidates
        k_max = cfg.max_nodes
        timings = {} if timings is None else timings

        t = time.perf_counter()
        cand = core.sample_waypoints(belief, robot, self.local_cells, k, self.clearance, seed)
        cand = np.asarray(cand, dtype=np.float64).reshape(-1, 2)
        goal_gap = float(np.hypot(*(goal - robot)))
        goal_node = goal_gap <= self.local_cells and (
            goal_gap <= self.success_cells or core.line_of_sight(belief, robot, goal)
        )
        timings["sample"] = time.perf_counter() - t

        # Valid slots: the robot, the candidates, then the goal in the last slot; `points` lists them in that order.
        n_cand = len(cand)
        n = 1 + n_cand + int(goal_node)
        points = np.empty((n, 2))
        points[0] = robot
        points[1 : 1 + n_cand] = cand
        node_xy = np.full((k_max, 2), np.nan)
        node_xy[: 1 + n_cand] = points[: 1 + n_cand]
        slots = np.arange(n)
        if goal_node:
            points[n - 1] = goal
            node_xy[k_max - 1] = goal
            slots[n - 1] = k_max - 1

        t = time.perf_counter()
        adjacency = np.zeros((k_max, k_max), dtype=np.int8)
        if n > 1:
            edges = np.asarray(core.knn_graph(points, cfg.knn_k, belief)).reshape(-1, 2)
            if len(edges):
                i, j = (slots[edges[:, 0]], slots[edges[:, 1]]) if goal_node else (edges[:, 0], edges[:, 1])
                adjacency[i, j] = 1
                adjacency |= adjacency.T.copy()  # symmetric: one scatter and a transpose beat two scatters
        timings["graph"] = time.perf_counter() - t

        t = time.perf_counter()
        utility = core.count_visible_mask(belief, points, frontier, self.range_cells)
        timings["utility"] = time.perf_counter() - t

        t = time.perf_counter()
        context = core.render_context(belief, robot, self.window_cells, cfg.context_size,
                                      keep_obstacles=cfg.context_obstacles == "keep")
        goal_row = goal_token(robot, goal, self.window_cells, self.resolution, cfg.goal_distance_clip_m)
        timings["context"] = time.perf_counter() - t

        t = time.perf_counter()
        rows = np.zeros((n, len(self.feature_names)))  # float64, cast once into the float32 observation
        to_goal = goal - points
        dist = np.hypot(to_goal[:, 0], to_goal[:, 1])
        dist_col = dist[:, None]
        if dist.min() > 1e-9:  # the usual case; `where` is slow, and only a node at the goal needs it (0 there)
            np.divide(to_goal, dist_col, out=rows[:, 0:2])
        else:
            np.divide(to_goal, dist_col, out=rows[:, 0:2], where=dist_col > 1e-9)
        np.minimum(utility / cfg.utility_norm, 1.0, out=rows[:, 2])
        rows[:, 3] = visited.flags(points)
        rel = (points - robot) / (self.window_cells / 2.0)
        np.minimum(np.maximum(rel, -1.0, out=rel), 1.0, out=rows[:, 4:6])  # clip to the context window
        np.minimum(dist * (self.resolution / cfg.goal_distance_clip_m), 1.0, out=rows[:, 6])
        rows[0, 7] = 1.0  # slot 0 is the robot
        cost = None
        if self.extended:
            h = self.cost_to_go(belief, goal, robot, self.clearance, points)
            rows[:, 9], rows[:, 10] = cost_to_go_features(h, self.resolution / cfg.goal_distance_clip_m,
                                                          2.0 * self.local_cells)
            cost = np.full(k_max, np.inf)
            cost[slots] = h
        feats = np.zeros((k_max, len(self.feature_names)), dtype=np.float32)
        node_mask = np.zeros(k_max, dtype=np.int8)
        n_front = 1 + n_cand  # robot and candidates fill the first slots
        feats[:n_front] = rows[:n_front]
        node_mask[:n_front] = 1
        if goal_node:
            rows[n - 1, 8] = 1.0
            feats[k_max - 1] = rows[n - 1]
            node_mask[k_max - 1] = 1
        action_mask = node_mask.copy()
        # the robot is a valid action only when boxed in (no other node): staying and scanning again is the only move
        action_mask[0] = 1 if n == 1 else 0
        timings["features"] = time.perf_counter() - t

        node_utility = np.zeros(k_max)
        node_utility[slots] = utility
        obs = {
            "context": np.asarray(context, dtype=np.float32).reshape(1, cfg.context_size, cfg.context_size),
            "goal": goal_row,
            "nodes": feats,
            "node_mask": node_mask,
            "action_mask": action_mask.copy(),
            "adjacency": adjacency.copy(),
            "robot_index": np.int64(0),
        }
        return obs, NodeSet(node_xy, node_utility, adjacency, action_mask, cost)

