/// @file distance.hpp
/// @brief Exact Euclidean distance from every cell to the nearest blocking cell (clearance maps).
///
/// Computed by OpenCV's `distanceTransform(DIST_L2, DIST_MASK_PRECISE)`, the exact separable algorithm of
/// P. F. Felzenszwalb and D. P. Huttenlocher, "Distance Transforms of Sampled Functions", Theory of Computing 8, 2012.
#pragma once

#include "macronav/grid.hpp"

namespace macronav {

/// Which cells count as obstacles for a distance transform.
struct DistanceOptions {
  /// Unknown cells (v < 0) block, as occupied cells (v >= 65) always do. Free and intermediate
  /// (25..64) cells never block.
  bool unknown_is_obstacle = true;
  /// The outside of the map blocks: it acts as a ring of blocking cells around the grid, so a cell in
  /// the first or last row/column is at most 1 cell from an obstacle. A robot cannot leave the map.
  bool border_is_obstacle = true;
};

/// True when `v` blocks under `opts` (the map border aside).
constexpr bool is_blocking(std::int8_t v, const DistanceOptions& opts) noexcept {
  return is_occupied(v) || (opts.unknown_is_obstacle && is_unknown(v));
}

/// Euclidean distance (cells) from each cell centre to the nearest blocking cell centre, written to `out`
/// (same shape as `grid`). Blocking cells hold 0. When nothing blocks (no blocking cell and the border
/// not blocking) every cell holds +inf. Exact (OpenCV `distanceTransform`, `DIST_L2`, `DIST_MASK_PRECISE`).
/// @throws InvalidArgument when the grid is empty or the shapes differ.
void distance_to_obstacle(ConstOccupancyView grid, FloatView out, const DistanceOptions& opts = {});

/// As above, returning a new grid.
Grid<float> distance_to_obstacle(ConstOccupancyView grid, const DistanceOptions& opts = {});

/// Distance transform of the window of cells `[row0, row0 + rows) x [col0, col0 + cols)` only, which may
/// extend past the map (cells outside the map block when `opts.border_is_obstacle`). Blocking cells
/// of the map outside the window are ignored, so a value `d` is exact when `d` is at most the distance
/// from the cell to the window edge, and a lower bound of the true distance otherwise. Cheap local
/// clearance: a window with a margin of `ceil(c) + 1` cells decides `distance >= c` exactly for the cells
/// inside the margin. `out` must hold `rows * cols` floats (row-major).
/// @throws InvalidArgument when the window is empty.
void distance_to_obstacle_window(ConstOccupancyView grid, int row0, int col0, int rows, int cols, float* out,
                                 const DistanceOptions& opts = {});

}  // namespace macronav
