/// @file raycast.hpp
/// @brief The one cell traversal (supercover), the simulated 2-D LiDAR, line of sight and visibility counts.
///
/// **Line-of-sight rule** (used by every function here, by knn_graph, by geodesic_field's exact seeding and
/// shortest_path's shortening, by the log-odds insert_scan and by the horizontal walk of simulate_lidar_3d; OctoMap's own 3-D traversal, `computeRayKeys`, does the same job for
/// OccupancyMap3D::insert_point_cloud):
/// - A segment `a -> b` covers the cells produced by supercover_line(): an Amanatides–Woo traversal over the
///   half-open cells `[c, c+1) x [r, r+1)`, starting in the cell containing `a` and ending in the cell containing `b`.
/// - Endpoints are first snapped down to a lattice of `1 / 2^kLatticeBits` cell (`floor`, which never changes the
///   containing cell). The traversal then runs in exact 64-bit integer arithmetic, so it does not depend on rounding,
///   and a segment visits the same set of cells in both directions.
/// - Where the segment passes exactly through a grid corner, the two cells that share only that corner with the path
///   are visited too (all four cells around the corner). A segment therefore never slips between two diagonally
///   touching walls.
/// - A segment lying exactly on a grid line belongs to the cells on its `+x` / `+y` side (the floor convention).
/// - `line_of_sight(grid, a, b)` holds when every covered cell is inside the map and free (`is_free`); unknown,
///   uncertain and occupied cells block. It is symmetric in `a` and `b`.
///
/// The traversal is the grid walk of J. Amanatides and A. Woo, "A Fast Voxel Traversal Algorithm for Ray
/// Tracing", Eurographics 1987, done in exact integer arithmetic on the lattice, with the corner rule added (which
/// makes it the "supercover" of the segment, cf. E. Andres, "Discrete linear objects in dimension n: the standard
/// model", Graphical Models 65, 2003). Every 2-D traversal of the library goes through SupercoverSegment (walk(),
/// walk_map(), walk_unchecked()), and those share one stepping rule, written once (step_cells()).
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <algorithm>
#include <cstdlib>
#include <vector>

#include "macronav/grid.hpp"

namespace macronav {

/// Bits of the sub-cell lattice that segment endpoints are snapped to (see the file comment).
constexpr int kLatticeBits = 16;
/// One cell on that lattice.
constexpr std::int64_t kLatticeOne = std::int64_t{1} << kLatticeBits;
/// Largest coordinate magnitude, in cells, that a supercover segment accepts (keeps the integer arithmetic exact).
constexpr double kMaxSegmentCoordinate = 536870912.0;  // 2^29 cells: lattice products stay below 2^63

/// A segment prepared for an exact supercover traversal (see the file comment for the rule).
class SupercoverSegment {
 public:
  /// Prepares `a -> b`. Throws InvalidArgument when a coordinate is not finite or exceeds kMaxSegmentCoordinate.
  SupercoverSegment(const Point& a, const Point& b);

  /// Prepares the segment between two endpoints already on the lattice (`floor(coordinate * 2^kLatticeBits)`, each
  /// of magnitude at most `kMaxSegmentCoordinate * 2^kLatticeBits`); not checked. The constructor above is this
  /// after snapping; callers that reuse one snapped endpoint for many segments save the snapping.
  static SupercoverSegment from_lattice(std::int64_t ax, std::int64_t ay, std::int64_t bx, std::int64_t by) noexcept {
    SupercoverSegment s;
    s.ax_ = ax;
    s.ay_ = ay;
    s.c0_ = lattice_cell(ax);
    s.r0_ = lattice_cell(ay);
    const int c1 = lattice_cell(bx), r1 = lattice_cell(by);
    s.sx_ = c1 >= s.c0_ ? 1 : -1;
    s.sy_ = r1 >= s.r0_ ? 1 : -1;
    s.nx_ = std::abs(c1 - s.c0_);
    s.ny_ = std::abs(r1 - s.r0_);
    s.adx_ = std::abs(bx - ax);
    s.ady_ = std::abs(by - ay);
    // Lattice distances from the start to the first x and y cell boundaries in the direction of travel.
    s.dx0_ = s.sx_ > 0 ? std::int64_t{s.c0_ + 1} * kLatticeOne - ax : ax - std::int64_t{s.c0_} * kLatticeOne;
    s.dy0_ = s.sy_ > 0 ? std::int64_t{s.r0_ + 1} * kLatticeOne - ay : ay - std::int64_t{s.r0_} * kLatticeOne;
    // err = dx * ady - dy * adx compares the parameters dx / adx and dy / ady of the next crossings exactly.
    s.err0_ = s.dx0_ * s.ady_ - s.dy0_ * s.adx_;
    s.step_x_ = kLatticeOne * s.ady_;
    s.step_y_ = kLatticeOne * s.adx_;
    return s;
  }

  /// Calls `visit(col, row)` for each covered cell from `a`'s cell to `b`'s cell; `visit` returns false to stop.
  /// At a corner crossing the two side cells come before the diagonal cell (the `x` neighbour first).
  /// @return true when the traversal reached `b`'s cell without being stopped.
  template <class Visit>
  bool walk(Visit&& visit) const {
    if (!visit(c0_, r0_)) return false;
    return step_cells<Select::kBranch>(Cell{c0_, r0_, 0}, Cell{sx_, 0, 0}, Cell{0, sy_, 0},
                      [&](const Cell& cell) { return visit(cell.col, cell.row); });
  }

  /// How walk_map() ended.
  enum class WalkEnd { kReachedEnd, kStopped, kLeftMap };

  /// walk() specialised for a row-major `rows x cols` map: calls `visit(index)` with the row-major cell index and
  /// ends when the next covered cell lies outside the map. The cell where the walk ended (the last one visited, or
  /// the first outside cell) is written to `*stop_col, *stop_row` when given. Same cells, same order as walk().
  template <class Visit>
  WalkEnd walk_map(int cols, int rows, Visit&& visit, int* stop_col = nullptr, int* stop_row = nullptr) const {
    WalkEnd end = WalkEnd::kReachedEnd;
    Cell last{c0_ + sx_ * nx_, r0_ + sy_ * ny_, 0};  // b's cell, where a walk that is not stopped ends
    auto check = [&](const Cell& cell) {
      const bool inside = static_cast<unsigned>(cell.col) < static_cast<unsigned>(cols) &&
                          static_cast<unsigned>(cell.row) < static_cast<unsigned>(rows);
      if (inside && visit(cell.index)) return true;
      end = inside ? WalkEnd::kStopped : WalkEnd::kLeftMap;
      last = cell;
      return false;
    };
    const Cell first{c0_, r0_, static_cast<std::ptrdiff_t>(r0_) * cols + c0_};
    if (check(first))
      step_cells<Select::kBranch>(first, Cell{sx_, 0, sx_}, Cell{0, sy_, sy_ * static_cast<std::ptrdiff_t>(cols)},
                                  check);
    if (stop_col) *stop_col = last.col;
    if (stop_row) *stop_row = last.row;
    return end;
  }

  /// walk() over a row-major map with `cols` columns starting at `data`, without border checks: calls
  /// `visit(pointer to the cell)` for each covered cell, in walk()'s order; `visit` returns false to stop.
  /// Precondition: `a` and `b` lie in the map (then so does every covered cell, which lies in the box of the two
  /// end cells). @return true when the traversal reached `b`'s cell without being stopped.
  template <class T, class Visit>
  bool walk_unchecked(T* data, std::ptrdiff_t cols, Visit&& visit) const {
    T* first = data + static_cast<std::ptrdiff_t>(r0_) * cols + c0_;
    if (!visit(first)) return false;
    return step_cells<Select::kMask>(first, static_cast<std::ptrdiff_t>(sx_), sy_ * cols, visit);
  }

  /// Segment parameter `t` in `[0, 1]` at which the traversal enters cell `(col, row)` (0 for the first cell).
  /// Only meaningful for cells the traversal visits, or the first cell it would visit past a stop.
  double entry_param(int col, int row) const noexcept;

 private:
  std::int64_t ax_, ay_, adx_, ady_;  // lattice start and absolute lattice extent
  std::int64_t dx0_, dy0_;            // lattice distances from the start to the first x and y boundaries
  int c0_, r0_, sx_, sy_, nx_, ny_;   // first cell, step directions, number of x and y steps
  std::int64_t err0_, step_x_, step_y_;

  SupercoverSegment() = default;  // for from_lattice()

  // A cell position (or a step) for walk() and walk_map(): column, row and row-major index (walk() leaves it 0).
  struct Cell {
    int col, row;
    std::ptrdiff_t index;
    Cell operator+(const Cell& o) const noexcept { return {col + o.col, row + o.row, index + o.index}; }
  };

  // Floor division by the lattice unit: the cell of a lattice coordinate (portable, unlike a shift of a negative).
  static int lattice_cell(std::int64_t v) noexcept {
    return static_cast<int>(v >= 0 ? v / kLatticeOne : -((-v + kLatticeOne - 1) / kLatticeOne));
  }

  // How step_cells() chooses between an x and a y step: by a branch (fast where the x/y pattern is regular, as
  // along the beams of a scan) or by masks (fast for segments in all directions, whose pattern is hard to predict).
  enum class Select { kBranch, kMask };

  // `a` where `mask` is all ones, `b` where it is zero: the select of Select::kMask (a compiler may turn `?:` into
  // a jump).
  static std::int64_t pick(std::int64_t mask, std::int64_t a, std::int64_t b) noexcept {
    return (a & mask) | (b & ~mask);
  }

  // The stepping rule of the traversal, the one copy behind walk(), walk_map() and walk_unchecked(). Starting at
  // `pos` (a's cell, not visited here) it moves by `ox` (one cell along x) or `oy` (one cell along y) in the order
  // in which the segment crosses the cell boundaries, and calls `visit(pos)` for every further covered cell; at an
  // exact corner crossing it first visits the two side cells (`pos + ox`, then `pos + oy`), then the diagonal one.
  // `err = dx * ady - dy * adx` compares the segment parameters of the next x and y crossings exactly (dx, dy: the
  // lattice distances still to go to them). `Pos + Off` is the next position (a Cell, a pointer, an index).
  template <Select kSelect, class Pos, class Off, class Visit>
  bool step_cells(Pos pos, Off ox, Off oy, Visit&& visit) const {
    // Locals, not members: a visit that writes memory (a map of bytes) could otherwise alias them, forcing reloads.
    int nx = nx_, ny = ny_;
    std::int64_t err = err0_;
    const std::int64_t step_x = step_x_, step_y = step_y_;
    // Exactly through a corner: the two side cells touch the segment as well.
    auto corner = [&] {
      if (!visit(pos + ox) || !visit(pos + oy)) return false;
      pos = pos + ox + oy;
      --nx;
      --ny;
      err += step_x - step_y;
      return true;
    };
    while (nx > 0 && ny > 0) {
      // The next x boundary comes first when err < 0, the next y boundary when err > 0.
      if constexpr (kSelect == Select::kBranch) {
        if (err < 0) {
          pos = pos + ox;
          err += step_x;
          --nx;
        } else if (err > 0) {
          pos = pos + oy;
          err -= step_y;
          --ny;
        } else if (!corner()) {
          return false;
        }
      } else if (err != 0) {
        const std::int64_t x_first = -static_cast<std::int64_t>(err < 0);  // all ones or zero
        pos = pos + pick(x_first, ox, oy);
        err += pick(x_first, step_x, -step_y);
        nx += static_cast<int>(x_first);
        ny -= static_cast<int>(x_first + 1);
      } else if (!corner()) {
        return false;
      }
      if (!visit(pos)) return false;
    }
    for (; nx > 0; --nx) {
      pos = pos + ox;
      if (!visit(pos)) return false;
    }
    for (; ny > 0; --ny) {
      pos = pos + oy;
      if (!visit(pos)) return false;
    }
    return true;
  }
};

/// Visits the supercover cells of `a -> b` (see SupercoverSegment::walk). @return true when not stopped.
template <class Visit>
bool supercover_line(const Point& a, const Point& b, Visit&& visit) {
  return SupercoverSegment(a, b).walk(visit);
}

/// The supercover cells of `a -> b` as `(col, row)` pairs, in traversal order.
std::vector<Eigen::Vector2i> supercover_cells(const Point& a, const Point& b);

/// Simulated 2-D LiDAR scan written into a belief map.
///
/// All beams start at the centre of the cell `(c0, r0)` containing `origin` (the sub-cell position is not used, as
/// in a grid sensor model). Beam `i` has direction `d_i` at angle `2*pi*i / n_beams` (from `+x` towards `+y`;
/// multiples of 45 degrees are exact) and covers the supercover cells of the segment `(0.5, 0.5) -> (0.5, 0.5) +
/// r * d_i` shifted by `(c0, r0)`, where `r = min(max_range, hypot(cols, rows) + 2)`: the beam from the cell centre
/// with its end snapped to the lattice relative to the cell, so every origin cell sees the same cell pattern.
/// Along each beam, free cells of `truth` are written FREE into `belief`; the first occupied cell is written
/// OCCUPIED and ends the beam. A beam also ends, without writing, at the map border and at a truth cell that is
/// neither free nor occupied (unknown or uncertain).
///
/// Speed (exact, same result): the beams' cell offsets are precomputed once per `(n_beams, r, cols)` and kept in a
/// small thread-safe cache, a beam that shares its first cells with the previous beam resumes after them (or is
/// skipped when the previous beam ended among them), and beams that stay inside the map skip border checks.
/// Ranges above 4096 cells or tables above 2^23 cells are traversed directly instead.
/// @param truth ground-truth grid; @param belief grid of the same shape, updated in place (may alias `truth`).
/// @param origin sensor position inside the map; @param max_range range in cells (>= 0); @param n_beams > 0.
/// @return the number of belief cells whose value changed.
/// @throws InvalidArgument for empty or mismatched grids, an origin outside the map, a negative range or n_beams <= 0.
int simulate_scan(ConstOccupancyView truth, OccupancyView belief, const Point& origin, double max_range,
                  int n_beams = 720);

/// Options of cast_rays().
struct RayCastOptions {
  int n_beams = 720;         ///< number of beams, evenly spread over 360 degrees (> 0)
  double range_noise = 0.0;  ///< standard deviation (cells) of Gaussian noise added to ranges of beams that hit
  double dropout = 0.0;      ///< probability in [0, 1] that a beam returns nothing (range NaN, hit false)
  std::uint64_t seed = 0;    ///< seed of the noise and dropout draws
};

/// Ranges of simulated beams (same beam geometry as simulate_scan) against `truth`, written to `ranges[n_beams]`
/// and `hits[n_beams]`.
///
/// A beam that enters an occupied cell reports the distance from `origin` to where it enters that cell and hit=true
/// (plus noise, clamped to `[0, max_range]`). Otherwise it reports `max_range`, or the distance to where it leaves
/// the map or enters a non-free, non-occupied cell, with hit=false (no noise). Dropped beams report NaN, hit=false.
/// Each beam draws one uniform and one normal number, in order, from a SplitMix64 stream seeded by `seed`, so results
/// are reproducible for a seed on every platform (up to libm rounding of the Box-Muller log and cos).
void cast_rays(ConstOccupancyView truth, const Point& origin, double max_range, const RayCastOptions& options,
               double* ranges, bool* hits);

/// Line of sight between `a` and `b` on `grid` (see the file comment). False when either point lies outside the map.
bool line_of_sight(ConstOccupancyView grid, const Point& a, const Point& b);

/// Batched line_of_sight(): `out[i] = line_of_sight(grid, a[i], b[i])` for `i < n`.
void line_of_sight_many(ConstOccupancyView grid, const Point* a, const Point* b, std::size_t n, bool* out);

/// Visibility counts (the node utility): `out[i]` is the number of targets `j` whose cell (the cell containing
/// `targets[j]`) is inside the map, lies with its centre within `max_range` of `points[i]`, and is in line of sight
/// of `points[i]` as line_of_sight(grid, points[i], centre of that cell) decides. Points outside the map see nothing.
/// Repeated targets count repeatedly. Exact; accelerated by spatial buckets and free-rectangle checks.
void count_visible(ConstOccupancyView grid, const Point* points, std::size_t n, const Point* targets, std::size_t m,
                   double max_range, std::int32_t* out);

/// count_visible() with the targets given as a mask: `out[i]` is the number of cells `(r, c)` with `mask(r, c) != 0`
/// whose centre lies within `max_range` of `points[i]` and is in line of sight of `points[i]` (line_of_sight() to
/// the centre), i.e. count_visible() with one target per nonzero mask cell. Points outside the map see nothing.
/// Saves the caller building a target list (e.g. the frontier mask of the belief, for node utilities): only the
/// mask cells within range of the points are read.
/// @param mask a grid of the same shape as `grid` (nonzero = target).
/// @throws InvalidArgument for empty or mismatched grids, non-finite points, or a negative / non-finite range.
void count_visible_mask(ConstOccupancyView grid, const Point* points, std::size_t n,
                        GridView<const std::uint8_t> mask, double max_range, std::int32_t* out);

}  // namespace macronav
