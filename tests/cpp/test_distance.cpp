#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "macronav/distance.hpp"

using namespace macronav;

namespace {

// Brute force: distance from each cell centre to the nearest blocking cell centre, the border as a ring.
Grid<float> brute_distance(const OccupancyGrid& g, const DistanceOptions& opts) {
  Grid<float> out(g.rows(), g.cols(), std::numeric_limits<float>::infinity());
  for (int r = 0; r < g.rows(); ++r)
    for (int c = 0; c < g.cols(); ++c) {
      double best = std::numeric_limits<double>::infinity();
      for (int rr = -1; rr <= g.rows(); ++rr)
        for (int cc = -1; cc <= g.cols(); ++cc) {
          const bool outside = rr < 0 || cc < 0 || rr >= g.rows() || cc >= g.cols();
          const bool blocks = outside ? opts.border_is_obstacle : is_blocking(g(rr, cc), opts);
          if (blocks) best = std::min(best, std::hypot(rr - r, cc - c));
        }
      out(r, c) = static_cast<float>(best);
    }
  return out;
}

}  // namespace

TEST(Distance, MatchesBruteForceOnRandomGrids) {
  std::mt19937 rng(3);
  const std::int8_t values[] = {kFree, kFree, kFree, kFree, kOccupied, kUnknown, 40};
  for (int trial = 0; trial < 20; ++trial) {
    const int rows = 1 + static_cast<int>(rng() % 17), cols = 1 + static_cast<int>(rng() % 17);
    OccupancyGrid g(rows, cols);
    for (auto& v : g.storage()) v = values[rng() % 7];
    for (bool unknown : {true, false})
      for (bool border : {true, false}) {
        DistanceOptions opts{unknown, border};
        Grid<float> got = distance_to_obstacle(g.view(), opts);
        Grid<float> want = brute_distance(g, opts);
        for (int r = 0; r < rows; ++r)
          for (int c = 0; c < cols; ++c) {
            if (std::isinf(want(r, c))) {
              EXPECT_TRUE(std::isinf(got(r, c)));
            } else {
              EXPECT_NEAR(got(r, c), want(r, c), 1e-4) << trial << " " << r << " " << c;
            }
          }
      }
  }
}

TEST(Distance, BorderCountsAsObstacle) {
  OccupancyGrid g(5, 9, kFree);
  Grid<float> d = distance_to_obstacle(g.view());
  EXPECT_FLOAT_EQ(d(0, 4), 1.0f);
  EXPECT_FLOAT_EQ(d(2, 4), 3.0f);  // 3 rows to either edge ring
  EXPECT_FLOAT_EQ(d(2, 0), 1.0f);
}

TEST(Distance, NothingBlockingIsInfinite) {
  OccupancyGrid g(4, 6, kFree);
  g(1, 1) = kUnknown;
  Grid<float> d = distance_to_obstacle(g.view(), DistanceOptions{false, false});
  for (float v : d.storage()) EXPECT_TRUE(std::isinf(v));
  d = distance_to_obstacle(g.view(), DistanceOptions{true, false});
  EXPECT_FLOAT_EQ(d(1, 1), 0.0f);
  EXPECT_FLOAT_EQ(d(3, 5), static_cast<float>(std::hypot(2, 4)));
}

TEST(Distance, WindowIsExactWithinItsMargin) {
  OccupancyGrid g(40, 50, kFree);
  g(10, 12) = kOccupied;
  g(30, 40) = kOccupied;
  Grid<float> full = distance_to_obstacle(g.view());
  std::vector<float> win(12 * 15);
  distance_to_obstacle_window(g.view(), 5, 8, 12, 15, win.data());
  for (int r = 0; r < 12; ++r)
    for (int c = 0; c < 15; ++c) {
      EXPECT_GE(win[r * 15 + c] + 1e-5f, full(5 + r, 8 + c));  // an upper bound everywhere
      if (full(5 + r, 8 + c) <= 3.0f && r >= 3 && r < 9 && c >= 3 && c < 12)
        EXPECT_FLOAT_EQ(win[r * 15 + c], full(5 + r, 8 + c));
    }
  // A window past the map: outside cells block.
  std::vector<float> edge(4 * 4);
  distance_to_obstacle_window(g.view(), -2, -2, 4, 4, edge.data());
  EXPECT_FLOAT_EQ(edge[0], 0.0f);
  EXPECT_FLOAT_EQ(edge[2 * 4 + 2], 1.0f);
}

TEST(Distance, RejectsBadInput) {
  OccupancyGrid g(3, 3);
  Grid<float> wrong(2, 3);
  EXPECT_THROW(distance_to_obstacle(g.view(), wrong.view()), InvalidArgument);
  EXPECT_THROW(distance_to_obstacle(ConstOccupancyView{}), InvalidArgument);
  float out;
  EXPECT_THROW(distance_to_obstacle_window(g.view(), 0, 0, 0, 1, &out), InvalidArgument);
}
