#include "macronav/geodesic.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>

#include "macronav/distance.hpp"
#include "macronav/raycast.hpp"

namespace macronav {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The supercover cells of segment a-b (the line-of-sight rule of raycast.hpp): calls ok(row, col) for each and
// stops at the first false; where the segment passes exactly through a cell corner both side cells must pass, so
// it never slips between two diagonal obstacles. ok() must bounds-check.
template <class Ok>
bool supercover_all(const Point& a, const Point& b, Ok&& ok) {
  return SupercoverSegment(a, b).walk([&](int col, int row) { return ok(row, col); });
}

// 4-ary min-heap of trial cells keyed by tentative value, with decrease-key through a position table
// (one entry per cell: a third of the pops of a heap with duplicate entries; 4-ary halves the depth).
class TrialHeap {
 public:
  explicit TrialHeap(std::size_t cells) : pos_(cells, kAbsent) { heap_.reserve(4096); }
  bool empty() const noexcept { return heap_.empty(); }
  /// The smallest key (the heap must not be empty).
  float top_key() const noexcept { return heap_.front().t; }
  /// Inserts cell `p` with key `t`, or lowers its key.
  void push_or_decrease(std::uint32_t p, float t) {
    std::uint32_t i = pos_[p];
    if (i == kAbsent) {
      i = static_cast<std::uint32_t>(heap_.size());
      heap_.push_back({t, p});
    }
    sift_up(i, {t, p});
  }
  /// Removes and returns the cell with the smallest key.
  std::uint32_t pop() {
    const std::uint32_t top = heap_.front().p;
    pos_[top] = kAbsent;
    const Entry last = heap_.back();
    heap_.pop_back();
    if (!heap_.empty()) sift_down(last);
    return top;
  }

 private:
  struct Entry {
    float t;
    std::uint32_t p;
  };
  static constexpr std::uint32_t kAbsent = 0xFFFFFFFFu;
  void place(std::uint32_t i, const Entry& e) {
    heap_[i] = e;
    pos_[e.p] = i;
  }
  void sift_up(std::uint32_t i, const Entry e) {
    while (i > 0) {
      const std::uint32_t parent = (i - 1) / 4;
      if (!(e.t < heap_[parent].t)) break;
      place(i, heap_[parent]);
      i = parent;
    }
    place(i, e);
  }
  // Puts `e` at the root and moves it down.
  void sift_down(const Entry e) {
    const std::uint32_t n = static_cast<std::uint32_t>(heap_.size());
    std::uint32_t i = 0;
    for (;;) {
      const std::uint32_t first = 4 * i + 1;
      if (first >= n) break;
      std::uint32_t best = first;
      const std::uint32_t last = std::min(first + 4, n);
      for (std::uint32_t c = first + 1; c < last; ++c)
        if (heap_[c].t < heap_[best].t) best = c;
      if (!(heap_[best].t < e.t)) break;
      place(i, heap_[best]);
      i = best;
    }
    place(i, e);
  }
  std::vector<Entry> heap_;
  std::vector<std::uint32_t> pos_;
};

// One upwind direction of the eikonal update: (t - u)^2 * w, with u/w from a first- or second-order difference.
struct Upwind {
  double u = kInf, w = 1.0, t1 = kInf;
};

// Solves sum_d w_d (t - u_d)^2 = 1 for the largest root that is upwind of both directions. Otherwise falls
// back to the first-order one-direction solution t1 + 1: with a single usable direction the front need not
// travel along the axis, and the second-order extrapolation then undershoots (it reads the neighbours'
// slope as the front's). Every solution exceeds the neighbour values it uses (monotone field).
double solve_eikonal(const Upwind& a, const Upwind& b) {
  const double one = std::min(a.t1, b.t1) + 1.0;
  if (!std::isfinite(a.u) || !std::isfinite(b.u)) return one;
  const double A = a.w + b.w, B = -2.0 * (a.w * a.u + b.w * b.u), C = a.w * a.u * a.u + b.w * b.u * b.u - 1.0;
  const double disc = B * B - 4.0 * A * C;
  if (disc < 0.0) return one;
  const double t = (-B + std::sqrt(disc)) / (2.0 * A);
  return (t > a.t1 && t > b.t1 && t < one) ? t : one;
}

}  // namespace

namespace {

// The march behind geodesic_field and geodesic_field_to: with `targets`, it stops once every traversable
// target cell is accepted and the next trial value exceeds the largest target value by more than `margin`.
GeodesicReach march(ConstOccupancyView grid, const Point& goal, FloatView out, const GeodesicOptions& opts,
                    const std::vector<Point>* targets, double margin) {
  require_nonempty(grid, "grid");
  require_inside(grid, goal, "goal");
  if (!(std::isfinite(opts.clearance) && opts.clearance >= 0.0))
    throw InvalidArgument("clearance: expected a non-negative finite number, got " + std::to_string(opts.clearance));
  if (out.data == nullptr || out.rows != grid.rows || out.cols != grid.cols)
    throw InvalidArgument("out: expected the shape of grid");
  const int H = grid.rows, W = grid.cols;
  const std::size_t n = grid.size();
  std::fill(out.data, out.data + n, std::numeric_limits<float>::infinity());

  auto passable_value = [&](std::int8_t v) { return is_free(v) || (opts.unknown_is_free && is_unknown(v)); };
  int gr, gc;
  cell_of(goal, gr, gc);
  const std::size_t goal_index = grid.index(gr, gc);
  if (!passable_value(grid.data[goal_index])) return {true, 0.0};

  // Padded layout (two blocked cells around the map) so that the stencil needs no bounds checks.
  const int PW = W + 4;
  const std::size_t pn = static_cast<std::size_t>(H + 4) * PW;
  if (pn >= 0xFFFFFFFFu) throw InvalidArgument("grid: too large for geodesic_field (at most 2^32 cells)");
  auto pad = [PW](int r, int c) { return static_cast<std::size_t>(r + 2) * PW + static_cast<std::size_t>(c + 2); };
  // 0 blocked, 1 open (far or trial), 2 fixed exact seed (never updated), 3 accepted.
  std::vector<std::uint8_t> state(pn, 0);
  {
    std::vector<float> dist;
    if (opts.clearance > 0.0) {
      DistanceOptions dopts;
      dopts.unknown_is_obstacle = !opts.unknown_is_free;
      dist.resize(n);
      distance_to_obstacle(grid, FloatView{dist.data(), H, W}, dopts);
    }
    const float clearance = static_cast<float>(opts.clearance);
    for (int r = 0; r < H; ++r) {
      const std::int8_t* row = grid.data + grid.index(r, 0);
      std::uint8_t* st = state.data() + pad(r, 0);
      if (dist.empty()) {
        for (int c = 0; c < W; ++c) st[c] = passable_value(row[c]);
      } else {
        const float* d = dist.data() + grid.index(r, 0);
        for (int c = 0; c < W; ++c) st[c] = passable_value(row[c]) && d[c] >= clearance;
      }
    }
  }
  state[pad(gr, gc)] = 1;

  std::vector<float> T(pn, std::numeric_limits<float>::infinity());
  // Accepted values only (inf elsewhere): the stencil reads this array without looking at `state`.
  std::vector<float> A(pn, std::numeric_limits<float>::infinity());
  TrialHeap heap(pn);
  auto push = [&](std::size_t p, double t) {
    T[p] = static_cast<float>(t);
    heap.push_or_decrease(static_cast<std::uint32_t>(p), T[p]);
  };

  // Exact seeds: cells near the goal that see it along a straight traversable segment, taken in order of
  // distance, each only next to a nearer seed (or as the goal cell), so that every seed has a 4-neighbour
  // with a smaller value and descent on the field cannot stall at a seed.
  auto open_cell = [&](int r, int c) { return grid.contains(r, c) && state[pad(r, c)] != 0; };
  const int reach = static_cast<int>(std::ceil(kGeodesicExactRadius)) + 1;
  std::vector<std::pair<double, std::size_t>> seeds;
  for (int r = std::max(0, gr - reach); r <= std::min(H - 1, gr + reach); ++r)
    for (int c = std::max(0, gc - reach); c <= std::min(W - 1, gc + reach); ++c) {
      const double d = (cell_center(r, c) - goal).norm();
      if (state[pad(r, c)] != 0 && d <= kGeodesicExactRadius && supercover_all(goal, cell_center(r, c), open_cell))
        seeds.emplace_back(d, pad(r, c));
    }
  std::sort(seeds.begin(), seeds.end());
  const std::size_t stride_y = static_cast<std::size_t>(PW);
  for (const auto& [d, p] : seeds) {
    bool linked = p == pad(gr, gc);
    for (std::size_t q : {p - stride_y, p + stride_y, p - 1, p + 1})
      linked |= state[q] == 2 && static_cast<double>(T[q]) < d;
    if (!linked) continue;
    state[p] = 2;
    push(p, d);
  }

  // Upwind difference along one axis (stride 1 or PW): the smaller accepted side, second order when the
  // next cell in line is accepted and not larger.
  auto upwind = [&](std::size_t p, std::size_t stride) {
    Upwind up;
    const double lo = A[p - stride], hi = A[p + stride];
    if (std::isinf(lo) && std::isinf(hi)) return up;
    if (lo <= hi) {
      up.t1 = lo;
      const double t2 = A[p - 2 * stride];
      if (t2 <= lo) {
        up.u = (4.0 * lo - t2) / 3.0;
        up.w = 2.25;
      } else {
        up.u = lo;
      }
    } else {
      up.t1 = hi;
      const double t2 = A[p + 2 * stride];
      if (t2 <= hi) {
        up.u = (4.0 * hi - t2) / 3.0;
        up.w = 2.25;
      } else {
        up.u = hi;
      }
    }
    return up;
  };

  // Target cells still to accept (blocked ones never will: they stay +inf, as in the full field).
  std::vector<std::uint8_t> wanted;
  std::size_t remaining = 0;
  if (targets != nullptr) {
    wanted.assign(pn, 0);
    for (const Point& t : *targets) {
      int r, c;
      cell_of(t, r, c);
      const std::size_t q = pad(r, c);
      if (state[q] != 0 && !wanted[q]) {
        wanted[q] = 1;
        ++remaining;
      }
    }
  }
  double stop_above = kInf;  // set once the last target is accepted
  double horizon = 0.0;
  if (targets != nullptr && remaining == 0) stop_above = margin;  // nothing traversable wanted: the seeds' band
  while (!heap.empty()) {
    if (static_cast<double>(heap.top_key()) > stop_above) break;
    const std::size_t p = heap.pop();
    state[p] = 3;
    A[p] = T[p];
    horizon = T[p];
    if (remaining > 0 && wanted[p] && --remaining == 0) stop_above = static_cast<double>(T[p]) + margin;
    const std::size_t nbs[4] = {p - stride_y, p + stride_y, p - 1, p + 1};
    for (std::size_t j : nbs) {
      if (state[j] != 1) continue;
      const double t = solve_eikonal(upwind(j, 1), upwind(j, stride_y));
      if (t < T[j]) push(j, t);
    }
  }
  for (int r = 0; r < H; ++r) {
    const std::size_t p0 = pad(r, 0);
    float* o = out.data + grid.index(r, 0);
    for (int c = 0; c < W; ++c)
      if (state[p0 + c] == 3) o[c] = T[p0 + c];
  }
  return {heap.empty(), horizon};
}

}  // namespace

void geodesic_field(ConstOccupancyView grid, const Point& goal, FloatView out, const GeodesicOptions& opts) {
  march(grid, goal, out, opts, nullptr, 0.0);
}

GeodesicReach geodesic_field_to(ConstOccupancyView grid, const Point& goal, const std::vector<Point>& targets,
                                double margin, FloatView out, const GeodesicOptions& opts) {
  require_nonempty(grid, "grid");
  if (!(std::isfinite(margin) && margin >= 0.0))
    throw InvalidArgument("margin: expected a non-negative finite number, got " + std::to_string(margin));
  for (std::size_t i = 0; i < targets.size(); ++i)
    if (!grid.contains(targets[i]))
      throw InvalidArgument("targets: point " + std::to_string(i) + " lies outside the map");
  return march(grid, goal, out, opts, &targets, margin);
}

Grid<float> geodesic_field(ConstOccupancyView grid, const Point& goal, const GeodesicOptions& opts) {
  require_nonempty(grid, "grid");
  Grid<float> out(grid.rows, grid.cols);
  geodesic_field(grid, goal, out.view(), opts);
  return out;
}

std::vector<Point> shortest_path(ConstFloatView field, const Point& start, const std::optional<Point>& goal) {
  require_nonempty(field, "field");
  require_inside(field, start, "start");
  if (goal) require_inside(field, *goal, "goal");
  auto finite_cell = [&](int r, int c) { return field.contains(r, c) && std::isfinite(field(r, c)); };
  int r, c;
  cell_of(start, r, c);
  if (!finite_cell(r, c))
    throw InvalidArgument("start: unreachable (the field is not finite at cell (" + std::to_string(r) + ", " +
                          std::to_string(c) + "))");

  // Steepest descent by slope; values strictly fall, so this ends within H*W steps.
  std::vector<Point> chain{start};
  for (;;) {
    const double here = field(r, c);
    double best_slope = 0.0;
    int br = -1, bc = -1;
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc) {
        if ((dr == 0 && dc == 0) || !finite_cell(r + dr, c + dc)) continue;
        if (dr != 0 && dc != 0 && !(finite_cell(r + dr, c) && finite_cell(r, c + dc))) continue;
        const double drop = here - field(r + dr, c + dc);
        const double slope = (dr != 0 && dc != 0) ? drop * M_SQRT1_2 : drop;
        if (drop > 0.0 && slope > best_slope) {
          best_slope = slope;
          br = r + dr;
          bc = c + dc;
        }
      }
    if (br < 0) break;
    r = br;
    c = bc;
    chain.push_back(cell_center(r, c));
  }
  if (goal) {
    int goal_r, goal_c;
    cell_of(*goal, goal_r, goal_c);
    if (goal_r != r || goal_c != c)
      throw InvalidArgument("goal: lies outside the cell (" + std::to_string(r) + ", " + std::to_string(c) +
                            ") where the field descends to");
  }

  // String pulling: from each kept vertex jump to the furthest chain point still in sight.
  auto sight = [&](const Point& a, const Point& b) { return supercover_all(a, b, finite_cell); };
  std::vector<Point> path{chain.front()};
  for (std::size_t i = 0; i + 1 < chain.size();) {
    std::size_t j = i + 1;
    while (j + 1 < chain.size() && sight(chain[i], chain[j + 1])) ++j;
    path.push_back(chain[j]);
    i = j;
  }
  if (goal && (*goal - path.back()).norm() > 0.0) {
    if (path.size() >= 2 && sight(path[path.size() - 2], *goal))
      path.back() = *goal;
    else
      path.push_back(*goal);
  }
  return path;
}

double path_length(const std::vector<Point>& path) {
  double total = 0.0;
  for (std::size_t i = 1; i < path.size(); ++i) total += (path[i] - path[i - 1]).norm();
  return total;
}

OccupancyGrid coarsen_obstacles(ConstOccupancyView grid, int factor) {
  require_nonempty(grid, "grid");
  if (factor < 1 || factor > kMaxCoarsenFactor)
    throw InvalidArgument("factor: expected 1 <= factor <= " + std::to_string(kMaxCoarsenFactor) + ", got " +
                          std::to_string(factor));
  const int rows = (grid.rows + factor - 1) / factor, cols = (grid.cols + factor - 1) / factor;
  OccupancyGrid out(rows, cols, kUnknown);
  // Per block row: the column maxima over its cell rows (a vectorised pass), then the maximum of each block.
  thread_local std::vector<std::int8_t> column_max;
  column_max.resize(static_cast<std::size_t>(grid.cols));
  for (int block_row = 0; block_row < rows; ++block_row) {
    std::int8_t* __restrict highest = column_max.data();
    std::fill(highest, highest + grid.cols, std::numeric_limits<std::int8_t>::min());
    for (int r = block_row * factor, r_end = std::min(grid.rows, r + factor); r < r_end; ++r) {
      const std::int8_t* __restrict src = grid.data + grid.index(r, 0);
      for (int c = 0; c < grid.cols; ++c) highest[c] = std::max(highest[c], src[c]);
    }
    std::int8_t* dst = out.data() + static_cast<std::size_t>(block_row) * cols;
    for (int block = 0; block < cols; ++block) {
      std::int8_t m = std::numeric_limits<std::int8_t>::min();
      for (int c = block * factor, c_end = std::min(grid.cols, c + factor); c < c_end; ++c) m = std::max(m, highest[c]);
      if (is_occupied(m)) dst[block] = kOccupied;
    }
  }
  return out;
}

}  // namespace macronav
