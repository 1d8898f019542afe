#include "macronav/context.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include <opencv2/imgproc.hpp>

namespace macronav {

int context_window_origin(double center, int window) noexcept {
  return static_cast<int>(std::floor(center - 0.5 * window + 0.5));
}

void render_context(ConstOccupancyView belief, const Point& center, int window, int size, float* out) {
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
  cv::Mat dst(size, size, CV_32FC1, out);
  cv::Mat patch = window == size ? dst : cv::Mat(window, window, CV_32FC1);
  patch.setTo(0.0f);
  // Only the part of the window inside the map is read; the rest stays unknown (0).
  const int r_lo = std::max(row0, 0), r_hi = std::min(row0 + window, belief.rows);
  const int c_lo = std::max(col0, 0), c_hi = std::min(col0 + window, belief.cols);
  for (int r = r_lo; r < r_hi; ++r) {
    const std::int8_t* src = belief.data + belief.index(r, 0);
    float* dstrow = patch.ptr<float>(r - row0);
    for (int c = c_lo; c < c_hi; ++c) dstrow[c - col0] = context_value(src[c]);
  }
  if (window != size) {
    cv::resize(patch, dst, dst.size(), 0.0, 0.0, cv::INTER_AREA);
    // Area weights may sum to 1 +- 1 ulp: keep the documented range [-1, 1] exact.
    const std::size_t n = static_cast<std::size_t>(size) * size;
    for (std::size_t i = 0; i < n; ++i) out[i] = std::min(1.0f, std::max(-1.0f, out[i]));
  }
}

Grid<float> render_context(ConstOccupancyView belief, const Point& center, int window, int size) {
  if (size < 1 || size > kMaxContextSide)
    throw InvalidArgument("size: expected 1 <= size <= " + std::to_string(kMaxContextSide) + ", got " +
                          std::to_string(size));
  Grid<float> out(size, size);
  render_context(belief, center, window, size, out.data());
  return out;
}

}  // namespace macronav
