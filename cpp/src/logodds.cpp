#include "macronav/logodds.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace macronav {

namespace {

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
  int r0, c0;
  cell_of(origin, r0, c0);
  constexpr double inf = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    Point end = endpoints[i];
    if (!std::isfinite(end.x()) || !std::isfinite(end.y())) continue;  // dropped beam
    Point d = end - origin;
    const double len = d.norm();
    bool hit = hits == nullptr || hits[i] != 0;
    if (len > max_range) {
      d *= max_range / len;
      end = origin + d;
      hit = false;
    }
    // An endpoint on a cell edge belongs to the cell the beam enters there (ranges "to the first occupied cell").
    int er, ec;
    cell_of(d.norm() > 0 ? Point(end + d.normalized() * 1e-7) : end, er, ec);
    // Amanatides-Woo traversal from the origin cell to the end cell.
    int r = r0, c = c0;
    const int step_c = d.x() > 0 ? 1 : (d.x() < 0 ? -1 : 0), step_r = d.y() > 0 ? 1 : (d.y() < 0 ? -1 : 0);
    double t_max_c = step_c > 0 ? (c + 1 - origin.x()) / d.x() : (step_c < 0 ? (origin.x() - c) / -d.x() : inf);
    double t_max_r = step_r > 0 ? (r + 1 - origin.y()) / d.y() : (step_r < 0 ? (origin.y() - r) / -d.y() : inf);
    const double dt_c = step_c ? 1.0 / std::fabs(d.x()) : inf, dt_r = step_r ? 1.0 / std::fabs(d.y()) : inf;
    const int max_steps = std::abs(er - r0) + std::abs(ec - c0) + 2;
    bool reached = false;
    for (int k = 0; k <= max_steps; ++k) {
      if (!logodds.contains(r, c)) break;  // clipped at the border
      if (r == er && c == ec) {
        reached = true;
        break;
      }
      mark(logodds.index(r, c), kMiss);
      if (t_max_c < t_max_r) {
        if (t_max_c > 1.0 + 1e-9) break;
        c += step_c;
        t_max_c += dt_c;
      } else {
        if (t_max_r > 1.0 + 1e-9) break;
        r += step_r;
        t_max_r += dt_r;
      }
    }
    // The end cell scores even when rounding made the walk stop next to it.
    if ((reached || hit) && logodds.contains(er, ec)) mark(logodds.index(er, ec), hit ? kHit : kMiss);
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
