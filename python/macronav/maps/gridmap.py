"""``GridMap``: an occupancy grid with its metric frame (resolution and origin)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DUNGEON_RESOLUTION = 0.2  # m/cell of dungeon-nav maps (docs/method.md §2)


@dataclass
class GridMap:
    """An int8 occupancy grid (docs/method.md §2 values) with its metric frame.

    Fields:
        grid: int8 ``(H, W)``, C-contiguous; row = y, col = x in cell units (``-1`` unknown, ``0`` free,
            ``100`` occupied).
        resolution: metres per cell (> 0).
        origin: ``(x, y)`` in metres of the lower-left corner of cell ``(0, 0)`` (ROS map_server ``origin``).
        origin_yaw: rotation (radians) of the grid about ``origin``, the third ``origin`` value of map_server;
            0 for nearly every map.
    """

    grid: np.ndarray
    resolution: float = DUNGEON_RESOLUTION
    origin: tuple[float, float] = (0.0, 0.0)
    origin_yaw: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.grid, np.ndarray):
            raise TypeError(f"grid: expected a numpy.ndarray, got {type(self.grid).__name__}")
        if self.grid.dtype != np.int8:
            raise TypeError(f"grid: expected dtype int8, got {self.grid.dtype}")
        if self.grid.ndim != 2 or self.grid.size == 0:
            raise ValueError(f"grid: expected a non-empty 2-D array (H, W), got shape {self.grid.shape}")
        if not self.grid.flags.c_contiguous:
            raise ValueError("grid: expected a C-contiguous array (use numpy.ascontiguousarray)")
        res = float(self.resolution)
        if not (math.isfinite(res) and res > 0):
            raise ValueError(f"resolution: expected a positive finite number of metres per cell, got {self.resolution!r}")
        self.resolution = res
        try:
            ox, oy = (float(v) for v in self.origin)
        except (TypeError, ValueError):
            raise ValueError(f"origin: expected (x, y) in metres, got {self.origin!r}") from None
        if not (math.isfinite(ox) and math.isfinite(oy)):
            raise ValueError(f"origin: coordinates must be finite, got {self.origin!r}")
        self.origin = (ox, oy)
        self.origin_yaw = float(self.origin_yaw)
        if not math.isfinite(self.origin_yaw):
            raise ValueError(f"origin_yaw: expected a finite angle, got {self.origin_yaw!r}")

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` of the grid."""
        return (int(self.grid.shape[0]), int(self.grid.shape[1]))

    @property
    def height(self) -> int:
        return self.shape[0]

    @property
    def width(self) -> int:
        return self.shape[1]

    def world_to_cell(self, xy) -> np.ndarray:
        """World metres ``(..., 2)`` -> cell units ``(..., 2)`` (float64, ``(x, y)`` = ``(col, row)`` direction)."""
        p = np.asarray(xy, dtype=np.float64)
        if p.shape[-1:] != (2,):
            raise ValueError(f"xy: expected shape (..., 2), got {p.shape}")
        d = p - np.asarray(self.origin)
        c, s = math.cos(self.origin_yaw), math.sin(self.origin_yaw)
        local = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
        return local / self.resolution

    def cell_to_world(self, xy) -> np.ndarray:
        """Cell units ``(..., 2)`` -> world metres ``(..., 2)`` (inverse of ``world_to_cell``)."""
        p = np.asarray(xy, dtype=np.float64)
        if p.shape[-1:] != (2,):
            raise ValueError(f"xy: expected shape (..., 2), got {p.shape}")
        local = p * self.resolution
        c, s = math.cos(self.origin_yaw), math.sin(self.origin_yaw)
        world = np.stack([c * local[..., 0] - s * local[..., 1], s * local[..., 0] + c * local[..., 1]], axis=-1)
        return world + np.asarray(self.origin)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridMap):
            return NotImplemented
        return (
            self.grid.shape == other.grid.shape
            and bool(np.array_equal(self.grid, other.grid))
            and self.resolution == other.resolution
            and self.origin == other.origin
            and self.origin_yaw == other.origin_yaw
        )
