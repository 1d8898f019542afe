#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <utility>

#include "macronav/distance.hpp"
#include "macronav/random.hpp"
#include "macronav/sampling.hpp"

using namespace macronav;

TEST(SplitMix64, MatchesReferenceStream) {
  // First outputs for seed 0 (published with the algorithm by Vigna's reference implementation).
  SplitMix64 rng(0);
  EXPECT_EQ(rng.next(), 0xE220A8397B1DCDAFULL);
  EXPECT_EQ(rng.next(), 0x6E789E6AA1B965F4ULL);
  SplitMix64 r2(7);
  for (int i = 0; i < 1000; ++i) EXPECT_LT(r2.below(13), 13u);
  EXPECT_EQ(r2.below(1), 0u);
  double sum = 0.0;
  for (int i = 0; i < 10000; ++i) {
    const double u = r2.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
  }
  EXPECT_NEAR(sum / 10000, 0.5, 0.02);
}

TEST(Sampling, OpenDiskGivesAllCellsInside) {
  OccupancyGrid g(40, 40, kFree);
  const Point center(20.5, 20.5);
  auto cells = waypoint_candidates(g.view(), center, 5.0, 0.0);
  int expected = 0;
  for (int r = 0; r < 40; ++r)
    for (int c = 0; c < 40; ++c) expected += (cell_center(r, c) - center).norm() <= 5.0;
  EXPECT_EQ(static_cast<int>(cells.size()), expected);
  auto pts = sample_waypoints(g.view(), center, SamplingOptions{5.0, 1000, 0.0, 1});
  EXPECT_EQ(pts.size(), cells.size());
  std::set<std::pair<double, double>> unique;
  for (const auto& p : pts) unique.insert({p.x(), p.y()});
  EXPECT_EQ(unique.size(), pts.size());
}

TEST(Sampling, HugeRadiusCoversTheMap) {
  OccupancyGrid g(7, 9, kFree);
  EXPECT_EQ(waypoint_candidates(g.view(), Point(4.5, 3.5), 1e300, 0.0).size(), 63u);
  EXPECT_EQ(waypoint_candidates(g.view(), Point(4.5, 3.5), 1e300, 1e300).size(), 0u);
}

TEST(Sampling, WallCutsOffTheFarSide) {
  OccupancyGrid g(30, 30, kFree);
  for (int r = 0; r < 30; ++r) g(r, 18) = kOccupied;
  auto cells = waypoint_candidates(g.view(), Point(15.5, 15.5), 8.0, 0.0);
  ASSERT_FALSE(cells.empty());
  for (const auto& p : cells) EXPECT_LT(p.x(), 18.0);
}

TEST(Sampling, ClearanceMatchesFullDistanceTransform) {
  OccupancyGrid g(50, 60, kFree);
  for (int c = 10; c < 50; ++c) g(30, c) = kOccupied;
  g(20, 25) = kOccupied;
  g(12, 40) = kUnknown;
  Grid<float> dist = distance_to_obstacle(g.view());
  const Point center(30.5, 22.5);
  for (double clearance : {0.5, 1.0, 2.0, 3.5}) {
    auto cells = waypoint_candidates(g.view(), center, 12.0, clearance);
    for (const auto& p : cells) {
      EXPECT_GE(dist(static_cast<int>(p.y()), static_cast<int>(p.x())), clearance);
      EXPECT_LE((p - center).norm(), 12.0);
    }
    // Every qualifying cell is listed (the open region is connected here).
    std::size_t expected = 0;
    for (int r = 0; r < 50; ++r)
      for (int c = 0; c < 60; ++c)
        expected += is_free(g(r, c)) && dist(r, c) >= clearance && (cell_center(r, c) - center).norm() <= 12.0 &&
                    r < 30;
    EXPECT_EQ(cells.size(), expected) << clearance;
  }
}

TEST(Sampling, SameSeedSamePoints) {
  OccupancyGrid g(40, 40, kFree);
  SamplingOptions opts{10.0, 20, 1.0, 42};
  auto a = sample_waypoints(g.view(), Point(20, 20), opts);
  auto b = sample_waypoints(g.view(), Point(20, 20), opts);
  ASSERT_EQ(a.size(), 20u);
  EXPECT_EQ(a, b);
  opts.seed = 43;
  EXPECT_NE(a, sample_waypoints(g.view(), Point(20, 20), opts));
}

TEST(Sampling, CenterCellWithoutClearanceStillSeedsTheFill) {
  OccupancyGrid g(20, 20, kFree);
  for (int c = 0; c < 20; ++c) g(9, c) = kOccupied;
  // Robot just below the wall: its cell has clearance 1 < 1.5, the cells further down qualify.
  auto cells = waypoint_candidates(g.view(), Point(10.5, 10.5), 5.0, 1.5);
  ASSERT_FALSE(cells.empty());
  for (const auto& p : cells) EXPECT_GT(p.y(), 11.0);
  // An occupied robot cell: nothing reachable but through its neighbours.
  g(10, 10) = kOccupied;
  EXPECT_FALSE(waypoint_candidates(g.view(), Point(10.5, 10.5), 5.0, 0.0).empty());
}

TEST(Sampling, RejectsBadInput) {
  OccupancyGrid g(10, 10, kFree);
  EXPECT_THROW(sample_waypoints(g.view(), Point(5, 5), SamplingOptions{3.0, 0, 0.0, 0}), InvalidArgument);
  EXPECT_THROW(sample_waypoints(g.view(), Point(5, 5), SamplingOptions{-1.0, 3, 0.0, 0}), InvalidArgument);
  EXPECT_THROW(sample_waypoints(g.view(), Point(5, 5), SamplingOptions{3.0, 3, -0.5, 0}), InvalidArgument);
  EXPECT_THROW(sample_waypoints(g.view(), Point(10.0, 5), SamplingOptions{}), InvalidArgument);
  EXPECT_THROW(sample_waypoints(g.view(), Point(std::nan(""), 5), SamplingOptions{}), InvalidArgument);
}

TEST(Sampling, RandomGridsStayInsideTheRules) {
  SplitMix64 rng(5);
  const std::int8_t values[] = {kFree, kFree, kFree, kOccupied, kUnknown, 40};
  for (int trial = 0; trial < 300; ++trial) {
    const int rows = 1 + static_cast<int>(rng.below(30)), cols = 1 + static_cast<int>(rng.below(30));
    OccupancyGrid g(rows, cols);
    for (auto& v : g.storage()) v = values[rng.below(6)];
    const Point center(rng.uniform() * cols, rng.uniform() * rows);
    SamplingOptions opts{rng.uniform() * 20.0, 1 + static_cast<int>(rng.below(40)), rng.below(4) * 0.8,
                         static_cast<std::uint64_t>(trial)};
    Grid<float> dist = distance_to_obstacle(g.view());
    auto pts = sample_waypoints(g.view(), center, opts);
    EXPECT_LE(pts.size(), static_cast<std::size_t>(opts.k));
    std::set<std::pair<double, double>> unique;
    for (const auto& p : pts) {
      const int r = static_cast<int>(p.y()), c = static_cast<int>(p.x());
      ASSERT_TRUE(g.view().contains(r, c));
      EXPECT_TRUE(is_free(g(r, c)));
      EXPECT_GE(dist(r, c), opts.clearance);
      EXPECT_LE((p - center).norm(), opts.radius);
      unique.insert({p.x(), p.y()});
    }
    EXPECT_EQ(unique.size(), pts.size());
  }
}
