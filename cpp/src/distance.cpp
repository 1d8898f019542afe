#include "macronav/distance.hpp"

#include <algorithm>
#include <limits>

#include <opencv2/imgproc.hpp>

namespace macronav {

namespace {

// Distance transform of the padded window [row0-1, row0+rows+1) x [col0-1, col0+cols+1): the one-cell pad
// lets the map border act as a ring of obstacles when the window reaches it. Writes the inner window.
void window_transform(ConstOccupancyView grid, int row0, int col0, int rows, int cols, float* out,
                      const DistanceOptions& opts) {
  const int prow = rows + 2, pcol = cols + 2;
  cv::Mat mask(prow, pcol, CV_8UC1);
  const std::uint8_t outside = opts.border_is_obstacle ? 0 : 255;
  bool any_blocking = false;
  for (int pr = 0; pr < prow; ++pr) {
    const int r = row0 - 1 + pr;
    std::uint8_t* m = mask.ptr<std::uint8_t>(pr);
    if (r < 0 || r >= grid.rows) {
      std::fill(m, m + pcol, outside);
      any_blocking |= outside == 0;
      continue;
    }
    const std::int8_t* g = grid.data + grid.index(r, 0);
    for (int pc = 0; pc < pcol; ++pc) {
      const int c = col0 - 1 + pc;
      const bool blocks = (c < 0 || c >= grid.cols) ? outside == 0 : is_blocking(g[c], opts);
      m[pc] = blocks ? 0 : 255;
      any_blocking |= blocks;
    }
  }
  if (!any_blocking) {
    std::fill(out, out + static_cast<std::size_t>(rows) * cols, std::numeric_limits<float>::infinity());
    return;
  }
  cv::Mat dist;
  cv::distanceTransform(mask, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE, CV_32F);
  for (int r = 0; r < rows; ++r) {
    const float* d = dist.ptr<float>(r + 1) + 1;
    std::copy(d, d + cols, out + static_cast<std::size_t>(r) * cols);
  }
}

}  // namespace

void distance_to_obstacle(ConstOccupancyView grid, FloatView out, const DistanceOptions& opts) {
  require_nonempty(grid, "grid");
  if (out.data == nullptr || out.rows != grid.rows || out.cols != grid.cols)
    throw InvalidArgument("out: expected the shape of grid");
  window_transform(grid, 0, 0, grid.rows, grid.cols, out.data, opts);
}

Grid<float> distance_to_obstacle(ConstOccupancyView grid, const DistanceOptions& opts) {
  require_nonempty(grid, "grid");
  Grid<float> out(grid.rows, grid.cols);
  distance_to_obstacle(grid, out.view(), opts);
  return out;
}

void distance_to_obstacle_window(ConstOccupancyView grid, int row0, int col0, int rows, int cols, float* out,
                                 const DistanceOptions& opts) {
  require_nonempty(grid, "grid");
  if (rows <= 0 || cols <= 0 || out == nullptr) throw InvalidArgument("window: must be non-empty");
  window_transform(grid, row0, col0, rows, cols, out, opts);
}

}  // namespace macronav
