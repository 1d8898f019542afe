/// @file frontiers.hpp
/// @brief Frontier cells (known free next to unknown) and their 8-connected clusters.
#pragma once

#include <cstdint>
#include <vector>

#include "macronav/grid.hpp"

namespace macronav {

/// Writes the frontier mask of `belief` into `out` (`rows * cols` bytes, 1 = frontier): a cell is a frontier
/// when it is known free (`is_free`) and at least one of its 8 neighbours is unknown (`is_unknown`). Cells beyond
/// the map border are not neighbours. @throws InvalidArgument for an empty grid.
void frontier_mask(ConstOccupancyView belief, std::uint8_t* out);

/// Convenience overload returning the mask as a vector.
std::vector<std::uint8_t> frontier_mask(ConstOccupancyView belief);

/// Frontier clusters of a belief map.
struct Frontiers {
  std::vector<std::int32_t> cells;   ///< (M, 2) row-major `(x, y)` = `(col, row)`, in raster order (row, then col)
  std::vector<std::int32_t> labels;  ///< (M,) cluster of each cell, 0..C-1
  std::vector<std::int32_t> sizes;   ///< (C,) number of cells per cluster
  std::vector<double> centroids;     ///< (C, 2) mean `(x, y)` of the cluster's cell centres (cell units)
  std::size_t num_cells() const noexcept { return labels.size(); }
  std::size_t num_clusters() const noexcept { return sizes.size(); }
};

/// Clusters the frontier cells by 8-connectivity (OpenCV `connectedComponentsWithStats`).
/// Clusters with fewer than `min_cluster_size` cells are dropped. Clusters are numbered in the raster order of
/// their first cell, so the result is deterministic. @throws InvalidArgument for an empty grid or
/// `min_cluster_size < 1`.
Frontiers frontiers(ConstOccupancyView belief, int min_cluster_size = 1);

}  // namespace macronav
