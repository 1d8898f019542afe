/// @file sampling.hpp
/// @brief Seeded, collision-free, reachable waypoint sampling around the robot.
#pragma once

#include <cstdint>
#include <vector>

#include "macronav/grid.hpp"
#include "macronav/random.hpp"

namespace macronav {

/// Parameters of sample_waypoints.
struct SamplingOptions {
  /// Disk radius (cells, >= 0): a cell is in the disk when its centre is within `radius` of the centre.
  double radius = 15.0;
  /// Most points returned (>= 1).
  int k = 20;
  /// Minimum distance_to_obstacle (cells, >= 0) of a candidate cell; unknown cells and the map border
  /// count as obstacles (DistanceOptions defaults).
  double clearance = 0.0;
  /// RNG seed; the same seed and inputs give the same points everywhere.
  std::uint64_t seed = 0;
};

/// Cells (as `(x, y)` centres) a waypoint may be drawn from: inside the disk, known free (0 <= v < 25),
/// clearance at least `opts.clearance`, and 4-connected to the centre's cell through such cells within the
/// disk. The flood fill starts at the centre's cell whatever it holds (the robot stands there, so it may
/// lack clearance or even be unknown); that cell is itself a candidate only when it qualifies. Cells are
/// listed in row-major order. Only the disk's bounding box plus a clearance margin is touched.
/// @throws InvalidArgument for an empty grid, a centre outside the map, or a negative/non-finite
///         radius or clearance.
std::vector<Point> waypoint_candidates(ConstOccupancyView belief, const Point& center, double radius,
                                       double clearance);

/// Up to `opts.k` distinct candidate cells (see waypoint_candidates), drawn uniformly without replacement,
/// returned as cell centres in draw order. Fewer than `k` only when fewer candidates exist. The draw is a
/// partial Fisher-Yates shuffle of the row-major candidate list driven by SplitMix64(seed).
/// @throws InvalidArgument as waypoint_candidates, and for `k <= 0`.
std::vector<Point> sample_waypoints(ConstOccupancyView belief, const Point& center, const SamplingOptions& opts);

}  // namespace macronav
