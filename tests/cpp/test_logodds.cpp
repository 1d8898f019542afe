#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <set>

#include "macronav/logodds.hpp"

using namespace macronav;

namespace {

// Reference: cells whose interior a segment passes, by dense sampling (corner touches have measure zero).
std::set<std::pair<int, int>> sampled_cells(const Point& a, const Point& b, int rows, int cols) {
  std::set<std::pair<int, int>> cells;
  const int n = 20000;
  for (int i = 0; i <= n; ++i) {
    Point p = a + (b - a) * (static_cast<double>(i) / n);
    int r = static_cast<int>(std::floor(p.y())), c = static_cast<int>(std::floor(p.x()));
    if (r >= 0 && c >= 0 && r < rows && c < cols) cells.insert({r, c});
  }
  return cells;
}

}  // namespace

TEST(LogOdds, SingleBeamMissesThenHits) {
  Grid<float> lo(5, 8, 0.0f);
  LogOddsParams p;
  Point end(5.5, 2.5);
  EXPECT_EQ(insert_scan(lo.view(), Point(0.5, 2.5), &end, 1, 100.0, p), 6u);
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 8; ++c) {
      float expect = 0.0f;
      if (r == 2 && c < 5) expect = static_cast<float>(p.l_miss);
      if (r == 2 && c == 5) expect = static_cast<float>(p.l_hit);
      EXPECT_FLOAT_EQ(lo(r, c), expect) << r << "," << c;
    }
}

TEST(LogOdds, TraversalMatchesDenseSampling) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 300; ++trial) {
    Grid<float> lo(30, 40, 0.0f);
    Point o(0.3 + 39.4 * u(rng), 0.3 + 29.4 * u(rng));
    Point e(-5 + 50 * u(rng), -5 + 40 * u(rng));
    LogOddsParams p;
    insert_scan(lo.view(), o, &e, 1, 1000.0, p);
    auto ref = sampled_cells(o, e, 30, 40);
    int er = static_cast<int>(std::floor(e.y())), ec = static_cast<int>(std::floor(e.x()));
    const bool end_inside = er >= 0 && ec >= 0 && er < 30 && ec < 40;
    for (int r = 0; r < 30; ++r)
      for (int c = 0; c < 40; ++c) {
        const bool touched = lo(r, c) != 0.0f;
        ASSERT_EQ(touched, ref.count({r, c}) == 1) << "trial " << trial << " cell " << r << "," << c;
        if (touched) {
          const bool is_end = end_inside && r == er && c == ec;
          EXPECT_FLOAT_EQ(lo(r, c), static_cast<float>(is_end ? p.l_hit : p.l_miss));
        }
      }
  }
}

TEST(LogOdds, ClampingAndOncePerScan) {
  Grid<float> lo(3, 3, 0.0f);
  LogOddsParams p;
  p.l_hit = 1.0;
  p.l_miss = -0.5;
  p.l_min = -2.0;
  p.l_max = 3.0;
  std::vector<Point> same(10, Point(2.5, 1.5));  // ten beams to one cell: one update per scan
  insert_scan(lo.view(), Point(0.5, 1.5), same.data(), same.size(), 10.0, p);
  EXPECT_FLOAT_EQ(lo(1, 2), 1.0f);
  EXPECT_FLOAT_EQ(lo(1, 0), -0.5f);
  for (int i = 0; i < 10; ++i) insert_scan(lo.view(), Point(0.5, 1.5), same.data(), 1, 10.0, p);
  EXPECT_FLOAT_EQ(lo(1, 2), 3.0f);
  EXPECT_FLOAT_EQ(lo(1, 0), -2.0f);
  EXPECT_FLOAT_EQ(lo(1, 1), -2.0f);
  // A hit beats a miss within a scan: one beam ends at (1,1), another passes through it.
  Grid<float> lo2(3, 3, 0.0f);
  std::vector<Point> two = {Point(1.5, 1.5), Point(2.5, 1.5)};
  insert_scan(lo2.view(), Point(0.5, 1.5), two.data(), 2, 10.0, p);
  EXPECT_FLOAT_EQ(lo2(1, 1), 1.0f);
}

TEST(LogOdds, MaxRangeDropoutsAndHitsMask) {
  Grid<float> lo(1, 20, 0.0f);
  LogOddsParams p;
  std::vector<Point> ends = {Point(15.5, 0.5), Point(NAN, 0.5)};
  insert_scan(lo.view(), Point(0.5, 0.5), ends.data(), ends.size(), 5.0, p);
  for (int c = 0; c < 20; ++c) EXPECT_FLOAT_EQ(lo(0, c), c <= 5 ? static_cast<float>(p.l_miss) : 0.0f) << c;
  Grid<float> lo2(1, 20, 0.0f);
  std::uint8_t no_hit = 0;
  Point e(3.5, 0.5);
  insert_scan(lo2.view(), Point(0.5, 0.5), &e, 1, 50.0, p, &no_hit);
  EXPECT_FLOAT_EQ(lo2(0, 3), static_cast<float>(p.l_miss));
}

// A huge endpoint (issue 12) is cut at max_range, or moved back to just outside the map, never dropped.
TEST(LogOdds, HugeEndpointsAreClippedNotDropped) {
  for (double far : {1e9, 1e200, 1.7e308, -1.7e308}) {
    Grid<float> lo(1, 20, 0.0f);
    const Point end(far, 0.5);
    EXPECT_EQ(insert_scan(lo.view(), Point(10.5, 0.5), &end, 1, 1e308), far > 0 ? 10u : 11u) << far;
    for (int c = 0; c < 20; ++c) {
      const bool on = far > 0 ? c >= 10 : c <= 10;
      EXPECT_FLOAT_EQ(lo(0, c), on ? static_cast<float>(LogOddsParams{}.l_miss) : 0.0f) << far << " " << c;
    }
    Grid<float> cut(1, 20, 0.0f);
    EXPECT_EQ(insert_scan(cut.view(), Point(10.5, 0.5), &end, 1, 3.0), 4u) << far;  // 10.5 -> 13.5 or 7.5
  }
  Grid<float> lo(30, 30, 0.0f);
  const Point diagonal(1e300, 1e300);
  insert_scan(lo.view(), Point(0.5, 0.5), &diagonal, 1, 1e300);
  for (int k = 0; k < 30; ++k) EXPECT_LT(lo(k, k), 0.0f) << k;
  for (int k = 0; k + 1 < 30; ++k) {  // through every corner: the two side cells (corner rule), nothing else
    EXPECT_LT(lo(k, k + 1), 0.0f) << k;
    EXPECT_LT(lo(k + 1, k), 0.0f) << k;
    if (k + 2 < 30) EXPECT_EQ(lo(k, k + 2), 0.0f) << k;
  }
}

TEST(LogOdds, BadArguments) {
  Grid<float> lo(4, 4, 0.0f);
  Point e(1.0, 1.0);
  LogOddsParams p;
  EXPECT_THROW(insert_scan(lo.view(), Point(5.0, 1.0), &e, 1, 3.0, p), InvalidArgument);
  EXPECT_THROW(insert_scan(lo.view(), Point(1.0, 1.0), &e, 1, 0.0, p), InvalidArgument);
  p.l_hit = -1;
  EXPECT_THROW(insert_scan(lo.view(), Point(1.0, 1.0), &e, 1, 3.0, p), InvalidArgument);
}

TEST(LogOdds, ToGrid) {
  Grid<float> lo(1, 5, 0.0f);
  lo(0, 1) = 3.4760987f;  // p = 0.97
  lo(0, 2) = -1.9924302f;  // p = 0.12
  lo(0, 3) = 1e-3f;        // p ~ 0.50025
  lo(0, 4) = -50.0f;
  OccupancyGrid g(1, 5, 7);
  logodds_to_grid(lo.view(), g.view());
  EXPECT_EQ(g(0, 0), kUnknown);
  EXPECT_EQ(g(0, 1), 97);
  EXPECT_EQ(g(0, 2), 12);
  EXPECT_EQ(g(0, 3), 50);
  EXPECT_EQ(g(0, 4), 0);
}
