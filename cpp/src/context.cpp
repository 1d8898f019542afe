#include "macronav/context.hpp"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

namespace macronav {

namespace {

// Sparse area weights of one axis: output pixel i covers [i*s, (i+1)*s) cells (s = window / size) and
// takes each cell with its overlap / s.
struct AxisWeights {
  std::vector<int> first;     // first cell of pixel i
  std::vector<int> offset;    // start of pixel i's weights in `weight` (size + 1 entries)
  std::vector<float> weight;  // overlaps / s
};

AxisWeights area_weights(int window, int size) {
  AxisWeights w;
  w.first.resize(size);
  w.offset.resize(size + 1);
  const double s = static_cast<double>(window) / size;
  for (int i = 0; i < size; ++i) {
    const double lo = i * s, hi = (i + 1) * s;
    const int j0 = static_cast<int>(std::floor(lo));
    const int j1 = std::min(window, static_cast<int>(std::ceil(hi)));
    w.first[i] = j0;
    w.offset[i] = static_cast<int>(w.weight.size());
    for (int j = j0; j < j1; ++j)
      w.weight.push_back(static_cast<float>((std::min(hi, j + 1.0) - std::max(lo, static_cast<double>(j))) / s));
  }
  w.offset[size] = static_cast<int>(w.weight.size());
  return w;
}

// Separable area mean of the `window x window` patch into `out` (`size x size`), down the columns first
// (vectorises over the window's width), then along rows. Only patch rows [r_lo, r_hi) and columns [c_lo, c_hi)
// (window coordinates) can be non-zero; `scratch` is reused between calls.
void area_resample(const float* patch, int window, int size, const AxisWeights& w, int r_lo, int r_hi, int c_lo,
                   int c_hi, std::vector<float>& scratch, float* out) {
  scratch.resize(static_cast<std::size_t>(size) * window);
  for (int i = 0; i < size; ++i) {
    float* dst_row = scratch.data() + static_cast<std::size_t>(i) * window;
    std::fill(dst_row, dst_row + window, 0.0f);
    for (int k = 0, n = w.offset[i + 1] - w.offset[i]; k < n; ++k) {
      const int r = w.first[i] + k;
      if (r < r_lo || r >= r_hi) continue;  // rows outside the map are all 0
      const float wk = w.weight[w.offset[i] + k];
      const float* src = patch + static_cast<std::size_t>(r) * window;
      for (int c = c_lo; c < c_hi; ++c) dst_row[c] += wk * src[c];
    }
  }
  for (int i = 0; i < size; ++i) {
    const float* src = scratch.data() + static_cast<std::size_t>(i) * window;
    float* o = out + static_cast<std::size_t>(i) * size;
    for (int j = 0; j < size; ++j) {
      float acc = 0.0f;
      const float* wj = w.weight.data() + w.offset[j];
      const float* sj = src + w.first[j];
      for (int k = 0, n = w.offset[j + 1] - w.offset[j]; k < n; ++k) acc += wj[k] * sj[k];
      // Weights may sum to 1 +- 1 ulp: keep the documented range [-1, 1] exact.
      o[j] = std::min(1.0f, std::max(-1.0f, acc));
    }
  }
}

// Sets to -1 every pixel of `out` whose `f x f` block of `patch` holds an occupied cell (-1): an integer factor.
// Context values are -1, 0 or 1, so a block holds an occupied cell exactly when its minimum is -1; the column
// minima over the block's rows come first (a vectorised pass over the window's width).
void keep_block_obstacles(const float* patch, int window, int size, float* out) {
  const int f = window / size;
  thread_local std::vector<float> column_min;
  column_min.resize(static_cast<std::size_t>(window));
  for (int i = 0; i < size; ++i) {
    float* __restrict lowest = column_min.data();
    std::fill(lowest, lowest + window, 1.0f);
    for (int r = i * f; r < (i + 1) * f; ++r) {
      const float* __restrict row = patch + static_cast<std::size_t>(r) * window;
      for (int c = 0; c < window; ++c) lowest[c] = std::min(lowest[c], row[c]);
    }
    float* o = out + static_cast<std::size_t>(i) * size;
    for (int j = 0; j < size; ++j) {
      float m = 1.0f;
      for (int c = j * f; c < (j + 1) * f; ++c) m = std::min(m, lowest[c]);
      if (m == -1.0f) o[j] = -1.0f;
    }
  }
}

}  // namespace

int context_window_origin(double center, int window) noexcept {
  return static_cast<int>(std::floor(center - 0.5 * window + 0.5));
}

void render_context(ConstOccupancyView belief, const Point& center, int window, int size, float* out,
                    bool keep_obstacles) {
  require_nonempty(belief, "belief");
  require_inside(belief, center, "center");
  if (window < 1 || window > kMaxContextSide)
    throw InvalidArgument("window: expected 1 <= window <= " + std::to_string(kMaxContextSide) + ", got " +
                          std::to_string(window));
  if (size < 1 || size > kMaxContextSide)
    throw InvalidArgument("size: expected 1 <= size <= " + std::to_string(kMaxContextSide) + ", got " +
                          std::to_string(size));
  if (out == nullptr) throw InvalidArgument("out: missing output buffer");

  const int row0 = context_window_origin(center.y(), window), col0 = context_window_origin(center.x(), window);
  // Only the part of the window inside the map is read; the rest stays unknown (0).
  const int r_lo = std::max(row0, 0), r_hi = std::min(row0 + window, belief.rows);
  const int c_lo = std::max(col0, 0), c_hi = std::min(col0 + window, belief.cols);
  // Scratch buffers are reused per thread: fresh large allocations cost page faults on every call.
  thread_local std::vector<float> patch, scratch, occupied, occupied_share;
  float* dst = out;
  if (window != size) {
    patch.resize(static_cast<std::size_t>(window) * window);
    dst = patch.data();
  }
  std::fill(dst, dst + static_cast<std::size_t>(window) * window, 0.0f);
  for (int r = r_lo; r < r_hi; ++r) {
    const std::int8_t* src = belief.data + belief.index(r, 0);
    float* row = dst + static_cast<std::size_t>(r - row0) * window;
    for (int c = c_lo; c < c_hi; ++c) row[c - col0] = context_value(src[c]);
  }
  if (window == size) return;  // one cell per pixel: an occupied cell is already -1

  const AxisWeights w = area_weights(window, size);
  const int pr_lo = r_lo - row0, pr_hi = r_hi - row0, pc_lo = c_lo - col0, pc_hi = c_hi - col0;
  area_resample(patch.data(), window, size, w, pr_lo, pr_hi, pc_lo, pc_hi, scratch, out);
  if (!keep_obstacles) return;
  if (window % size == 0) {
    keep_block_obstacles(patch.data(), window, size, out);
    return;
  }
  // Fractional footprints: the occupied share of each pixel, by the same area weights.
  occupied.resize(patch.size());
  for (std::size_t i = 0; i < patch.size(); ++i) occupied[i] = patch[i] == -1.0f ? 1.0f : 0.0f;
  occupied_share.resize(static_cast<std::size_t>(size) * size);
  area_resample(occupied.data(), window, size, w, pr_lo, pr_hi, pc_lo, pc_hi, scratch, occupied_share.data());
  for (std::size_t i = 0; i < occupied_share.size(); ++i)
    if (occupied_share[i] > kContextObstacleWeight) out[i] = -1.0f;
}

Grid<float> render_context(ConstOccupancyView belief, const Point& center, int window, int size,
                           bool keep_obstacles) {
  if (size < 1 || size > kMaxContextSide)
    throw InvalidArgument("size: expected 1 <= size <= " + std::to_string(kMaxContextSide) + ", got " +
                          std::to_string(size));
  Grid<float> out(size, size);
  render_context(belief, center, window, size, out.data(), keep_obstacles);
  return out;
}

}  // namespace macronav
