// count_visible / count_visible_mask against a brute-force line_of_sight reference: random maps, lattice-exact
// points (corner crossings, axis-parallel segments), empty and full maps, border cells and bad arguments.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "macronav/raycast.hpp"

using namespace macronav;

namespace {

using Mask = Grid<std::uint8_t>;

// Reference: every nonzero mask cell whose centre is within range and in line_of_sight of the point.
int brute_force_count(const OccupancyGrid& g, const Mask& mask, const Point& p, double range) {
  int count = 0;
  for (int r = 0; r < g.rows(); ++r)
    for (int c = 0; c < g.cols(); ++c) {
      if (!mask(r, c)) continue;
      const Point centre(c + 0.5, r + 0.5);
      if ((centre - p).squaredNorm() > range * range) continue;
      count += line_of_sight(g.view(), p, centre);
    }
  return count;
}

std::vector<std::int32_t> mask_counts(const OccupancyGrid& g, const Mask& mask, const std::vector<Point>& points,
                                      double range) {
  std::vector<std::int32_t> out(points.size(), -7);
  count_visible_mask(g.view(), points.data(), points.size(), mask.view(), range, out.data());
  return out;
}

// count_visible with one target per nonzero mask cell (as (col, row) corners, the cell they stand for).
std::vector<std::int32_t> list_counts(const OccupancyGrid& g, const Mask& mask, const std::vector<Point>& points,
                                      double range) {
  std::vector<Point> targets;
  for (int r = 0; r < g.rows(); ++r)
    for (int c = 0; c < g.cols(); ++c)
      if (mask(r, c)) targets.emplace_back(c, r);
  std::vector<std::int32_t> out(points.size(), -7);
  count_visible(g.view(), points.data(), points.size(), targets.data(), targets.size(), range, out.data());
  return out;
}

void expect_matches_reference(const OccupancyGrid& g, const Mask& mask, const std::vector<Point>& points,
                              const std::vector<double>& ranges) {
  for (double range : ranges) {
    const auto by_mask = mask_counts(g, mask, points, range);
    const auto by_list = list_counts(g, mask, points, range);
    for (std::size_t i = 0; i < points.size(); ++i) {
      const int expected = brute_force_count(g, mask, points[i], range);
      EXPECT_EQ(by_mask[i], expected) << "mask: point (" << points[i].x() << ", " << points[i].y() << ") range "
                                      << range;
      EXPECT_EQ(by_list[i], expected) << "list: point (" << points[i].x() << ", " << points[i].y() << ") range "
                                      << range;
    }
  }
}

OccupancyGrid random_map(int rows, int cols, double wall, double unknown, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution is_wall(wall), is_unknown(unknown);
  OccupancyGrid g(rows, cols, kFree);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) g(r, c) = is_wall(rng) ? kOccupied : is_unknown(rng) ? kUnknown : kFree;
  return g;
}

Mask random_mask(int rows, int cols, double p, unsigned seed) {
  std::mt19937 rng(seed);
  std::bernoulli_distribution on(p);
  Mask m(rows, cols, 0);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) m(r, c) = on(rng) ? static_cast<std::uint8_t>(1 + r % 200) : 0;
  return m;
}

}  // namespace

TEST(CountVisibleMask, MatchesBruteForceOnRandomMaps) {
  const OccupancyGrid g = random_map(45, 57, 0.08, 0.05, 3);
  const Mask mask = random_mask(45, 57, 0.3, 4);
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-3.0, 60.0), uy(-3.0, 48.0);
  std::vector<Point> points(30);
  for (auto& p : points) p = Point(ux(rng), uy(rng));  // some outside the map: they see nothing
  expect_matches_reference(g, mask, points, {0.0, 1.0, 6.5, 20.0, 1e9});
}

TEST(CountVisibleMask, LatticePointsCornerCrossingsAndAxisSegments) {
  // Points at cell corners, edge midpoints and centres make segments to target centres pass exactly through grid
  // corners and along grid lines, the special cases of the supercover rule.
  const OccupancyGrid g = random_map(24, 26, 0.12, 0.04, 8);
  Mask all(24, 26, 1);
  std::vector<Point> points;
  for (double y = 0.0; y < 24.0; y += 2.5)
    for (double x = 0.0; x < 26.0; x += 3.5) {
      points.emplace_back(x, y);
      points.emplace_back(x + 0.5, y + 0.5);
    }
  expect_matches_reference(g, all, points, {3.0, 9.0, 100.0});
}

TEST(CountVisibleMask, DiagonalWallsBlockAtCorners) {
  // Two diagonally touching walls: the segment through their shared corner is blocked.
  OccupancyGrid g(6, 6, kFree);
  g(2, 3) = kOccupied;
  g(3, 2) = kOccupied;
  Mask m(6, 6, 0);
  m(4, 4) = 1;  // centre (4.5, 4.5); from (1.5, 1.5) the diagonal passes the corner (3, 3)
  const std::vector<Point> points{{1.5, 1.5}, {4.5, 0.5}};
  EXPECT_EQ(mask_counts(g, m, points, 10.0), (std::vector<std::int32_t>{0, 1}));
  expect_matches_reference(g, m, points, {10.0});
}

TEST(CountVisibleMask, EmptyFullAndBorderMaps) {
  std::vector<Point> points;
  for (double t = 0.0; t < 19.0; t += 0.75) {  // sweep along all four borders, incl. the last representable x
    points.emplace_back(t, 0.0);
    points.emplace_back(0.0, t);
    points.emplace_back(std::nextafter(19.0, 0.0), t);
    points.emplace_back(t, std::nextafter(19.0, 0.0));
  }
  const OccupancyGrid open(19, 19, kFree);
  Mask border(19, 19, 0);
  for (int i = 0; i < 19; ++i) border(0, i) = border(18, i) = border(i, 0) = border(i, 18) = 1;
  expect_matches_reference(open, border, points, {0.5, 5.0, 40.0});
  // An open map sees every in-range target cell.
  EXPECT_EQ(mask_counts(open, border, {{9.5, 9.5}}, 100.0), (std::vector<std::int32_t>{72}));
  // Nothing to see: an empty mask, or a map with no free cell (the targets are blocked cells).
  EXPECT_EQ(mask_counts(open, Mask(19, 19, 0), points, 100.0), std::vector<std::int32_t>(points.size(), 0));
  const OccupancyGrid full(19, 19, kOccupied), unknown(19, 19, kUnknown);
  EXPECT_EQ(mask_counts(full, border, points, 100.0), std::vector<std::int32_t>(points.size(), 0));
  EXPECT_EQ(mask_counts(unknown, Mask(19, 19, 1), points, 100.0), std::vector<std::int32_t>(points.size(), 0));
  // No points: nothing written, no error; 1 x 1 map.
  count_visible_mask(open.view(), nullptr, 0, border.view(), 5.0, nullptr);
  const OccupancyGrid one(1, 1, kFree);
  EXPECT_EQ(mask_counts(one, Mask(1, 1, 1), {{0.25, 0.75}, {1.0, 0.5}}, 1.0), (std::vector<std::int32_t>{1, 0}));
}

TEST(CountVisibleMask, LongRangesOnALargeSparseMap) {
  // Long segments (hundreds of cells) through a mostly open map, few targets.
  const OccupancyGrid g = random_map(300, 420, 0.002, 0.001, 12);
  const Mask mask = random_mask(300, 420, 0.002, 13);
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> ux(0.0, 420.0), uy(0.0, 300.0);
  std::vector<Point> points(6);
  for (auto& p : points) p = Point(ux(rng), uy(rng));
  expect_matches_reference(g, mask, points, {150.0, 1e9});
}

TEST(CountVisibleMask, RejectsBadArguments) {
  const OccupancyGrid g(8, 8, kFree);
  const Mask m(8, 8, 1), wrong(8, 9, 1);
  std::vector<Point> points{{1.5, 1.5}};
  std::int32_t out = 0;
  auto message = [&](auto&& call) {
    try {
      call();
    } catch (const InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message([&] { count_visible_mask(g.view(), points.data(), 1, wrong.view(), 5.0, &out); }).find("mask"),
            std::string::npos);
  EXPECT_NE(message([&] { count_visible_mask(g.view(), points.data(), 1, m.view(), -1.0, &out); }).find("max_range"),
            std::string::npos);
  EXPECT_NE(message([&] { count_visible_mask(g.view(), points.data(), 1, m.view(), NAN, &out); }).find("max_range"),
            std::string::npos);
  points[0] = Point(NAN, 1.0);
  EXPECT_NE(message([&] { count_visible_mask(g.view(), points.data(), 1, m.view(), 5.0, &out); }).find("points"),
            std::string::npos);
  EXPECT_NE(message([&] { count_visible_mask(OccupancyGrid().view(), nullptr, 0, m.view(), 5.0, &out); })
                .find("grid"),
            std::string::npos);
}
