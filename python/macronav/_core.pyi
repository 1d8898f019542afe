"""Type stubs of the compiled map core ``macronav._core`` (re-exported as ``macronav.core``).

Written by hand from the bindings (bindings/*.cpp), which take ``object`` arguments so that they can check and
name every bad input themselves; tests/python/test_core_stub.py checks that the names here are the module's.
Conventions: grids are int8 C-contiguous ``(H, W)`` (UNKNOWN -1, FREE 0, OCCUPIED 100); points are float64
``(x, y)`` in cell units; see docs/method.md.
"""

import os
from collections.abc import Sequence
from typing import Literal, Protocol, SupportsFloat, SupportsIndex

import numpy as np
import numpy.typing as npt

__version__: str

UNKNOWN: int
FREE: int
OCCUPIED: int
FREE_THRESHOLD: int
OCCUPIED_THRESHOLD: int

_Float = SupportsFloat | SupportsIndex
_Int = SupportsIndex
_Path = str | os.PathLike[str]
_Point = npt.ArrayLike  # (x, y), two finite numbers
_Points = npt.ArrayLike  # (n, 2) float
_Grid = npt.NDArray[np.int8]  # (H, W) occupancy, C-contiguous
_KnnMethod = Literal["auto", "brute", "kdtree"]

class _GridSpec(Protocol):
    """Anything with a grid's shape, resolution (m/cell) and origin (x, y) in metres, e.g. maps.GridMap."""

    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def resolution(self) -> float: ...
    @property
    def origin(self) -> Sequence[float]: ...

class Frontiers:
    """8-connected frontier clusters (see frontiers())."""

    @property
    def cells(self) -> npt.NDArray[np.int32]: ...
    @property
    def labels(self) -> npt.NDArray[np.int32]: ...
    @property
    def sizes(self) -> npt.NDArray[np.int32]: ...
    @property
    def centroids(self) -> npt.NDArray[np.float64]: ...

class OccupancyMap3D:
    """3-D occupancy map wrapping octomap::OcTree (metres)."""

    def __init__(
        self,
        resolution: _Float,
        prob_hit: _Float = 0.7,
        prob_miss: _Float = 0.4,
        clamp_min: _Float = 0.1192,
        clamp_max: _Float = 0.971,
        occupancy_threshold: _Float = 0.5,
    ) -> None: ...
    @property
    def resolution(self) -> float: ...
    @property
    def num_leaves(self) -> int: ...
    def insert_point_cloud(self, points: npt.ArrayLike, origin: npt.ArrayLike, max_range: _Float = -1.0) -> None: ...
    def probability(self, point: npt.ArrayLike) -> float: ...
    def project(self, z_min: _Float, z_max: _Float, spec: _GridSpec) -> npt.NDArray[np.int8]: ...
    def save(self, path: _Path) -> None: ...
    @staticmethod
    def load(path: _Path) -> OccupancyMap3D: ...

# Raycasting and line of sight
def simulate_scan(truth: _Grid, belief: _Grid, origin: _Point, max_range: _Float, n_beams: _Int = 720) -> int: ...
def cast_rays(
    truth: _Grid,
    origin: _Point,
    max_range: _Float,
    n_beams: _Int = 720,
    range_noise: _Float = 0.0,
    dropout: _Float = 0.0,
    seed: _Int = 0,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]: ...
def line_of_sight(grid: _Grid, a: _Point, b: _Point) -> bool: ...
def line_of_sight_many(grid: _Grid, a: _Points, b: _Points) -> npt.NDArray[np.bool_]: ...
def count_visible(grid: _Grid, points: _Points, targets: _Points, max_range: _Float) -> npt.NDArray[np.int32]: ...
def count_visible_mask(
    grid: _Grid, points: _Points, mask: npt.ArrayLike, max_range: _Float
) -> npt.NDArray[np.int32]: ...

# Log-odds and 3-D sensing
def insert_scan(
    logodds: npt.NDArray[np.float32],
    origin: _Point,
    endpoints: _Points,
    max_range: _Float,
    l_hit: _Float = 0.8472978603872037,
    l_miss: _Float = -0.4054651081081644,
    l_min: _Float = -1.9924301646902063,
    l_max: _Float = 3.4760986898352733,
    hits: npt.ArrayLike | None = None,
) -> int: ...
def logodds_to_grid(logodds: npt.NDArray[np.float32]) -> npt.NDArray[np.int8]: ...
def simulate_lidar_3d(
    grid: _Grid,
    resolution: _Float,
    origin: _Point,
    sensor: npt.ArrayLike,
    n_azimuth: _Int = 360,
    elevations_deg: Sequence[_Float] = ...,
    max_range: _Float = 20.0,
    wall_height: _Float = 2.5,
    floor: bool = True,
    range_noise: _Float = 0.0,
    dropout: _Float = 0.0,
    seed: _Int = 0,
) -> npt.NDArray[np.float64]: ...

# Frontiers, clearance, geodesics
def frontier_mask(belief: _Grid) -> npt.NDArray[np.bool_]: ...
def frontiers(belief: _Grid, min_cluster_size: _Int = 1) -> Frontiers: ...
def distance_to_obstacle(
    grid: _Grid, unknown_is_obstacle: bool = True, border_is_obstacle: bool = True
) -> npt.NDArray[np.float32]: ...
def geodesic_field(
    grid: _Grid, goal: _Point, unknown_is_free: bool = False, clearance: _Float = 0.0
) -> npt.NDArray[np.float32]: ...
def geodesic_field_to(
    grid: _Grid, goal: _Point, targets: _Points, margin: _Float = 0.0, unknown_is_free: bool = False,
    clearance: _Float = 0.0,
) -> tuple[npt.NDArray[np.float32], bool]: ...
def coarsen_obstacles(grid: _Grid, factor: _Int) -> npt.NDArray[np.int8]: ...
def shortest_path(
    field: npt.NDArray[np.float32], start: _Point, goal: _Point | None = None
) -> npt.NDArray[np.float64]: ...
def path_length(points: _Points) -> float: ...

# Sampling, graphs, context images
def sample_waypoints(
    belief: _Grid, center: _Point, radius: _Float, k: _Int, clearance: _Float = 0.0, seed: _Int = 0
) -> npt.NDArray[np.float64]: ...
def knn_neighbours(points: _Points, k: _Int, method: _KnnMethod = "auto") -> npt.NDArray[np.int32]: ...
def knn_graph(points: _Points, k: _Int, grid: _Grid, method: _KnnMethod = "auto") -> npt.NDArray[np.int32]: ...
def render_context(
    belief: _Grid, center: _Point, window: _Int, size: _Int, keep_obstacles: bool = False
) -> npt.NDArray[np.float32]: ...

# Procedural maps
def generate_map(
    width: _Int, height: _Int, seed: _Int, style: str = "dungeon", **kwargs: _Float
) -> npt.NDArray[np.int8]: ...
def map_styles() -> list[str]: ...
def map_style_defaults(style: str) -> dict[str, float]: ...

# Image files
def read_image(path: _Path) -> npt.NDArray[np.uint8]: ...
def write_image(path: _Path, image: npt.ArrayLike) -> None: ...
