#include "macronav/frontiers.hpp"

#include <algorithm>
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
  // Label only the bounding box of the frontier cells; frontiers are sparse.
  int r0 = belief.rows, r1 = -1, c0 = belief.cols, c1 = -1;
  for (int r = 0; r < belief.rows; ++r) {
    const std::uint8_t* row = mask.data() + belief.index(r, 0);
    const std::uint8_t* first = std::find(row, row + belief.cols, 1);
    if (first == row + belief.cols) continue;
    const std::uint8_t* last = std::find(std::make_reverse_iterator(row + belief.cols),
                                         std::make_reverse_iterator(row), 1).base() - 1;
    r0 = std::min(r0, r);
    r1 = r;
    c0 = std::min(c0, static_cast<int>(first - row));
    c1 = std::max(c1, static_cast<int>(last - row));
  }
  Frontiers out;
  if (r1 < 0) return out;
  const cv::Mat full(belief.rows, belief.cols, CV_8U, mask.data());
  const cv::Mat roi = full(cv::Range(r0, r1 + 1), cv::Range(c0, c1 + 1));
  cv::Mat labels, stats, centroids;
  const int n_labels = cv::connectedComponentsWithStats(roi, labels, stats, centroids, 8, CV_32S);

  // Renumber the OpenCV labels by first appearance in raster order, dropping small clusters.
  std::vector<std::int32_t> final_label(static_cast<std::size_t>(n_labels), -2);  // -2: not seen yet
  std::int32_t next = 0;
  std::vector<std::int64_t> sum_x, sum_y;
  for (int r = 0; r < labels.rows; ++r) {
    const std::int32_t* lab = labels.ptr<std::int32_t>(r);
    for (int c = 0; c < labels.cols; ++c) {
      const std::int32_t l = lab[c];
      if (l == 0) continue;
      std::int32_t& f = final_label[l];
      if (f == -2) {
        f = stats.at<std::int32_t>(l, cv::CC_STAT_AREA) >= min_cluster_size ? next++ : -1;
        if (f >= 0) {
          out.sizes.push_back(0);
          sum_x.push_back(0);
          sum_y.push_back(0);
        }
      }
      if (f < 0) continue;
      out.cells.push_back(c + c0);
      out.cells.push_back(r + r0);
      out.labels.push_back(f);
      ++out.sizes[f];
      sum_x[f] += c + c0;
      sum_y[f] += r + r0;
    }
  }
  out.centroids.resize(2 * out.sizes.size());
  for (std::size_t k = 0; k < out.sizes.size(); ++k) {
    out.centroids[2 * k] = static_cast<double>(sum_x[k]) / out.sizes[k] + 0.5;
    out.centroids[2 * k + 1] = static_cast<double>(sum_y[k]) / out.sizes[k] + 0.5;
  }
  return out;
}

}  // namespace macronav
