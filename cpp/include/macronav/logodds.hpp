/// @file logodds.hpp
/// @brief Probabilistic 2-D occupancy: planar scans update a float32 log-odds grid in place.
///
/// A beam from `origin` to an endpoint lowers the log-odds of every cell it crosses (`l_miss < 0`) and raises the
/// endpoint cell (`l_hit > 0`); values are clamped to `[l_min, l_max]` after each update, as OctoMap does. Within one
/// scan a cell is updated once, and a hit beats a miss. Log-odds 0 means "never observed".
#pragma once

#include <cstddef>
#include <cstdint>

#include "macronav/grid.hpp"

namespace macronav {

/// Log-odds increments and clamping bounds (defaults: OctoMap's 0.7 / 0.4 hit / miss and 0.12 / 0.97 clamps).
struct LogOddsParams {
  double l_hit = 0.8472978603872037;    ///< added at a beam's endpoint (logit 0.7), >= 0
  double l_miss = -0.4054651081081644;  ///< added along a beam (logit 0.4), <= 0
  double l_min = -1.9924301646902063;   ///< lower clamp (logit 0.12), <= 0
  double l_max = 3.4760986898352733;    ///< upper clamp (logit 0.97), >= 0
};

/// An endpoint closer than this (cells) to a cell edge it is moving towards counts for the cell beyond the edge:
/// 2^-12, a few times the lattice unit of raycast.hpp, which bounds how far a cast_rays range lands from its edge.
constexpr double kScanEdgeTolerance = 1.0 / 4096.0;

/// Inserts one planar scan. `endpoints` are `n` points in cell units; a non-finite endpoint is a dropped beam and
/// is skipped. Beam `i` updates the cells of the supercover traversal of `origin -> endpoints[i]` (the
/// line-of-sight rule of raycast.hpp, the same cells line_of_sight() checks): a miss for each, then a hit for the
/// endpoint's cell unless `hits` is given and `hits[i]` is 0.
/// - A beam longer than `max_range` (cells) is cut there and scores no hit.
/// - The walk stops at the map border. An endpoint far outside the map (any size, up to the largest double) is
///   first moved back along its beam to 2 cells outside the map, so no beam is dropped; it scores no hit.
/// - An endpoint on a cell edge (within kScanEdgeTolerance before it) counts for the cell the beam enters there,
///   so ranges "to the first occupied cell", as cast_rays reports them, hit that cell: the traversal goes on over
///   that edge (or corner, with the corner rule) and the last cell scores the hit.
/// `origin` must lie inside the grid.
/// Returns the number of cells updated. Throws InvalidArgument for bad parameters.
std::size_t insert_scan(FloatView logodds, const Point& origin, const Point* endpoints, std::size_t n,
                        double max_range, const LogOddsParams& params = {}, const std::uint8_t* hits = nullptr);

/// Log-odds -> ROS occupancy: exactly 0 -> -1 (unknown), else `round(100 * p)` with `p = 1 / (1 + exp(-l))`.
/// `out` must have the shape of `logodds`.
void logodds_to_grid(ConstFloatView logodds, OccupancyView out);

}  // namespace macronav
