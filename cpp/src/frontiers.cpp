#include "macronav/frontiers.hpp"

#include <algorithm>
#include <cstring>
#include <string>

#include <opencv2/imgproc.hpp>

namespace macronav {

void frontier_mask(ConstOccupancyView belief, std::uint8_t* out) {
  require_nonempty(belief, "belief");
  const int rows = belief.rows, cols = belief.cols;
  // unknown_cols[c + 1]: is any of the (up to) three vertical neighbours of column c in rows r-1..r+1 unknown;
  // padded by one column each side so the horizontal OR needs no border cases.
  std::vector<std::uint8_t> unknown_cols(static_cast<std::size_t>(cols) + 2, 0);
  for (int r = 0; r < rows; ++r) {
    const std::int8_t* above = belief.data + belief.index(std::max(r - 1, 0), 0);
    const std::int8_t* here = belief.data + belief.index(r, 0);
    const std::int8_t* below = belief.data + belief.index(std::min(r + 1, rows - 1), 0);
    for (int c = 0; c < cols; ++c)
      unknown_cols[c + 1] = static_cast<std::uint8_t>((above[c] < 0) | (here[c] < 0) | (below[c] < 0));
    std::uint8_t* dst = out + belief.index(r, 0);
    for (int c = 0; c < cols; ++c)
      dst[c] = static_cast<std::uint8_t>(is_free(here[c]) &
                                         (unknown_cols[c] | unknown_cols[c + 1] | unknown_cols[c + 2]));
  }
}

std::vector<std::uint8_t> frontier_mask(ConstOccupancyView belief) {
  require_nonempty(belief, "belief");
  std::vector<std::uint8_t> mask(belief.size());
  frontier_mask(belief, mask.data());
  return mask;
}

Frontiers frontiers(ConstOccupancyView belief, int min_cluster_size) {
  require_nonempty(belief, "belief");
  if (min_cluster_size < 1)
    throw InvalidArgument("min_cluster_size: expected an integer >= 1, got " + std::to_string(min_cluster_size));
  std::vector<std::uint8_t> mask = frontier_mask(belief);
  // Frontier cells are sparse: gather them in raster order once, label only their bounding box with OpenCV,
  // and read labels back at those cells instead of sweeping the whole label image.
  std::vector<std::size_t> cells;
  {
    const std::uint8_t* data = mask.data();
    const std::size_t n = mask.size();
    for (std::size_t i = 0; i < n;) {
      const void* hit = std::memchr(data + i, 1, n - i);
      if (hit == nullptr) break;
      const std::size_t j = static_cast<std::size_t>(static_cast<const std::uint8_t*>(hit) - data);
      cells.push_back(j);
      i = j + 1;
    }
  }
  Frontiers out;
  if (cells.empty()) return out;
  const std::size_t cols = static_cast<std::size_t>(belief.cols);
  const int r0 = static_cast<int>(cells.front() / cols), r1 = static_cast<int>(cells.back() / cols);
  int c0 = belief.cols, c1 = -1;
  for (std::size_t j : cells) {
    const int c = static_cast<int>(j % cols);
    c0 = std::min(c0, c);
    c1 = std::max(c1, c);
  }
  const cv::Mat full(belief.rows, belief.cols, CV_8U, mask.data());
  const cv::Mat roi = full(cv::Range(r0, r1 + 1), cv::Range(c0, c1 + 1));
  cv::Mat labels;
  const int n_labels = cv::connectedComponents(roi, labels, 8, CV_32S);
  std::vector<std::int32_t> cell_label(cells.size());
  std::vector<std::int32_t> area(static_cast<std::size_t>(n_labels), 0);
  for (std::size_t k = 0; k < cells.size(); ++k) {
    const int r = static_cast<int>(cells[k] / cols), c = static_cast<int>(cells[k] % cols);
    cell_label[k] = labels.at<std::int32_t>(r - r0, c - c0);
    ++area[cell_label[k]];
  }

  // Renumber the OpenCV labels by first appearance in raster order, dropping small clusters.
  std::vector<std::int32_t> final_label(static_cast<std::size_t>(n_labels), -2);  // -2: not seen yet
  std::int32_t next = 0;
  std::vector<std::int64_t> sum_x, sum_y;
  for (std::size_t k = 0; k < cells.size(); ++k) {
    std::int32_t& f = final_label[cell_label[k]];
    if (f == -2) {
      f = area[cell_label[k]] >= min_cluster_size ? next++ : -1;
      if (f >= 0) {
        out.sizes.push_back(0);
        sum_x.push_back(0);
        sum_y.push_back(0);
      }
    }
    if (f < 0) continue;
    const int r = static_cast<int>(cells[k] / cols), c = static_cast<int>(cells[k] % cols);
    out.cells.push_back(c);
    out.cells.push_back(r);
    out.labels.push_back(f);
    ++out.sizes[f];
    sum_x[f] += c;
    sum_y[f] += r;
  }
  out.centroids.resize(2 * out.sizes.size());
  for (std::size_t k = 0; k < out.sizes.size(); ++k) {
    out.centroids[2 * k] = static_cast<double>(sum_x[k]) / out.sizes[k] + 0.5;
    out.centroids[2 * k + 1] = static_cast<double>(sum_y[k]) / out.sizes[k] + 0.5;
  }
  return out;
}

}  // namespace macronav
