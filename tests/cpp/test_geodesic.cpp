#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "macronav/geodesic.hpp"
#include "macronav/random.hpp"

using namespace macronav;

TEST(Geodesic, OpenMapIsCloseToEuclidean) {
  OccupancyGrid g(81, 81, kFree);
  for (const Point goal : {Point(40.5, 40.5), Point(40.2, 39.9), Point(3.7, 77.1)}) {
    Grid<float> f = geodesic_field(g.view(), goal);
    double worst = 0.0;
    for (int r = 0; r < 81; ++r)
      for (int c = 0; c < 81; ++c) {
        const double e = (cell_center(r, c) - goal).norm();
        if (e >= 10.0) worst = std::max(worst, std::abs(f(r, c) - e) / e);
        if (e <= kGeodesicExactRadius) EXPECT_NEAR(f(r, c), e, 1e-5);
      }
    EXPECT_LT(worst, 0.02);
  }
}

TEST(Geodesic, WallWithGapGoesThroughTheGap) {
  OccupancyGrid g(40, 40, kFree);
  for (int r = 0; r < 40; ++r)
    if (r != 30) g(r, 20) = kOccupied;
  const Point goal(10.5, 10.5);
  Grid<float> f = geodesic_field(g.view(), goal);
  const Point start(30.5, 10.5);
  // Around the gap corner: the shortest path bends at the gap cell (20.5, 30.5), approximately.
  const double via_gap = (start - Point(20.5, 30.5)).norm() + (Point(20.5, 30.5) - goal).norm();
  EXPECT_NEAR(f(10, 30), via_gap, 0.03 * via_gap);
  EXPECT_TRUE(std::isinf(f(5, 20)));  // wall cell
  auto path = shortest_path(f.view(), start, goal);
  ASSERT_GE(path.size(), 3u);
  int crossings = 0;  // where the path crosses the wall line x = 20.5, it is in the gap
  for (std::size_t i = 1; i < path.size(); ++i) {
    const Point a = path[i - 1], b = path[i];
    if ((a.x() - 20.5) * (b.x() - 20.5) > 0.0 || a.x() == b.x()) continue;
    const double y = a.y() + (b.y() - a.y()) * (20.5 - a.x()) / (b.x() - a.x());
    EXPECT_GE(y, 30.0);
    EXPECT_LE(y, 31.0);
    ++crossings;
  }
  EXPECT_EQ(crossings, 1);
  EXPECT_NEAR(path_length(path), f(10, 30), 0.03 * via_gap);
  EXPECT_EQ(path.front(), start);
  EXPECT_EQ(path.back(), goal);
}

TEST(Geodesic, PocketsAndBlockedGoal) {
  OccupancyGrid g(10, 10, kFree);
  for (int i = 5; i < 10; ++i) g(5, i) = g(i, 5) = kOccupied;  // closes the lower-right pocket
  Grid<float> f = geodesic_field(g.view(), Point(1.5, 1.5));
  EXPECT_TRUE(std::isinf(f(7, 7)));
  EXPECT_TRUE(std::isfinite(f(2, 8)));
  EXPECT_THROW(shortest_path(f.view(), Point(7.5, 7.5)), InvalidArgument);
  Grid<float> blocked = geodesic_field(g.view(), Point(5.5, 5.5));
  for (float v : blocked.storage()) EXPECT_TRUE(std::isinf(v));
}

TEST(Geodesic, UnknownAndTinyMaps) {
  OccupancyGrid one(1, 1, kFree);
  Grid<float> f1 = geodesic_field(one.view(), Point(0.5, 0.5));
  EXPECT_FLOAT_EQ(f1(0, 0), 0.0f);
  auto p = shortest_path(f1.view(), Point(0.5, 0.5));
  ASSERT_EQ(p.size(), 1u);
  OccupancyGrid unknown(6, 7, kUnknown);
  Grid<float> pessimistic = geodesic_field(unknown.view(), Point(2.5, 2.5));
  for (float v : pessimistic.storage()) EXPECT_TRUE(std::isinf(v));
  GeodesicOptions optimistic;
  optimistic.unknown_is_free = true;
  Grid<float> f = geodesic_field(unknown.view(), Point(2.5, 2.5), optimistic);
  EXPECT_NEAR(f(2, 6), 4.0f, 1e-4);
}

TEST(Geodesic, ClearanceBlocksNarrowPassages) {
  OccupancyGrid g(20, 30, kFree);
  for (int r = 0; r < 20; ++r)
    if (r != 10) g(r, 15) = kOccupied;  // one-cell gap: clearance 1 passes, 1.5 does not
  GeodesicOptions opts;
  opts.clearance = 1.0;
  EXPECT_TRUE(std::isfinite(geodesic_field(g.view(), Point(5.5, 10.5), opts)(10, 25)));
  opts.clearance = 1.5;
  Grid<float> f = geodesic_field(g.view(), Point(5.5, 10.5), opts);
  EXPECT_TRUE(std::isinf(f(10, 25)));
  EXPECT_TRUE(std::isinf(f(0, 5)));  // next to the border
}

TEST(Geodesic, PathHasLineOfSightAndEndsAtGoalCell) {
  OccupancyGrid g(30, 30, kFree);
  for (int c = 5; c < 25; ++c) g(15, c) = kOccupied;
  Grid<float> f = geodesic_field(g.view(), Point(15.5, 5.5));
  auto path = shortest_path(f.view(), Point(15.2, 25.8));
  ASSERT_GE(path.size(), 3u);
  EXPECT_EQ(path.back(), Point(15.5, 5.5));
  // Dense sampling of every segment stays on finite cells.
  for (std::size_t i = 1; i < path.size(); ++i)
    for (int s = 0; s <= 200; ++s) {
      const Point q = path[i - 1] + (path[i] - path[i - 1]) * (s / 200.0);
      EXPECT_TRUE(std::isfinite(f(static_cast<int>(q.y()), static_cast<int>(q.x()))));
    }
  EXPECT_GE(path_length(path) + 1e-9, (Point(15.2, 25.8) - Point(15.5, 5.5)).norm());
}

TEST(Geodesic, RejectsBadInput) {
  OccupancyGrid g(5, 5, kFree);
  EXPECT_THROW(geodesic_field(g.view(), Point(5.0, 1.0)), InvalidArgument);
  GeodesicOptions opts;
  opts.clearance = -1.0;
  EXPECT_THROW(geodesic_field(g.view(), Point(1.0, 1.0), opts), InvalidArgument);
  Grid<float> f = geodesic_field(g.view(), Point(1.5, 1.5));
  EXPECT_THROW(shortest_path(f.view(), Point(-1.0, 1.0)), InvalidArgument);
  EXPECT_THROW(shortest_path(f.view(), Point(4.5, 4.5), Point(3.5, 3.5)), InvalidArgument);
}

TEST(Geodesic, RandomGridsGiveMonotonePathsOnFiniteCells) {
  SplitMix64 rng(11);
  const std::int8_t values[] = {kFree, kFree, kFree, kOccupied, kUnknown, 40};
  for (int trial = 0; trial < 150; ++trial) {
    const int rows = 1 + static_cast<int>(rng.below(20)), cols = 1 + static_cast<int>(rng.below(20));
    OccupancyGrid g(rows, cols);
    for (auto& v : g.storage()) v = values[rng.below(6)];
    const Point goal(rng.uniform() * cols, rng.uniform() * rows);
    GeodesicOptions opts;
    opts.unknown_is_free = rng.below(2) == 1;
    opts.clearance = rng.below(3) * 0.75;
    Grid<float> f = geodesic_field(g.view(), goal, opts);
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) {
        if (!std::isfinite(f(r, c))) continue;
        const Point start(c + rng.uniform(), r + rng.uniform());
        auto path = shortest_path(f.view(), start, goal);
        ASSERT_FALSE(path.empty());
        EXPECT_EQ(path.front(), start);
        EXPECT_EQ(path.back(), goal);
        for (std::size_t i = 1; i < path.size(); ++i)
          for (int s = 0; s <= 50; ++s) {
            const Point q = path[i - 1] + (path[i] - path[i - 1]) * (s / 50.0);
            const int qr = std::min(rows - 1, static_cast<int>(q.y())), qc = std::min(cols - 1, static_cast<int>(q.x()));
            ASSERT_TRUE(std::isfinite(f(qr, qc))) << trial;
          }
      }
  }
}

TEST(Geodesic, CoarsenObstaclesIsABlockMaxPool) {
  OccupancyGrid g(5, 7, kFree);
  g(0, 0) = kOccupied;
  g(4, 6) = 70;  // occupied by threshold, in the partial corner block
  g(2, 3) = 64;  // intermediate: not occupied
  const OccupancyGrid coarse = coarsen_obstacles(g.view(), 2);
  ASSERT_EQ(coarse.rows(), 3);
  ASSERT_EQ(coarse.cols(), 4);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 4; ++c)
      EXPECT_EQ(coarse(r, c), (r == 0 && c == 0) || (r == 2 && c == 3) ? kOccupied : kUnknown) << r << "," << c;
  EXPECT_THROW(coarsen_obstacles(g.view(), 0), InvalidArgument);
  EXPECT_THROW(coarsen_obstacles(g.view(), kMaxCoarsenFactor + 1), InvalidArgument);
  const OccupancyGrid one = coarsen_obstacles(g.view(), kMaxCoarsenFactor);
  EXPECT_EQ(one.rows(), 1);
  EXPECT_EQ(one(0, 0), kOccupied);
}

TEST(Geodesic, BoundedMarchAgreesWithTheFullFieldWhereItComputes) {
  SplitMix64 rng(23);
  const std::int8_t values[] = {kFree, kFree, kUnknown, kUnknown, kOccupied};
  int truncated = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const int rows = 1 + static_cast<int>(rng.below(40)), cols = 1 + static_cast<int>(rng.below(40));
    OccupancyGrid g(rows, cols);
    for (auto& v : g.storage()) v = values[rng.below(5)];
    const Point goal(rng.uniform() * cols, rng.uniform() * rows);
    GeodesicOptions opts;
    opts.unknown_is_free = rng.below(2) == 1;
    opts.clearance = rng.below(3) * 0.5;
    std::vector<Point> targets;
    for (int i = 0, n = static_cast<int>(rng.below(4)); i < n; ++i)
      targets.emplace_back(rng.uniform() * cols, rng.uniform() * rows);
    const double margin = rng.below(3) * 2.0;
    const Grid<float> full = geodesic_field(g.view(), goal, opts);
    Grid<float> part(rows, cols);
    const GeodesicReach reach = geodesic_field_to(g.view(), goal, targets, margin, part.view(), opts);
    float largest_target = 0.0f;
    for (const Point& t : targets) {  // every target exactly as in the full field
      const int r = static_cast<int>(t.y()), c = static_cast<int>(t.x());
      ASSERT_EQ(part(r, c), full(r, c)) << trial;
      if (std::isfinite(full(r, c))) largest_target = std::max(largest_target, full(r, c));
    }
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) {
        if (std::isfinite(part(r, c))) {
          ASSERT_EQ(part(r, c), full(r, c)) << trial;  // computed cells are exact
          ASSERT_LE(part(r, c), reach.horizon) << trial;
        } else if (reach.complete) {
          ASSERT_FALSE(std::isfinite(full(r, c))) << trial;
        } else {  // left out only beyond the farthest target plus the margin
          ASSERT_GT(full(r, c), largest_target + margin - 1e-4) << trial;
        }
      }
    truncated += !reach.complete;
  }
  EXPECT_GT(truncated, 20);  // the early stop was exercised
}

TEST(Geodesic, BoundedMarchStopsEarlyAndRejectsBadInput) {
  OccupancyGrid g(50, 50, kFree);
  const Point goal(2.5, 2.5);
  Grid<float> part(50, 50);
  const GeodesicReach near = geodesic_field_to(g.view(), goal, {Point(5.5, 2.5)}, 1.0, part.view());
  EXPECT_FALSE(near.complete);
  EXPECT_NEAR(part(2, 5), 3.0f, 1e-4);
  EXPECT_FALSE(std::isfinite(part(49, 49)));
  EXPECT_LT(near.horizon, 4.0 + 1e-4);
  // an unreachable target (walled off) makes the march run to the end
  OccupancyGrid walled = g;
  for (int i = 0; i < 50; ++i) walled(i, 40) = kOccupied;
  const GeodesicReach all = geodesic_field_to(walled.view(), goal, {Point(45.5, 10.5)}, 0.0, part.view());
  EXPECT_TRUE(all.complete);
  EXPECT_FALSE(std::isfinite(part(10, 45)));
  EXPECT_TRUE(std::isfinite(part(49, 39)));
  EXPECT_THROW(geodesic_field_to(g.view(), goal, {Point(50.0, 1.0)}, 0.0, part.view()), InvalidArgument);
  EXPECT_THROW(geodesic_field_to(g.view(), goal, {}, -1.0, part.view()), InvalidArgument);
  EXPECT_THROW(geodesic_field_to(g.view(), goal, {}, std::nan(""), part.view()), InvalidArgument);
}
