#include "macronav/raycast.hpp"

#include <algorithm>
#include <limits>
#include <random>
#include <string>

namespace macronav {

namespace {

constexpr std::int64_t kLatticeOne = std::int64_t{1} << kLatticeBits;

std::int64_t to_lattice(double v) { return static_cast<std::int64_t>(std::floor(std::ldexp(v, kLatticeBits))); }

// Floor division by the lattice unit (an arithmetic shift would do on every compiler we use, but this is portable).
int lattice_cell(std::int64_t v) {
  return static_cast<int>(v >= 0 ? v / kLatticeOne : -((-v + kLatticeOne - 1) / kLatticeOne));
}

void require_segment_coordinate(double v) {
  if (!std::isfinite(v) || std::abs(v) > kMaxSegmentCoordinate)
    throw InvalidArgument("segment: coordinates must be finite and within +-2^29 cells, got " + std::to_string(v));
}

// Unit direction of beam i of n; multiples of 45 degrees are exact so axis and diagonal beams hit corners exactly.
Point beam_direction(int i, int n) {
  const long long eighth = 8LL * i;
  if (eighth % n == 0) {
    static const double s = std::sqrt(0.5);
    static const Point table[8] = {{1, 0}, {s, s}, {0, 1}, {-s, s}, {-1, 0}, {-s, -s}, {0, -1}, {s, -s}};
    return table[(eighth / n) % 8];
  }
  const double angle = 2.0 * M_PI * static_cast<double>(i) / static_cast<double>(n);
  return {std::cos(angle), std::sin(angle)};
}

// The beam directions for n beams, computed once per thread and beam count (scans repeat with the same n).
const std::vector<Point>& beam_directions(int n) {
  thread_local std::vector<Point> table;
  if (static_cast<int>(table.size()) != n) {
    table.resize(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) table[static_cast<std::size_t>(i)] = beam_direction(i, n);
  }
  return table;
}

void check_scan_args(ConstOccupancyView truth, const Point& origin, double max_range, int n_beams) {
  require_nonempty(truth, "truth");
  require_inside(truth, origin, "origin");
  if (!(std::isfinite(max_range) && max_range >= 0.0))
    throw InvalidArgument("max_range: expected a non-negative finite number, got " + std::to_string(max_range));
  if (n_beams <= 0) throw InvalidArgument("n_beams: expected a positive number, got " + std::to_string(n_beams));
}

// No beam can leave the map farther than its diagonal, so longer ranges are cut (keeps lattice numbers small).
double effective_range(ConstOccupancyView grid, double max_range) {
  return std::min(max_range, std::hypot(static_cast<double>(grid.cols), static_cast<double>(grid.rows)) + 2.0);
}

// Orders the endpoints so that a segment and its reverse are traversed identically.
bool free_segment(ConstOccupancyView grid, const Point& a, const Point& b) {
  const bool swap = b.x() < a.x() || (b.x() == a.x() && b.y() < a.y());
  const SupercoverSegment seg = swap ? SupercoverSegment(b, a) : SupercoverSegment(a, b);
  const std::int8_t* data = grid.data;
  return seg.walk_map(grid.cols, grid.rows, [data](std::ptrdiff_t i) { return is_free(data[i]); }) ==
         SupercoverSegment::WalkEnd::kReachedEnd;
}

}  // namespace

SupercoverSegment::SupercoverSegment(const Point& a, const Point& b) {
  require_segment_coordinate(a.x());
  require_segment_coordinate(a.y());
  require_segment_coordinate(b.x());
  require_segment_coordinate(b.y());
  ax_ = to_lattice(a.x());
  ay_ = to_lattice(a.y());
  const std::int64_t bx = to_lattice(b.x()), by = to_lattice(b.y());
  c0_ = lattice_cell(ax_);
  r0_ = lattice_cell(ay_);
  const int c1 = lattice_cell(bx), r1 = lattice_cell(by);
  sx_ = c1 >= c0_ ? 1 : -1;
  sy_ = r1 >= r0_ ? 1 : -1;
  nx_ = std::abs(c1 - c0_);
  ny_ = std::abs(r1 - r0_);
  adx_ = std::abs(bx - ax_);
  ady_ = std::abs(by - ay_);
  // Lattice distances from the start to the first x and y cell boundaries in the direction of travel.
  const std::int64_t dx0 = sx_ > 0 ? std::int64_t{c0_ + 1} * kLatticeOne - ax_ : ax_ - std::int64_t{c0_} * kLatticeOne;
  const std::int64_t dy0 = sy_ > 0 ? std::int64_t{r0_ + 1} * kLatticeOne - ay_ : ay_ - std::int64_t{r0_} * kLatticeOne;
  // err = dx * ady - dy * adx compares the parameters dx / adx and dy / ady of the next crossings exactly.
  err0_ = dx0 * ady_ - dy0 * adx_;
  step_x_ = kLatticeOne * ady_;
  step_y_ = kLatticeOne * adx_;
}

double SupercoverSegment::entry_param(int col, int row) const noexcept {
  double tx = 0.0, ty = 0.0;
  if (col != c0_ && adx_ > 0) {
    const std::int64_t boundary = sx_ > 0 ? std::int64_t{col} * kLatticeOne - ax_
                                          : ax_ - std::int64_t{col + 1} * kLatticeOne;
    tx = static_cast<double>(boundary) / static_cast<double>(adx_);
  }
  if (row != r0_ && ady_ > 0) {
    const std::int64_t boundary = sy_ > 0 ? std::int64_t{row} * kLatticeOne - ay_
                                          : ay_ - std::int64_t{row + 1} * kLatticeOne;
    ty = static_cast<double>(boundary) / static_cast<double>(ady_);
  }
  return std::clamp(std::max(tx, ty), 0.0, 1.0);
}

std::vector<Eigen::Vector2i> supercover_cells(const Point& a, const Point& b) {
  std::vector<Eigen::Vector2i> cells;
  supercover_line(a, b, [&](int c, int r) {
    cells.emplace_back(c, r);
    return true;
  });
  return cells;
}

int simulate_scan(ConstOccupancyView truth, OccupancyView belief, const Point& origin, double max_range,
                  int n_beams) {
  check_scan_args(truth, origin, max_range, n_beams);
  require_nonempty(belief, "belief");
  if (belief.rows != truth.rows || belief.cols != truth.cols)
    throw InvalidArgument("belief: shape (" + std::to_string(belief.rows) + ", " + std::to_string(belief.cols) +
                          ") must match truth (" + std::to_string(truth.rows) + ", " + std::to_string(truth.cols) +
                          ")");
  const double range = effective_range(truth, max_range);
  const std::int8_t* src = truth.data;
  std::int8_t* dst = belief.data;
  int changed = 0;
  auto observe = [&](std::ptrdiff_t idx) {
    const std::int8_t v = src[idx];
    if (is_free(v)) {
      if (dst[idx] != kFree) {
        dst[idx] = kFree;
        ++changed;
      }
      return true;
    }
    if (is_occupied(v) && dst[idx] != kOccupied) {
      dst[idx] = kOccupied;
      ++changed;
    }
    return false;  // occupied ends the beam; unknown or uncertain truth ends it unobserved
  };
  for (const Point& dir : beam_directions(n_beams))
    SupercoverSegment(origin, origin + range * dir).walk_map(truth.cols, truth.rows, observe);
  return changed;
}

void cast_rays(ConstOccupancyView truth, const Point& origin, double max_range, const RayCastOptions& options,
               double* ranges, bool* hits) {
  check_scan_args(truth, origin, max_range, options.n_beams);
  if (!(std::isfinite(options.range_noise) && options.range_noise >= 0.0))
    throw InvalidArgument("range_noise: expected a non-negative finite number, got " +
                          std::to_string(options.range_noise));
  if (!(options.dropout >= 0.0 && options.dropout <= 1.0))
    throw InvalidArgument("dropout: expected a probability in [0, 1], got " + std::to_string(options.dropout));
  const double range = effective_range(truth, max_range);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  const std::vector<Point>& dirs = beam_directions(options.n_beams);
  for (int i = 0; i < options.n_beams; ++i) {
    const SupercoverSegment seg(origin, origin + range * dirs[static_cast<std::size_t>(i)]);
    int stop_c = 0, stop_r = 0;
    bool hit = false;
    const auto end = seg.walk_map(
        truth.cols, truth.rows,
        [&](std::ptrdiff_t idx) {
          const std::int8_t v = truth.data[idx];
          hit = is_occupied(v);
          return is_free(v);
        },
        &stop_c, &stop_r);
    const bool reached_end = end == SupercoverSegment::WalkEnd::kReachedEnd;
    if (end == SupercoverSegment::WalkEnd::kLeftMap) hit = false;
    double beam_range = reached_end ? max_range : seg.entry_param(stop_c, stop_r) * range;
    const double u = uniform(rng), z = normal(rng);
    if (u < options.dropout) {
      ranges[i] = std::numeric_limits<double>::quiet_NaN();
      hits[i] = false;
      continue;
    }
    if (hit) beam_range = std::clamp(beam_range + options.range_noise * z, 0.0, max_range);
    ranges[i] = beam_range;
    hits[i] = hit;
  }
}

bool line_of_sight(ConstOccupancyView grid, const Point& a, const Point& b) {
  require_nonempty(grid, "grid");
  require_finite(a, "a");
  require_finite(b, "b");
  if (!grid.contains(a) || !grid.contains(b)) return false;
  return free_segment(grid, a, b);
}

void line_of_sight_many(ConstOccupancyView grid, const Point* a, const Point* b, std::size_t n, bool* out) {
  require_nonempty(grid, "grid");
  for (std::size_t i = 0; i < n; ++i) {
    require_finite(a[i], "a");
    require_finite(b[i], "b");
  }
  for (std::size_t i = 0; i < n; ++i) out[i] = grid.contains(a[i]) && grid.contains(b[i]) && free_segment(grid, a[i], b[i]);
}

namespace {

// Free target cells sorted into square tiles, so each point only looks at tiles that reach its disc.
struct TargetTiles {
  static constexpr int kTile = 16;
  int tiles_x = 0, tiles_y = 0;
  std::vector<int> start;                  // per tile, offset into cells; size tiles + 1
  std::vector<Eigen::Vector2i> cells;      // (col, row), grouped by tile

  TargetTiles(ConstOccupancyView grid, const Point* targets, std::size_t m) {
    tiles_x = (grid.cols + kTile - 1) / kTile;
    tiles_y = (grid.rows + kTile - 1) / kTile;
    const std::size_t n_tiles = static_cast<std::size_t>(tiles_x) * tiles_y;
    std::vector<int> tile_of(m, -1);
    start.assign(n_tiles + 1, 0);
    for (std::size_t j = 0; j < m; ++j) {
      const double x = std::floor(targets[j].x()), y = std::floor(targets[j].y());
      if (!(x >= 0 && y >= 0 && x < grid.cols && y < grid.rows)) continue;  // also rejects NaN
      const int c = static_cast<int>(x), r = static_cast<int>(y);
      if (!is_free(grid(r, c))) continue;  // a blocked target cell is never in sight
      tile_of[j] = (r / kTile) * tiles_x + c / kTile;
      ++start[tile_of[j] + 1];
    }
    for (std::size_t t = 0; t < n_tiles; ++t) start[t + 1] += start[t];
    cells.resize(start[n_tiles]);
    std::vector<int> fill(start.begin(), start.end() - 1);
    for (std::size_t j = 0; j < m; ++j)
      if (tile_of[j] >= 0)
        cells[fill[tile_of[j]]++] = Eigen::Vector2i(static_cast<int>(std::floor(targets[j].x())),
                                                    static_cast<int>(std::floor(targets[j].y())));
  }
};

// Summed-area table of blocked (non-free) cells over a window, for O(1) "this rectangle is all free" checks.
class BlockedSums {
 public:
  BlockedSums(ConstOccupancyView grid, int c0, int r0, int c1, int r1) : c0_(c0), r0_(r0), w_(c1 - c0 + 2) {
    const int h = r1 - r0 + 2;
    sums_.assign(static_cast<std::size_t>(w_) * h, 0);
    for (int r = r0; r <= r1; ++r) {
      const std::int8_t* row = grid.data + grid.index(r, 0);
      std::int32_t* above = &sums_[static_cast<std::size_t>(r - r0) * w_];
      std::int32_t* here = above + w_;
      std::int32_t run = 0;
      for (int c = c0; c <= c1; ++c) {
        run += !is_free(row[c]);
        here[c - c0 + 1] = above[c - c0 + 1] + run;
      }
    }
  }
  /// True when every cell of [ca, cb] x [ra, rb] (inclusive, inside the window) is free.
  bool all_free(int ca, int ra, int cb, int rb) const noexcept {
    const std::size_t x0 = ca - c0_, x1 = cb - c0_ + 1, y0 = ra - r0_, y1 = rb - r0_ + 1;
    return sums_[y1 * w_ + x1] - sums_[y0 * w_ + x1] - sums_[y1 * w_ + x0] + sums_[y0 * w_ + x0] == 0;
  }

 private:
  int c0_, r0_;
  std::size_t w_;
  std::vector<std::int32_t> sums_;
};

}  // namespace

void count_visible(ConstOccupancyView grid, const Point* points, std::size_t n, const Point* targets, std::size_t m,
                   double max_range, std::int32_t* out) {
  require_nonempty(grid, "grid");
  if (!(std::isfinite(max_range) && max_range >= 0.0))
    throw InvalidArgument("max_range: expected a non-negative finite number, got " + std::to_string(max_range));
  for (std::size_t i = 0; i < n; ++i) require_finite(points[i], "points");
  std::fill(out, out + n, 0);
  if (n == 0 || m == 0) return;
  const TargetTiles tiles(grid, targets, m);
  if (tiles.cells.empty()) return;
  const double r2 = max_range * max_range;
  const int K = TargetTiles::kTile;

  // The window every checked pair lies in: the union of the points' range boxes, clipped to the map.
  int wc0 = grid.cols, wr0 = grid.rows, wc1 = -1, wr1 = -1;
  for (std::size_t i = 0; i < n; ++i) {
    if (!grid.contains(points[i])) continue;
    const double reach = std::min(max_range + 1.0, static_cast<double>(grid.cols + grid.rows));
    wc0 = std::min(wc0, static_cast<int>(std::max(0.0, std::floor(points[i].x() - reach))));
    wr0 = std::min(wr0, static_cast<int>(std::max(0.0, std::floor(points[i].y() - reach))));
    wc1 = std::max(wc1, static_cast<int>(std::min(grid.cols - 1.0, std::floor(points[i].x() + reach))));
    wr1 = std::max(wr1, static_cast<int>(std::min(grid.rows - 1.0, std::floor(points[i].y() + reach))));
  }
  if (wc1 < 0) return;
  const BlockedSums sums(grid, wc0, wr0, wc1, wr1);

  for (std::size_t i = 0; i < n; ++i) {
    const Point& p = points[i];
    if (!grid.contains(p)) continue;
    const int pc = static_cast<int>(std::floor(p.x())), pr = static_cast<int>(std::floor(p.y()));
    const double reach = std::min(max_range + 1.0, static_cast<double>(grid.cols + grid.rows));
    auto tile_index = [&](double v, int last) {
      return static_cast<int>(std::clamp(std::floor(v / K), 0.0, static_cast<double>(last)));
    };
    const int tx0 = tile_index(p.x() - reach, tiles.tiles_x - 1), tx1 = tile_index(p.x() + reach, tiles.tiles_x - 1);
    const int ty0 = tile_index(p.y() - reach, tiles.tiles_y - 1), ty1 = tile_index(p.y() + reach, tiles.tiles_y - 1);
    std::int32_t seen = 0;
    for (int ty = ty0; ty <= ty1; ++ty) {
      for (int tx = tx0; tx <= tx1; ++tx) {
        const int t = ty * tiles.tiles_x + tx;
        for (int k = tiles.start[t]; k < tiles.start[t + 1]; ++k) {
          const Eigen::Vector2i& cell = tiles.cells[k];
          const Point centre(cell.x() + 0.5, cell.y() + 0.5);
          if ((centre - p).squaredNorm() > r2) continue;
          // Every cell of the segment lies in the box spanned by its end cells: an all-free box means sight.
          if (sums.all_free(std::min(pc, cell.x()), std::min(pr, cell.y()), std::max(pc, cell.x()),
                            std::max(pr, cell.y())) ||
              free_segment(grid, p, centre))
            ++seen;
        }
      }
    }
    out[i] = seen;
  }
}

}  // namespace macronav
