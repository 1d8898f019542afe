#include "macronav/logodds.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

#include "macronav/raycast.hpp"

namespace macronav {

namespace {

// Cells outside the map that a clipped beam still reaches (see insert_scan).
constexpr double kClipMargin = 2.0;

void check_params(const LogOddsParams& p, double max_range) {
  auto finite = [](double v) { return std::isfinite(v); };
  if (!(finite(max_range) && max_range > 0)) throw InvalidArgument("max_range: expected a positive finite number");
  if (!(finite(p.l_hit) && p.l_hit >= 0)) throw InvalidArgument("l_hit: expected a finite number >= 0");
  if (!(finite(p.l_miss) && p.l_miss <= 0)) throw InvalidArgument("l_miss: expected a finite number <= 0");
  if (!(finite(p.l_min) && p.l_min <= 0)) throw InvalidArgument("l_min: expected a finite number <= 0");
  if (!(finite(p.l_max) && p.l_max >= 0)) throw InvalidArgument("l_max: expected a finite number >= 0");
  if (!(p.l_min < p.l_max)) throw InvalidArgument("l_min: must be below l_max");
}

}  // namespace

std::size_t insert_scan(FloatView logodds, const Point& origin, const Point* endpoints, std::size_t n,
                        double max_range, const LogOddsParams& params, const std::uint8_t* hits) {
  require_nonempty(logodds, "logodds");
  require_inside(logodds, origin, "origin");
  check_params(params, max_range);
  enum : std::uint8_t { kUntouched = 0, kMiss = 1, kHit = 2 };
  // Per-thread scratch, all kUntouched between calls (only touched entries are reset), so a scan costs
  // O(cells crossed) rather than O(grid).
  thread_local std::vector<std::uint8_t> state;
  thread_local std::vector<std::size_t> touched;
  if (state.size() < logodds.size()) state.assign(logodds.size(), kUntouched);
  touched.clear();
  auto mark = [&](std::size_t idx, std::uint8_t s) {
    if (state[idx] == kUntouched) touched.push_back(idx);
    state[idx] = std::max(state[idx], s);
  };
  const double cols = logodds.cols, rows = logodds.rows;
  for (std::size_t i = 0; i < n; ++i) {
    Point end = endpoints[i];
    if (!std::isfinite(end.x()) || !std::isfinite(end.y())) continue;  // dropped beam
    bool hit = hits == nullptr || hits[i] != 0;
    Point d = end - origin;  // finite: the origin lies in the map
    const double scale = std::max(std::fabs(d.x()), std::fabs(d.y()));
    const Point dir = scale > 0 ? Point(d / scale).normalized() : Point(0, 0);  // no overflow for huge endpoints
    if (std::hypot(d.x() / 2, d.y() / 2) > max_range / 2) {  // halves: no overflow near DBL_MAX either
      d = dir * max_range;
      end = origin + d;
      hit = false;
    }
    // An endpoint far outside the map is moved back along the beam to kClipMargin cells outside it: the cells in
    // the map are those of the original beam (up to rounding) and the end cell, outside, scores nothing.
    if (end.x() < -kClipMargin || end.y() < -kClipMargin || end.x() > cols + kClipMargin ||
        end.y() > rows + kClipMargin) {
      double t = 1.0;
      if (d.x() != 0) t = std::min(t, ((d.x() > 0 ? cols + kClipMargin : -kClipMargin) - origin.x()) / d.x());
      if (d.y() != 0) t = std::min(t, ((d.y() > 0 ? rows + kClipMargin : -kClipMargin) - origin.y()) / d.y());
      end = origin + t * d;
      hit = false;
    }
    std::ptrdiff_t last = -1;
    auto miss = [&](std::ptrdiff_t idx) {
      mark(static_cast<std::size_t>(idx), kMiss);
      last = idx;
      return true;
    };
    const int cols_i = logodds.cols, rows_i = logodds.rows;
    if (SupercoverSegment(origin, end).walk_map(cols_i, rows_i, miss) != SupercoverSegment::WalkEnd::kReachedEnd)
      continue;  // left the map: no end cell
    // An endpoint just short of a cell edge it moves towards belongs to the cell beyond (ranges "to the first
    // occupied cell", as cast_rays reports them, land on either side of the edge): the traversal goes on to the
    // cell entered within kScanEdgeTolerance, with the same corner rule.
    const Point beyond = end + dir * kScanEdgeTolerance;
    if (std::floor(beyond.x()) != std::floor(end.x()) || std::floor(beyond.y()) != std::floor(end.y())) {
      bool first = true;
      const auto tail = SupercoverSegment(end, beyond).walk_map(cols_i, rows_i, [&](std::ptrdiff_t idx) {
        if (!first) miss(idx);
        first = false;
        return true;
      });
      if (tail != SupercoverSegment::WalkEnd::kReachedEnd) continue;
    }
    if (hit) mark(static_cast<std::size_t>(last), kHit);
  }
  const float lo = static_cast<float>(params.l_min), hi = static_cast<float>(params.l_max);
  const float l_hit = static_cast<float>(params.l_hit), l_miss = static_cast<float>(params.l_miss);
  for (std::size_t idx : touched) {
    float& v = logodds.data[idx];
    v = std::clamp(v + (state[idx] == kHit ? l_hit : l_miss), lo, hi);
    state[idx] = kUntouched;
  }
  return touched.size();
}

void logodds_to_grid(ConstFloatView logodds, OccupancyView out) {
  require_nonempty(logodds, "logodds");
  if (out.rows != logodds.rows || out.cols != logodds.cols) throw InvalidArgument("out: must match the logodds shape");
  for (std::size_t i = 0; i < logodds.size(); ++i) {
    const float l = logodds.data[i];
    if (l == 0.0f || std::isnan(l)) {
      out.data[i] = kUnknown;
      continue;
    }
    const double p = 1.0 / (1.0 + std::exp(-static_cast<double>(l)));
    out.data[i] = static_cast<std::int8_t>(std::clamp(std::lround(100.0 * p), 0L, 100L));
  }
}

}  // namespace macronav
