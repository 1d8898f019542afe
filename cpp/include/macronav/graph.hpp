/// @file graph.hpp
/// @brief k-nearest-neighbour graphs of waypoints, pruned by line of sight.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "macronav/grid.hpp"

namespace macronav {

/// How knn_neighbours() finds neighbours. Both give identical results.
enum class KnnMethod {
  kAuto,        ///< brute force up to kKnnBruteForceMaxPoints points, k-d tree above
  kBruteForce,  ///< all pairs, O(n^2)
  kKdTree,      ///< nanoflann k-d tree, then an exact radius pass for ties
};

/// Point count up to which KnnMethod::kAuto uses brute force.
constexpr std::size_t kKnnBruteForceMaxPoints = 256;

/// Largest accepted |coordinate| of a kNN point (cell units). Far beyond any map, and small enough that squared
/// distances never overflow a double (coordinates near 1e154 made them infinite and the k-d tree search empty).
constexpr double kKnnMaxCoordinate = 1e12;

/// The `min(k, n-1)` nearest other points of each point, `n * min(k, n-1)` indices, row `i` sorted nearest first.
/// Distances are Euclidean; ties are broken by the smaller index, so results are the same for every method and
/// duplicate points are each other's neighbours. @throws InvalidArgument for k <= 0, non-finite points or a
/// coordinate beyond kKnnMaxCoordinate.
std::vector<std::int32_t> knn_neighbours(const Point* points, std::size_t n, int k,
                                         KnnMethod method = KnnMethod::kAuto);

/// kNN graph with line of sight: the undirected edges `{i, j}`, `i < j`, where `j` is among the `k` nearest
/// neighbours of `i` (knn_neighbours) or `i` among those of `j`, and `line_of_sight(grid, points[i], points[j])`
/// holds (occupied and unknown cells block; points outside the map have no edges). Sorted lexicographically.
std::vector<std::array<std::int32_t, 2>> knn_graph(const Point* points, std::size_t n, int k,
                                                   ConstOccupancyView grid, KnnMethod method = KnnMethod::kAuto);

}  // namespace macronav
