#include "macronav/raycast.hpp"

#include "macronav/random.hpp"

#include <algorithm>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace macronav {

namespace {

constexpr double kLatticeScale = static_cast<double>(kLatticeOne);

// floor(v * 2^16) for |v| <= kMaxSegmentCoordinate; the product is exact (power of two), and a truncating cast
// corrected by one below zero is floor without a libm call (this runs once per segment end, millions of times).
inline std::int64_t to_lattice(double v) {
  const double scaled = v * kLatticeScale;
  const auto truncated = static_cast<std::int64_t>(scaled);
  return truncated - (static_cast<double>(truncated) > scaled);
}

inline bool valid_segment_coordinate(double v) { return std::abs(v) <= kMaxSegmentCoordinate; }  // false for NaN

[[noreturn]] void throw_bad_segment(const Point& a, const Point& b) {
  throw InvalidArgument("segment: coordinates must be finite and within +-2^29 cells, got (" + std::to_string(a.x()) +
                        ", " + std::to_string(a.y()) + ") -> (" + std::to_string(b.x()) + ", " +
                        std::to_string(b.y()) + ")");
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
  if (!(valid_segment_coordinate(a.x()) && valid_segment_coordinate(a.y()) && valid_segment_coordinate(b.x()) &&
        valid_segment_coordinate(b.y())))
    throw_bad_segment(a, b);
  *this = from_lattice(to_lattice(a.x()), to_lattice(a.y()), to_lattice(b.x()), to_lattice(b.y()));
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

namespace {

// Beam tables: the supercover cells of every beam from the centre (0.5, 0.5) of cell (0, 0), as offsets. A scan
// from any cell is the same table shifted by that cell (integer shifts do not change the lattice traversal).
constexpr double kMaxTableRange = 4096.0;         // offsets then fit int16
constexpr double kMaxTableCells = double(1 << 23);  // bounded memory: 8 bytes a cell, 64 MiB per table at most
constexpr std::size_t kTableCacheSize = 8;

struct CellOffset {
  std::int16_t dx, dy;
  bool operator==(const CellOffset& o) const noexcept { return dx == o.dx && dy == o.dy; }
};

struct BeamBox {
  std::int16_t dx_min, dy_min, dx_max, dy_max;  // offsets spanned by a whole beam
};

struct BeamTable {
  int n_beams = 0;
  double range = 0.0;
  int cols = 0;                         // row length the linear offsets are for
  std::vector<CellOffset> cells;        // all beams, concatenated in beam order
  std::vector<std::int32_t> linear;     // dy * cols + dx of each cell
  std::vector<std::int32_t> start;      // beam i is cells[start[i], start[i+1])
  std::vector<std::int32_t> shared;     // shared[i]: common prefix length of beams i-1 and i (shared[0] = 0)
  std::vector<BeamBox> boxes;           // per beam: a beam inside the map needs no border checks
};

const Point kCellCentre(0.5, 0.5);

// Beam along `dir` from kCellCentre, of length `range` (the same end rule as cast_rays).
SupercoverSegment centre_beam(const Point& dir, double range) { return {kCellCentre, kCellCentre + range * dir}; }

// The beam table for (n_beams, range, cols). Kept out of line (like scan_directly()): inlined, this cold code and
// its traversal changed how the hot table loop of simulate_scan() was compiled (38 -> 45 us per 720-beam scan).
[[gnu::noinline]] std::shared_ptr<const BeamTable> build_beam_table(int n_beams, double range, int cols) {
  auto table = std::make_shared<BeamTable>();
  table->n_beams = n_beams;
  table->range = range;
  table->cols = cols;
  table->start.assign(static_cast<std::size_t>(n_beams) + 1, 0);
  table->shared.assign(static_cast<std::size_t>(n_beams), 0);
  table->boxes.resize(static_cast<std::size_t>(n_beams));
  const std::vector<Point>& dirs = beam_directions(n_beams);
  for (std::size_t i = 0; i < static_cast<std::size_t>(n_beams); ++i) {
    const std::size_t begin = table->cells.size();
    BeamBox box{0, 0, 0, 0};  // every beam starts at offset (0, 0)
    centre_beam(dirs[i], range).walk([&](int c, int r) {
      const auto dx = static_cast<std::int16_t>(c), dy = static_cast<std::int16_t>(r);
      table->cells.push_back({dx, dy});
      table->linear.push_back(static_cast<std::int32_t>(r) * cols + c);
      box = {std::min(box.dx_min, dx), std::min(box.dy_min, dy), std::max(box.dx_max, dx), std::max(box.dy_max, dy)};
      return true;
    });
    table->boxes[i] = box;
    table->start[i + 1] = static_cast<std::int32_t>(table->cells.size());
    if (i > 0) {
      const std::size_t prev = static_cast<std::size_t>(table->start[i - 1]);
      const std::size_t prev_len = begin - prev, len = table->cells.size() - begin;
      std::size_t k = 0;
      while (k < prev_len && k < len && table->cells[prev + k] == table->cells[begin + k]) ++k;
      table->shared[i] = static_cast<std::int32_t>(k);
    }
  }
  return table;
}

// The table for (n_beams, range, cols), from a small shared cache; null when a table would be too large (the
// caller then traverses directly).
std::shared_ptr<const BeamTable> beam_table(int n_beams, double range, int cols) {
  // Each beam covers at most nx + ny + 1 cells plus two per corner: below 3 (range + 2).
  if (range > kMaxTableRange || static_cast<double>(n_beams) * 3.0 * (range + 2.0) > kMaxTableCells) return nullptr;
  // Linear offsets must fit int32: |dy * cols + dx| <= 4098 * cols + 4098.
  if ((range + 2.0) * (static_cast<double>(cols) + 1.0) >= 2147483647.0) return nullptr;
  static std::mutex mutex;
  static std::vector<std::shared_ptr<const BeamTable>> cache;  // most recently used first
  {
    const std::lock_guard<std::mutex> lock(mutex);
    for (auto it = cache.begin(); it != cache.end(); ++it)
      if ((*it)->n_beams == n_beams && (*it)->range == range && (*it)->cols == cols) {
        std::rotate(cache.begin(), it, it + 1);
        return cache.front();
      }
  }
  auto table = build_beam_table(n_beams, range, cols);  // outside the lock: other scans go on meanwhile
  const std::lock_guard<std::mutex> lock(mutex);
  cache.insert(cache.begin(), table);
  if (cache.size() > kTableCacheSize) cache.pop_back();
  return table;
}

// Observes one cell: FREE or OCCUPIED into dst as truth says, counting changes; returns whether the beam goes on.
inline bool observe_cell(const std::int8_t* src, std::int8_t* dst, std::ptrdiff_t idx, int& changed) {
  const std::int8_t v = src[idx];
  if (is_free(v)) {
    changed += dst[idx] != kFree;  // unconditional store: a branch on the old value mispredicts
    dst[idx] = kFree;
    return true;
  }
  if (is_occupied(v)) {
    changed += dst[idx] != kOccupied;
    dst[idx] = kOccupied;
  }
  return false;  // occupied ends the beam; unknown or uncertain truth ends it unobserved
}

// simulate_scan() without a beam table: the same shifted beams, traversed directly. Out of line for the reason
// given at build_beam_table().
[[gnu::noinline]] int scan_directly(ConstOccupancyView truth, OccupancyView belief, int c0, int r0, double range,
                                    int n_beams) {
  const int cols = truth.cols;
  const unsigned ucols = static_cast<unsigned>(cols), urows = static_cast<unsigned>(truth.rows);
  const std::ptrdiff_t origin_idx = static_cast<std::ptrdiff_t>(r0) * cols + c0;
  const std::int8_t* const src = truth.data;
  std::int8_t* const dst = belief.data;
  int changed = 0;
  for (const Point& dir : beam_directions(n_beams))
    centre_beam(dir, range).walk([&](int dc, int dr) {
      return static_cast<unsigned>(c0 + dc) < ucols && static_cast<unsigned>(r0 + dr) < urows &&
             observe_cell(src, dst, origin_idx + static_cast<std::ptrdiff_t>(dr) * cols + dc, changed);
    });
  return changed;
}

}  // namespace

int simulate_scan(ConstOccupancyView truth, OccupancyView belief, const Point& origin, double max_range,
                  int n_beams) {
  check_scan_args(truth, origin, max_range, n_beams);
  require_nonempty(belief, "belief");
  if (belief.rows != truth.rows || belief.cols != truth.cols)
    throw InvalidArgument("belief: shape (" + std::to_string(belief.rows) + ", " + std::to_string(belief.cols) +
                          ") must match truth (" + std::to_string(truth.rows) + ", " + std::to_string(truth.cols) +
                          ")");
  const double range = effective_range(truth, max_range);
  const int cols = truth.cols, rows = truth.rows;
  const int c0 = static_cast<int>(std::floor(origin.x())), r0 = static_cast<int>(std::floor(origin.y()));
  const unsigned ucols = static_cast<unsigned>(cols), urows = static_cast<unsigned>(rows);
  const std::int8_t* const src = truth.data;
  std::int8_t* const dst = belief.data;
  const std::ptrdiff_t origin_idx = static_cast<std::ptrdiff_t>(r0) * cols + c0;
  int changed = 0;
  const std::shared_ptr<const BeamTable> table = beam_table(n_beams, range, cols);
  if (!table) return scan_directly(truth, belief, c0, r0, range, n_beams);  // huge ranges or beam counts
  const CellOffset* const cells = table->cells.data();
  const std::int32_t* const linear = table->linear.data();
  const std::int32_t* const start = table->start.data();
  const std::int32_t* const shared = table->shared.data();
  const BeamBox* const boxes = table->boxes.data();
  const std::int8_t* const src_at = src + origin_idx;  // the origin cell: beam offsets are relative to it
  std::int8_t* const dst_at = dst + origin_idx;
  std::int32_t prev_end = 0;  // step at which the previous beam ended (its length when it ran to max range)
  for (int i = 0; i < n_beams; ++i) {
    const std::int32_t begin = start[i], len = start[i + 1] - begin;
    std::int32_t k = 0;
    if (i > 0) {
      // The first shared[i] cells equal the previous beam's: a beam that ended among them ends this one at the
      // same cell; otherwise they were written already (re-observing a written cell changes nothing, even aliased).
      if (prev_end < shared[i]) continue;
      k = shared[i];
    }
    const BeamBox& box = boxes[i];
    if (c0 + box.dx_min >= 0 && r0 + box.dy_min >= 0 && c0 + box.dx_max < cols && r0 + box.dy_max < rows) {
      const std::int32_t* const beam = linear + begin;  // the whole beam is inside: no border checks
      while (k < len && observe_cell(src_at, dst_at, beam[k], changed)) ++k;
    } else {
      const CellOffset* const beam = cells + begin;
      for (; k < len; ++k) {
        if (static_cast<unsigned>(c0 + beam[k].dx) >= ucols || static_cast<unsigned>(r0 + beam[k].dy) >= urows) break;
        if (!observe_cell(src_at, dst_at, linear[begin + k], changed)) break;
      }
    }
    prev_end = k;
  }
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
  SplitMix64 rng(options.seed);  // portable stream: the same noise for a seed on every platform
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
    const double u = rng.uniform(), z = rng.normal();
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

// A target cell, (col, row).
struct TargetCell {
  int col, row;
};

// Free target cells sorted into square tiles, so each point only looks at the tiles that reach its disc. Only
// non-empty tiles are listed (targets such as frontier cells are sparse). Also keeps the bounding box of the cells,
// which bounds the window every checked segment lies in.
struct TargetTiles {
  static constexpr int kTile = 16;
  struct Tile {
    int begin, end;                  // cells[begin, end)
    double x_lo, x_hi, y_lo, y_hi;   // extreme cell-centre coordinates the tile can hold
  };
  std::vector<Tile> tiles;
  std::vector<TargetCell> cells;   // grouped by tile, in input order within a tile
  int col_min, row_min, col_max = -1, row_max = -1;

  // `raw` holds in-map cells; those not free in `grid` are dropped (a blocked cell is never in sight).
  TargetTiles(ConstOccupancyView grid, const std::vector<TargetCell>& raw) : col_min(grid.cols), row_min(grid.rows) {
    const int tiles_x = (grid.cols + kTile - 1) / kTile, tiles_y = (grid.rows + kTile - 1) / kTile;
    const std::size_t n_tiles = static_cast<std::size_t>(tiles_x) * tiles_y;
    std::vector<int> start(n_tiles + 1, 0);
    std::vector<int> tile_of(raw.size());
    for (std::size_t j = 0; j < raw.size(); ++j) {
      const TargetCell& cell = raw[j];
      if (!is_free(grid(cell.row, cell.col))) {
        tile_of[j] = -1;
        continue;
      }
      tile_of[j] = (cell.row / kTile) * tiles_x + cell.col / kTile;
      ++start[static_cast<std::size_t>(tile_of[j]) + 1];
      col_min = std::min(col_min, cell.col);
      row_min = std::min(row_min, cell.row);
      col_max = std::max(col_max, cell.col);
      row_max = std::max(row_max, cell.row);
    }
    for (std::size_t t = 0; t < n_tiles; ++t) {
      if (start[t + 1] > 0) {
        const int tx = static_cast<int>(t % static_cast<std::size_t>(tiles_x));
        const int ty = static_cast<int>(t / static_cast<std::size_t>(tiles_x));
        tiles.push_back({start[t], start[t] + start[t + 1], tx * kTile + 0.5,
                         std::min(tx * kTile + kTile, grid.cols) - 0.5, ty * kTile + 0.5,
                         std::min(ty * kTile + kTile, grid.rows) - 0.5});
      }
      start[t + 1] += start[t];
    }
    cells.resize(static_cast<std::size_t>(start[n_tiles]));
    for (std::size_t j = 0; j < raw.size(); ++j)
      if (tile_of[j] >= 0) cells[static_cast<std::size_t>(start[static_cast<std::size_t>(tile_of[j])]++)] = raw[j];
  }
};

// v[i] = v[0] + ... + v[i], in place. The serial dependency of a running sum is what building a summed-area table
// costs; with SSE2 four elements are summed in two shifted adds and the carry passes once per four.
inline void inclusive_prefix_sum(std::int32_t* v, std::size_t n) {
  std::size_t i = 0;
  std::int32_t run = 0;
#if defined(__SSE2__)
  __m128i carry = _mm_setzero_si128();
  for (; i + 4 <= n; i += 4) {
    __m128i x = _mm_loadu_si128(reinterpret_cast<const __m128i*>(v + i));
    x = _mm_add_epi32(x, _mm_slli_si128(x, 4));
    x = _mm_add_epi32(x, _mm_slli_si128(x, 8));
    x = _mm_add_epi32(x, carry);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(v + i), x);
    carry = _mm_shuffle_epi32(x, _MM_SHUFFLE(3, 3, 3, 3));
  }
  if (i > 0) run = v[i - 1];
#endif
  for (; i < n; ++i) {
    run += v[i];
    v[i] = run;
  }
}

// Summed-area table of blocked (non-free) cells over a window, for O(1) "this rectangle is all free" checks.
class BlockedSums {
 public:
  /// Windows above kMaxCells get no table (memory, int32 counts); all_free() then answers false, which only
  /// disables the shortcut.
  static constexpr std::size_t kMaxCells = std::size_t{1} << 26;

  BlockedSums(ConstOccupancyView grid, int c0, int r0, int c1, int r1) : c0_(c0), r0_(r0), w_(c1 - c0 + 2) {
    const int h = r1 - r0 + 2;
    enabled_ = w_ * static_cast<std::size_t>(h) <= kMaxCells;
    if (!enabled_) return;
    sums_.reset(new std::int32_t[static_cast<std::size_t>(w_) * h]);  // every entry is written below
    std::fill(sums_.get(), sums_.get() + w_, 0);
    const std::size_t n = w_ - 1;
    for (int r = r0; r <= r1; ++r) {
      const auto* row = reinterpret_cast<const std::uint8_t*>(grid.data + grid.index(r, c0));
      const std::int32_t* above = &sums_[static_cast<std::size_t>(r - r0) * w_] + 1;
      std::int32_t* here = &sums_[static_cast<std::size_t>(r - r0 + 1) * w_];
      here[0] = 0;
      ++here;
      // Blocked flags first (vectorisable: free is 0 <= v < 25, i.e. v < 25 as unsigned), then the row prefix,
      // then the column sum (vectorisable). Three simple passes beat one fused loop here.
      for (std::size_t c = 0; c < n; ++c) here[c] = row[c] >= kFreeThreshold;
      inclusive_prefix_sum(here, n);
      for (std::size_t c = 0; c < n; ++c) here[c] += above[c];
    }
  }
  /// True when every cell of [ca, cb] x [ra, rb] (inclusive, inside the window) is free.
  bool all_free(int ca, int ra, int cb, int rb) const noexcept {
    if (!enabled_) return false;
    const std::size_t x0 = ca - c0_, x1 = cb - c0_ + 1, y0 = ra - r0_, y1 = rb - r0_ + 1;
    return sums_[y1 * w_ + x1] - sums_[y0 * w_ + x1] - sums_[y1 * w_ + x0] + sums_[y0 * w_ + x0] == 0;
  }

 private:
  int c0_, r0_;
  std::size_t w_;
  bool enabled_ = false;
  std::unique_ptr<std::int32_t[]> sums_;
};

// The shared core of count_visible() and count_visible_mask(): counts for every point the target cells within
// range and in line of sight. `raw` holds in-map target cells.
void count_visible_cells(ConstOccupancyView grid, const Point* points, std::size_t n,
                         const std::vector<TargetCell>& raw, double max_range, std::int32_t* out) {
  std::fill(out, out + n, 0);
  if (n == 0 || raw.empty()) return;
  const TargetTiles tiles(grid, raw);
  if (tiles.cells.empty()) return;
  const double r2 = max_range * max_range;

  // The window every checked pair lies in: the bounding box of the points inside the map and the target cells
  // (the cells of a segment lie in the box of its end cells), so the table costs no more than the inputs span.
  int wc0 = tiles.col_min, wr0 = tiles.row_min, wc1 = tiles.col_max, wr1 = tiles.row_max;
  bool any_point = false;
  for (std::size_t i = 0; i < n; ++i)
    if (grid.contains(points[i])) {
      const int c = static_cast<int>(std::floor(points[i].x())), r = static_cast<int>(std::floor(points[i].y()));
      wc0 = std::min(wc0, c);
      wr0 = std::min(wr0, r);
      wc1 = std::max(wc1, c);
      wr1 = std::max(wr1, r);
      any_point = true;
    }
  if (!any_point) return;
  const BlockedSums sums(grid, wc0, wr0, wc1, wr1);
  const std::int8_t* data = grid.data;
  const std::ptrdiff_t cols = grid.cols;
  const double r2_cull = r2 * (1.0 + 1e-9) + 1e-9;  // conservative: a tile is skipped only when surely out of range
  for (std::size_t i = 0; i < n; ++i) {
    const Point& p = points[i];
    if (!grid.contains(p)) continue;
    const int pc = static_cast<int>(std::floor(p.x())), pr = static_cast<int>(std::floor(p.y()));
    const std::int64_t px = to_lattice(p.x()), py = to_lattice(p.y());  // the segment end, snapped (file comment)
    std::int32_t seen = 0;
    for (const TargetTiles::Tile& tile : tiles.tiles) {
      const double ddx = std::max({tile.x_lo - p.x(), p.x() - tile.x_hi, 0.0});
      const double ddy = std::max({tile.y_lo - p.y(), p.y() - tile.y_hi, 0.0});
      if (ddx * ddx + ddy * ddy > r2_cull) continue;
      for (int k = tile.begin; k < tile.end; ++k) {
        const TargetCell cell = tiles.cells[static_cast<std::size_t>(k)];
        const double dx = cell.col + 0.5 - p.x(), dy = cell.row + 0.5 - p.y();
        if (dx * dx + dy * dy > r2) continue;
        // Every cell of the segment lies in the box spanned by its end cells: an all-free box means sight.
        if (sums.all_free(std::min(pc, cell.col), std::min(pr, cell.row), std::max(pc, cell.col),
                          std::max(pr, cell.row))) {
          ++seen;
          continue;
        }
        // Walk from the target: frontier targets border unknown cells, so hidden ones stop within a few
        // steps. The covered cells do not depend on the direction (tested), so this equals line_of_sight. Both
        // ends lie in the map, so the walk needs no border checks.
        const std::int64_t tx = std::int64_t{cell.col} * kLatticeOne + kLatticeOne / 2;  // the target centre
        const std::int64_t ty = std::int64_t{cell.row} * kLatticeOne + kLatticeOne / 2;
        seen += SupercoverSegment::from_lattice(tx, ty, px, py)
                    .walk_unchecked(data, cols, [](const std::int8_t* v) {
                      return static_cast<std::uint8_t>(*v) < kFreeThreshold;  // 0 <= v < 25, as is_free()
                    });
      }
    }
    out[i] = seen;
  }
}

void check_count_args(ConstOccupancyView grid, const Point* points, std::size_t n, double max_range) {
  require_nonempty(grid, "grid");
  if (!(std::isfinite(max_range) && max_range >= 0.0))
    throw InvalidArgument("max_range: expected a non-negative finite number, got " + std::to_string(max_range));
  for (std::size_t i = 0; i < n; ++i) require_finite(points[i], "points");
}

}  // namespace

void count_visible(ConstOccupancyView grid, const Point* points, std::size_t n, const Point* targets, std::size_t m,
                   double max_range, std::int32_t* out) {
  check_count_args(grid, points, n, max_range);
  std::vector<TargetCell> raw;
  raw.reserve(m);
  for (std::size_t j = 0; j < m; ++j) {
    const double x = std::floor(targets[j].x()), y = std::floor(targets[j].y());
    if (!(x >= 0 && y >= 0 && x < grid.cols && y < grid.rows)) continue;  // also rejects NaN
    raw.push_back({static_cast<int>(x), static_cast<int>(y)});
  }
  count_visible_cells(grid, points, n, raw, max_range, out);
}

void count_visible_mask(ConstOccupancyView grid, const Point* points, std::size_t n,
                        GridView<const std::uint8_t> mask, double max_range, std::int32_t* out) {
  check_count_args(grid, points, n, max_range);
  require_nonempty(mask, "mask");
  if (mask.rows != grid.rows || mask.cols != grid.cols)
    throw InvalidArgument("mask: shape (" + std::to_string(mask.rows) + ", " + std::to_string(mask.cols) +
                          ") must match grid (" + std::to_string(grid.rows) + ", " + std::to_string(grid.cols) + ")");
  // Only mask cells whose centre may lie within range of some point in the map can count: scan the bounding box
  // of the points' range squares (one cell of margin for the centre offset and rounding).
  const double reach = std::min(max_range, static_cast<double>(grid.cols + grid.rows)) + 1.0;
  double x_lo = grid.cols, y_lo = grid.rows, x_hi = -1.0, y_hi = -1.0;
  for (std::size_t i = 0; i < n; ++i)
    if (grid.contains(points[i])) {
      x_lo = std::min(x_lo, points[i].x() - reach);
      y_lo = std::min(y_lo, points[i].y() - reach);
      x_hi = std::max(x_hi, points[i].x() + reach);
      y_hi = std::max(y_hi, points[i].y() + reach);
    }
  std::vector<TargetCell> raw;
  if (x_hi >= 0.0) {
    const int c0 = static_cast<int>(std::max(std::floor(x_lo), 0.0));
    const int r0 = static_cast<int>(std::max(std::floor(y_lo), 0.0));
    const int c1 = static_cast<int>(std::min(std::floor(x_hi), grid.cols - 1.0));
    const int r1 = static_cast<int>(std::min(std::floor(y_hi), grid.rows - 1.0));
    for (int r = r0; r <= r1; ++r) {
      const std::uint8_t* row = mask.data + mask.index(r, 0);
      int c = c0;
      for (; c + 8 <= c1 + 1; c += 8) {  // masks are sparse: skip eight empty cells at a time
        std::uint64_t word;
        std::memcpy(&word, row + c, sizeof word);
        if (word == 0) continue;
        for (int k = c; k < c + 8; ++k)
          if (row[k]) raw.push_back({k, r});
      }
      for (; c <= c1; ++c)
        if (row[c]) raw.push_back({c, r});
    }
  }
  count_visible_cells(grid, points, n, raw, max_range, out);
}

}  // namespace macronav
