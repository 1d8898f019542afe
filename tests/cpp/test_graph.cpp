#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <set>

#include "macronav/graph.hpp"
#include "macronav/raycast.hpp"

using namespace macronav;

TEST(Knn, BruteForceAndKdTreeAgreeIncludingTies) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const std::size_t n = 1 + static_cast<std::size_t>(trial * 37 % 400);
    std::vector<Point> pts(n);
    std::uniform_int_distribution<int> coarse(0, 12);  // integer lattice: many equal distances and duplicates
    std::uniform_real_distribution<double> fine(0.0, 50.0);
    for (auto& p : pts) p = trial % 2 ? Point(coarse(rng), coarse(rng)) : Point(fine(rng), fine(rng));
    for (int k : {1, 3, 8, 1000}) {
      const auto brute = knn_neighbours(pts.data(), n, k, KnnMethod::kBruteForce);
      const auto tree = knn_neighbours(pts.data(), n, k, KnnMethod::kKdTree);
      EXPECT_EQ(brute, tree) << "n " << n << " k " << k;
      const std::size_t kk = std::min<std::size_t>(k, n - 1);
      ASSERT_EQ(brute.size(), n * kk);
      for (std::size_t i = 0; i < n && kk > 0; ++i) {  // the k-th distance bounds every non-neighbour
        const double dk = (pts[brute[i * kk + kk - 1]] - pts[i]).squaredNorm();
        std::set<int> chosen(brute.begin() + i * kk, brute.begin() + (i + 1) * kk);
        EXPECT_EQ(chosen.count(static_cast<int>(i)), 0u);
        for (std::size_t j = 0; j < n; ++j)
          if (j != i && !chosen.count(static_cast<int>(j))) EXPECT_GE((pts[j] - pts[i]).squaredNorm(), dk);
      }
    }
  }
}

TEST(Knn, RejectsBadK) {
  std::vector<Point> pts{{0, 0}, {1, 1}};
  EXPECT_THROW(knn_neighbours(pts.data(), 2, 0), InvalidArgument);
  EXPECT_THROW(knn_neighbours(pts.data(), 2, -3), InvalidArgument);
  EXPECT_TRUE(knn_neighbours(pts.data(), 0, 3).empty());
}

TEST(KnnGraph, EdgesAreSymmetrisedSortedAndLineOfSight) {
  OccupancyGrid g(20, 20, kFree);
  for (int r = 0; r < 20; ++r) g(r, 10) = kOccupied;
  std::vector<Point> pts{{2.5, 2.5}, {5.5, 2.5}, {14.5, 2.5}, {17.5, 2.5}, {8.5, 2.5}};
  const auto edges = knn_graph(pts.data(), pts.size(), 2, g.view());
  EXPECT_TRUE(std::is_sorted(edges.begin(), edges.end()));
  for (const auto& e : edges) {
    EXPECT_LT(e[0], e[1]);
    EXPECT_TRUE(line_of_sight(g.view(), pts[e[0]], pts[e[1]]));
  }
  // 2 and 3 are each other's nearest but 2 <-> 4 crosses the wall
  const std::vector<std::array<std::int32_t, 2>> expected{{0, 1}, {0, 4}, {1, 4}, {2, 3}};
  EXPECT_EQ(edges, expected);
  const auto tree = knn_graph(pts.data(), pts.size(), 2, g.view(), KnnMethod::kKdTree);
  EXPECT_EQ(tree, edges);
  OccupancyGrid unknown(20, 20, kUnknown);
  EXPECT_TRUE(knn_graph(pts.data(), pts.size(), 2, unknown.view()).empty());
}

TEST(Knn, RejectsHugeCoordinatesForEveryMethod) {
  // Around 1e154 the squared distances overflowed to inf, the k-d tree found nothing and the search crashed.
  OccupancyGrid g(8, 8, kFree);
  for (const double big : {1e154, -1e200, 1e13}) {
    std::vector<Point> pts{{1.0, 1.0}, {big, 2.0}, {3.0, 3.0}};
    for (const KnnMethod m : {KnnMethod::kAuto, KnnMethod::kBruteForce, KnnMethod::kKdTree}) {
      EXPECT_THROW(knn_neighbours(pts.data(), pts.size(), 2, m), InvalidArgument);
      EXPECT_THROW(knn_graph(pts.data(), pts.size(), 2, g.view(), m), InvalidArgument);
    }
  }
  // The largest accepted coordinates still give the same answer through both methods.
  std::vector<Point> far{{kKnnMaxCoordinate, kKnnMaxCoordinate}, {-kKnnMaxCoordinate, 0.0}, {0.0, 0.0}, {1.0, 0.0}};
  EXPECT_EQ(knn_neighbours(far.data(), far.size(), 2, KnnMethod::kKdTree),
            knn_neighbours(far.data(), far.size(), 2, KnnMethod::kBruteForce));
}
