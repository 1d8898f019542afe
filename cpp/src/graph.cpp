#include "macronav/graph.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>

#include <nanoflann.hpp>

#include "macronav/raycast.hpp"

namespace macronav {

namespace {

// Same expression as nanoflann's L2_Simple_Adaptor (query minus point, summed in order), so the two agree bit for bit.
inline double squared_distance(const Point& q, const Point& p) {
  const double dx = q.x() - p.x(), dy = q.y() - p.y();
  return dx * dx + dy * dy;
}

using Candidate = std::pair<double, std::int32_t>;  // (squared distance, index): sorting breaks ties by index

void take_nearest(std::vector<Candidate>& cands, std::size_t kk, std::int32_t* row) {
  std::partial_sort(cands.begin(), cands.begin() + static_cast<std::ptrdiff_t>(kk), cands.end());
  for (std::size_t t = 0; t < kk; ++t) row[t] = cands[t].second;
}

struct PointCloud {
  const Point* pts;
  std::size_t n;
  std::size_t kdtree_get_point_count() const { return n; }
  double kdtree_get_pt(std::size_t i, std::size_t dim) const { return pts[i][static_cast<Eigen::Index>(dim)]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};

using KdTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, PointCloud>, PointCloud, 2,
                                                   std::size_t>;

}  // namespace

std::vector<std::int32_t> knn_neighbours(const Point* points, std::size_t n, int k, KnnMethod method) {
  if (k <= 0) throw InvalidArgument("k: expected a positive number of neighbours, got " + std::to_string(k));
  if (n > static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max()))
    throw InvalidArgument("points: too many points");
  for (std::size_t i = 0; i < n; ++i) {
    require_finite(points[i], "points");
    if (std::abs(points[i].x()) > kKnnMaxCoordinate || std::abs(points[i].y()) > kKnnMaxCoordinate) {
      char text[96];
      std::snprintf(text, sizeof text, " (%.6g, %.6g) has a coordinate beyond +-%.0e cells", points[i].x(),
                    points[i].y(), kKnnMaxCoordinate);
      throw InvalidArgument("points: point " + std::to_string(i) + text);
    }
  }
  const std::size_t kk = n == 0 ? 0 : std::min<std::size_t>(static_cast<std::size_t>(k), n - 1);
  std::vector<std::int32_t> out(n * kk);
  if (kk == 0) return out;
  if (method == KnnMethod::kAuto)
    method = n <= kKnnBruteForceMaxPoints ? KnnMethod::kBruteForce : KnnMethod::kKdTree;
  std::vector<Candidate> cands;
  const auto brute_row = [&](std::size_t i) {
    cands.clear();
    for (std::size_t j = 0; j < n; ++j)
      if (j != i) cands.emplace_back(squared_distance(points[i], points[j]), static_cast<std::int32_t>(j));
    take_nearest(cands, kk, &out[i * kk]);
  };
  if (method == KnnMethod::kBruteForce) {
    cands.reserve(n - 1);
    for (std::size_t i = 0; i < n; ++i) brute_row(i);
    return out;
  }
  const PointCloud cloud{points, n};
  KdTree tree(2, cloud, nanoflann::KDTreeSingleIndexAdaptorParams(10));
  std::vector<std::size_t> idx(kk + 1);
  std::vector<double> dist(kk + 1);
  std::vector<std::pair<std::size_t, double>> matches;
  nanoflann::SearchParams params;
  params.sorted = false;
  for (std::size_t i = 0; i < n; ++i) {
    const double query[2] = {points[i].x(), points[i].y()};
    const std::size_t found = tree.knnSearch(query, kk + 1, idx.data(), dist.data());
    if (found == 0) {  // cannot happen for bounded finite points; never dereference an empty range
      brute_row(i);
      continue;
    }
    // Every point at most as far as the (kk+1)-th nearest (self included) is a candidate; the radius pass
    // collects all of them, so ties at that distance are broken by index exactly as in the brute force.
    const double worst = *std::max_element(dist.begin(), dist.begin() + static_cast<std::ptrdiff_t>(found));
    const double radius = std::nextafter(worst * (1.0 + 1e-12), std::numeric_limits<double>::infinity());
    matches.clear();
    tree.radiusSearch(query, radius, matches, params);
    cands.clear();
    for (const auto& mt : matches)
      if (mt.first != i) cands.emplace_back(squared_distance(points[i], points[mt.first]), static_cast<std::int32_t>(mt.first));
    if (cands.size() < kk) {  // the radius pass missed candidates (it cannot for bounded points): be exact anyway
      brute_row(i);
      continue;
    }
    take_nearest(cands, kk, &out[i * kk]);
  }
  return out;
}

std::vector<std::array<std::int32_t, 2>> knn_graph(const Point* points, std::size_t n, int k,
                                                   ConstOccupancyView grid, KnnMethod method) {
  require_nonempty(grid, "grid");
  const std::vector<std::int32_t> nbrs = knn_neighbours(points, n, k, method);
  const std::size_t kk = n == 0 ? 0 : nbrs.size() / n;
  std::vector<std::array<std::int32_t, 2>> pairs;
  pairs.reserve(nbrs.size());
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t t = 0; t < kk; ++t) {
      const std::int32_t a = static_cast<std::int32_t>(i), b = nbrs[i * kk + t];
      pairs.push_back({std::min(a, b), std::max(a, b)});
    }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  std::vector<std::array<std::int32_t, 2>> edges;
  edges.reserve(pairs.size());
  for (const auto& e : pairs)
    if (line_of_sight(grid, points[e[0]], points[e[1]])) edges.push_back(e);
  return edges;
}

}  // namespace macronav
