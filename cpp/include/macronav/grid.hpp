/// @file grid.hpp
/// @brief Occupancy conventions and non-owning grid views shared by every map operation.
///
/// Grids are flat, row-major `(rows, cols)` arrays indexed `[row, col]`, with row = y and col = x.
/// Cell `(r, c)` covers `[c, c+1) x [r, r+1)` in cell units, so its centre is `(c + 0.5, r + 0.5)`.
/// Occupancy values follow ROS `nav_msgs/OccupancyGrid` (int8): -1 unknown, 0 free, 100 occupied,
/// 1..99 a probability in percent. Thresholds are the map_server defaults.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include <Eigen/Core>

namespace macronav {

/// Occupancy value of an unobserved cell.
constexpr std::int8_t kUnknown = -1;
/// Occupancy value of a cell observed free.
constexpr std::int8_t kFree = 0;
/// Occupancy value of a cell observed occupied.
constexpr std::int8_t kOccupied = 100;
/// A cell is free when `0 <= v < kFreeThreshold`.
constexpr std::int8_t kFreeThreshold = 25;
/// A cell is occupied when `v >= kOccupiedThreshold`.
constexpr std::int8_t kOccupiedThreshold = 65;

/// True for a known-free cell value.
constexpr bool is_free(std::int8_t v) noexcept { return v >= 0 && v < kFreeThreshold; }
/// True for an occupied cell value.
constexpr bool is_occupied(std::int8_t v) noexcept { return v >= kOccupiedThreshold; }
/// True for an unknown cell value (any negative value).
constexpr bool is_unknown(std::int8_t v) noexcept { return v < 0; }

/// A point in cell units, `(x, y)` = `(col, row)` direction.
using Point = Eigen::Vector2d;

/// Thrown for arguments that violate a documented precondition (the Python layer maps it to ValueError).
class InvalidArgument : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Non-owning view of a row-major grid. `T` may be const-qualified for read-only access.
template <class T>
struct GridView {
  T* data = nullptr;
  int rows = 0;
  int cols = 0;

  GridView() = default;
  GridView(T* d, int r, int c) : data(d), rows(r), cols(c) {}
  /// Implicit conversion from a mutable view to a const view.
  template <class U, class = std::enable_if_t<std::is_same_v<const U, T>>>
  GridView(const GridView<U>& o) : data(o.data), rows(o.rows), cols(o.cols) {}

  std::size_t size() const noexcept { return static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols); }
  bool empty() const noexcept { return rows <= 0 || cols <= 0; }
  bool contains(int r, int c) const noexcept { return r >= 0 && c >= 0 && r < rows && c < cols; }
  /// True when the point lies inside the map area `[0, cols) x [0, rows)`.
  bool contains(const Point& p) const noexcept {
    return p.x() >= 0.0 && p.y() >= 0.0 && p.x() < cols && p.y() < rows;
  }
  std::size_t index(int r, int c) const noexcept {
    return static_cast<std::size_t>(r) * static_cast<std::size_t>(cols) + static_cast<std::size_t>(c);
  }
  T& operator()(int r, int c) const noexcept { return data[index(r, c)]; }
};

using OccupancyView = GridView<std::int8_t>;
using ConstOccupancyView = GridView<const std::int8_t>;
using FloatView = GridView<float>;
using ConstFloatView = GridView<const float>;

/// Owning row-major grid, for C++ users who do not manage their own buffers.
template <class T>
class Grid {
 public:
  Grid() = default;
  Grid(int rows, int cols, T fill = T{}) : rows_(rows), cols_(cols) {
    if (rows < 0 || cols < 0) throw InvalidArgument("Grid: rows and cols must be non-negative");
    data_.assign(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols), fill);
  }
  int rows() const noexcept { return rows_; }
  int cols() const noexcept { return cols_; }
  T* data() noexcept { return data_.data(); }
  const T* data() const noexcept { return data_.data(); }
  T& operator()(int r, int c) noexcept { return data_[static_cast<std::size_t>(r) * cols_ + c]; }
  const T& operator()(int r, int c) const noexcept { return data_[static_cast<std::size_t>(r) * cols_ + c]; }
  GridView<T> view() noexcept { return {data_.data(), rows_, cols_}; }
  GridView<const T> view() const noexcept { return {data_.data(), rows_, cols_}; }
  std::vector<T>& storage() noexcept { return data_; }

 private:
  int rows_ = 0;
  int cols_ = 0;
  std::vector<T> data_;
};

using OccupancyGrid = Grid<std::int8_t>;

/// Throws InvalidArgument naming `what` when the view is empty.
template <class T>
void require_nonempty(const GridView<T>& g, const char* what) {
  if (g.data == nullptr || g.empty()) throw InvalidArgument(std::string(what) + ": grid must be non-empty");
}

/// Throws InvalidArgument naming `what` when `p` is not finite.
void require_finite(const Point& p, const char* what);
/// Throws InvalidArgument naming `what` when `p` is not finite or lies outside the map area of `g`.
template <class T>
void require_inside(const GridView<T>& g, const Point& p, const char* what) {
  require_finite(p, what);
  if (!g.contains(p))
    throw InvalidArgument(std::string(what) + ": point (" + std::to_string(p.x()) + ", " + std::to_string(p.y()) +
                          ") lies outside the map [0, " + std::to_string(g.cols) + ") x [0, " +
                          std::to_string(g.rows) + ")");
}

/// Cell containing a point (floor of its coordinates). No bounds check.
inline void cell_of(const Point& p, int& row, int& col) noexcept {
  col = static_cast<int>(std::floor(p.x()));
  row = static_cast<int>(std::floor(p.y()));
}

/// Centre of cell `(row, col)` in cell units.
inline Point cell_center(int row, int col) noexcept { return {col + 0.5, row + 0.5}; }

}  // namespace macronav
