/// @file geodesic.hpp
/// @brief Geodesic distance fields (fast marching) and shortest paths down them.
///
/// The field solves the eikonal equation |grad T| = 1 with the fast marching method of J. A. Sethian, "A fast
/// marching level set method for monotonically advancing fronts", PNAS 93(4), 1996, using the second-order upwind
/// scheme of J. A. Sethian, "Level Set Methods and Fast Marching Methods", Cambridge University Press, 1999, §8.
#pragma once

#include <optional>
#include <vector>

#include "macronav/grid.hpp"

namespace macronav {

/// Parameters of geodesic_field.
struct GeodesicOptions {
  /// Unknown cells (v < 0) are traversable (optimistic planning). Known-free cells (0 <= v < 25) always are;
  /// occupied and intermediate (25..64) cells never are.
  bool unknown_is_free = false;
  /// Cells whose distance_to_obstacle (obstacles: occupied, unknown unless `unknown_is_free`, and the map
  /// border) is below `clearance` cells are blocked too. The goal cell stays a source if it is traversable.
  double clearance = 0.0;
};

/// Radius (cells) around the goal inside which cells with a straight, traversable segment to the goal get
/// their exact Euclidean distance before marching starts (removes the point-source error of fast marching).
constexpr double kGeodesicExactRadius = 5.0;

/// Shortest collision-free path length (cells) from each cell centre to `goal`, written to `out` (same shape).
/// Second-order fast marching (4-neighbour upwind stencil, 4-ary heap) over traversable cells, seeded by
/// the exact distances of kGeodesicExactRadius; movement is 4-connected (no squeezing between diagonal
/// obstacles). Blocked and unreachable cells hold +inf; everything is +inf when the goal cell is not
/// traversable. On an open map the relative error to the Euclidean distance is well below 1% (see tests).
/// @throws InvalidArgument for an empty grid, a goal outside the map, a bad clearance, or a shape mismatch.
void geodesic_field(ConstOccupancyView grid, const Point& goal, FloatView out, const GeodesicOptions& opts = {});

/// As above, returning a new grid.
Grid<float> geodesic_field(ConstOccupancyView grid, const Point& goal, const GeodesicOptions& opts = {});

/// What a bounded march (geodesic_field_to) computed.
struct GeodesicReach {
  /// Every reachable cell was accepted: the field equals geodesic_field's, +inf meaning unreachable.
  bool complete = true;
  /// The largest accepted value: every cell with a smaller geodesic distance holds it exactly.
  double horizon = 0.0;
};

/// geodesic_field, marching only as far as `targets` need: the march stops once the cell of every traversable
/// target is accepted and the front has passed `margin` cells beyond the largest of their values. Accepted
/// cells hold exactly geodesic_field's values (fast marching never revises an accepted cell); the others hold
/// +inf, which means unreachable only when the result is `complete` (a target that cannot be reached makes
/// the march run to the end). Cost grows with the area within the targets' distance of the goal, not the map's.
/// @throws InvalidArgument as geodesic_field, for a target outside the map or a negative or non-finite margin.
GeodesicReach geodesic_field_to(ConstOccupancyView grid, const Point& goal, const std::vector<Point>& targets,
                                double margin, FloatView out, const GeodesicOptions& opts = {});

/// Largest accepted coarsen_obstacles factor.
constexpr int kMaxCoarsenFactor = 1 << 12;

/// Obstacle max-pool for planning on blocks: a `ceil(rows / factor) x ceil(cols / factor)` grid whose cell is
/// kOccupied where any cell of its `factor x factor` block of `grid` is occupied, and kUnknown otherwise (so a
/// field with `unknown_is_free` plans through it, keeping a margin of up to a block from walls). Blocks past
/// the map edge count their missing cells as free.
/// @throws InvalidArgument for an empty grid or `factor` outside `[1, kMaxCoarsenFactor]`.
OccupancyGrid coarsen_obstacles(ConstOccupancyView grid, int factor);

/// Polyline from `start` down `field` to its minimum: steepest descent over the 8 neighbours (a diagonal step
/// only when both side cells are finite), then string pulling, keeping a vertex only where the straight
/// segment would leave the finite cells (supercover test). Consecutive points have line of sight through
/// finite cells. Vertices other than `start` (and `goal`) are cell centres. The path ends at the centre of
/// the cell where descent stops (the goal cell for a geodesic_field output), or at `goal` when given, which
/// must lie in that cell. `start` in that cell gives `[start]` (plus `goal` when given and different).
/// Terminates: every descent step strictly lowers the field value.
/// @throws InvalidArgument for an empty field, `start`/`goal` outside the map, a start cell that is not
///         finite (unreachable), or a goal outside the final cell.
std::vector<Point> shortest_path(ConstFloatView field, const Point& start, const std::optional<Point>& goal = {});

/// Total length of a polyline (sum of segment lengths, cells); 0 for fewer than two points.
double path_length(const std::vector<Point>& path);

}  // namespace macronav
