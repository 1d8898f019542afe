#include "macronav/sampling.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "macronav/distance.hpp"

namespace macronav {

std::vector<Point> waypoint_candidates(ConstOccupancyView belief, const Point& center, double radius,
                                       double clearance) {
  require_nonempty(belief, "belief");
  require_inside(belief, center, "center");
  if (!(std::isfinite(radius) && radius >= 0.0))
    throw InvalidArgument("radius: expected a non-negative finite number, got " + std::to_string(radius));
  if (!(std::isfinite(clearance) && clearance >= 0.0))
    throw InvalidArgument("clearance: expected a non-negative finite number, got " + std::to_string(clearance));

  // Bounding box of the cells whose centre may lie in the disk, clipped to the map (the reach is capped
  // first: a disk wider than the map covers it all, and huge radii must not overflow the int casts).
  const double reach = std::min(radius, static_cast<double>(belief.rows) + belief.cols);
  const int r_lo = std::max(0, static_cast<int>(std::floor(center.y() - reach - 0.5)));
  const int r_hi = std::min(belief.rows - 1, static_cast<int>(std::ceil(center.y() + reach - 0.5)));
  const int c_lo = std::max(0, static_cast<int>(std::floor(center.x() - reach - 0.5)));
  const int c_hi = std::min(belief.cols - 1, static_cast<int>(std::ceil(center.x() + reach - 0.5)));
  const int rows = r_hi - r_lo + 1, cols = c_hi - c_lo + 1;
  const std::size_t n = static_cast<std::size_t>(rows) * cols;

  // Clearance on the box plus a margin only: obstacles further than the margin cannot bring a cell below it.
  std::vector<float> dist;
  int margin = 0;
  if (clearance > 0.0) {
    // Past max(rows, cols) + 2 the padded window holds the whole map and its border ring: exact already.
    margin = static_cast<int>(std::ceil(std::min(clearance, static_cast<double>(std::max(belief.rows, belief.cols) + 2)))) + 1;
    const int drows = rows + 2 * margin, dcols = cols + 2 * margin;
    dist.resize(static_cast<std::size_t>(drows) * dcols);
    distance_to_obstacle_window(belief, r_lo - margin, c_lo - margin, drows, dcols, dist.data());
  }
  const int dcols = cols + 2 * margin;
  const double r2 = radius * radius;

  // 0 = not a candidate, 1 = candidate not reached yet, 2 = reached.
  std::vector<std::uint8_t> state(n, 0);
  for (int r = 0; r < rows; ++r) {
    const double dy = r_lo + r + 0.5 - center.y();
    for (int c = 0; c < cols; ++c) {
      const double dx = c_lo + c + 0.5 - center.x();
      if (dx * dx + dy * dy > r2 || !is_free(belief(r_lo + r, c_lo + c))) continue;
      if (clearance > 0.0 &&
          dist[static_cast<std::size_t>(r + margin) * dcols + (c + margin)] < static_cast<float>(clearance))
        continue;
      state[static_cast<std::size_t>(r) * cols + c] = 1;
    }
  }

  int cr, cc;
  cell_of(center, cr, cc);
  const std::size_t seed_cell = static_cast<std::size_t>(cr - r_lo) * cols + (cc - c_lo);
  std::vector<std::size_t> stack{seed_cell};
  state[seed_cell] = state[seed_cell] == 1 ? 2 : 3;  // 3: the robot's cell, reached but not a candidate
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    const int r = static_cast<int>(i / cols), c = static_cast<int>(i % cols);
    auto visit = [&](std::size_t j) {
      if (state[j] == 1) {
        state[j] = 2;
        stack.push_back(j);
      }
    };
    if (r > 0) visit(i - cols);
    if (r + 1 < rows) visit(i + cols);
    if (c > 0) visit(i - 1);
    if (c + 1 < cols) visit(i + 1);
  }

  std::vector<Point> out;
  for (std::size_t i = 0; i < n; ++i)
    if (state[i] == 2) out.push_back(cell_center(r_lo + static_cast<int>(i / cols), c_lo + static_cast<int>(i % cols)));
  return out;
}

std::vector<Point> sample_waypoints(ConstOccupancyView belief, const Point& center, const SamplingOptions& opts) {
  if (opts.k <= 0) throw InvalidArgument("k: expected a positive integer, got " + std::to_string(opts.k));
  std::vector<Point> cells = waypoint_candidates(belief, center, opts.radius, opts.clearance);
  const std::size_t take = std::min(cells.size(), static_cast<std::size_t>(opts.k));
  SplitMix64 rng(opts.seed);
  for (std::size_t i = 0; i < take; ++i) {
    const std::size_t j = i + static_cast<std::size_t>(rng.below(cells.size() - i));
    std::swap(cells[i], cells[j]);
  }
  cells.resize(take);
  return cells;
}

}  // namespace macronav
