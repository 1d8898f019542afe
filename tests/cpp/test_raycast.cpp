#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iterator>
#include <random>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "macronav/raycast.hpp"

using namespace macronav;

namespace {

using CellSet = std::set<std::pair<int, int>>;

CellSet cell_set(const Point& a, const Point& b) {
  CellSet s;
  for (const auto& c : supercover_cells(a, b)) s.insert({c.x(), c.y()});
  return s;
}

// Independent reference: does the segment a-b meet the square [c, c+1] x [r, r+1]? (Liang-Barsky clipping;
// `open` shrinks the square slightly so that only crossings through its interior count.)
bool segment_meets_square(const Point& a, const Point& b, int c, int r, bool open) {
  const double eps = open ? 1e-9 : -1e-9;
  double t0 = 0.0, t1 = 1.0;
  const double d[2] = {b.x() - a.x(), b.y() - a.y()};
  const double lo[2] = {c + eps, r + eps}, hi[2] = {c + 1 - eps, r + 1 - eps}, p[2] = {a.x(), a.y()};
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0.0) {
      if (p[k] < lo[k] || p[k] > hi[k]) return false;
      continue;
    }
    double ta = (lo[k] - p[k]) / d[k], tb = (hi[k] - p[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
    if (t0 > t1) return false;
  }
  return true;
}

Point snap(const Point& p) { return {std::ldexp(std::floor(std::ldexp(p.x(), 16)), -16), std::ldexp(std::floor(std::ldexp(p.y(), 16)), -16)}; }

}  // namespace

TEST(Supercover, AxisAlignedAndCorner) {
  EXPECT_EQ(cell_set({0.5, 0.5}, {3.5, 0.5}), (CellSet{{0, 0}, {1, 0}, {2, 0}, {3, 0}}));
  // Exactly through the corner (1, 1): all four cells around it.
  EXPECT_EQ(cell_set({0.5, 0.5}, {1.5, 1.5}), (CellSet{{0, 0}, {1, 0}, {0, 1}, {1, 1}}));
  EXPECT_EQ(cell_set({1.5, 0.5}, {0.5, 1.5}), (CellSet{{1, 0}, {0, 0}, {1, 1}, {0, 1}}));
  // On a grid line: the +y side (floor convention).
  EXPECT_EQ(cell_set({0.5, 2.0}, {2.5, 2.0}), (CellSet{{0, 2}, {1, 2}, {2, 2}}));
  EXPECT_EQ(cell_set({2.5, 2.5}, {2.5, 2.5}), (CellSet{{2, 2}}));
}

TEST(Supercover, MatchesClippingReferenceAndIsDirectionFree) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-3.0, 12.0);
  for (int trial = 0; trial < 3000; ++trial) {
    Point a(u(rng), u(rng)), b(u(rng), u(rng));
    if (trial % 3 == 0) b = a + Point(std::round(u(rng)), std::round(u(rng)));  // many exact corner passes
    if (trial % 5 == 0) a = Point(std::floor(a.x()) + 0.5, std::floor(a.y()) + 0.5);
    const Point sa = snap(a), sb = snap(b);
    const CellSet s = cell_set(a, b);
    EXPECT_EQ(s, cell_set(b, a)) << "trial " << trial;
    std::vector<Eigen::Vector2i> order = supercover_cells(a, b);
    EXPECT_EQ(order.size(), s.size());  // no cell twice
    for (std::size_t i = 1; i < order.size(); ++i)  // steps of one cell (8-neighbour at most)
      EXPECT_LE((order[i] - order[i - 1]).cwiseAbs().maxCoeff(), 1);
    const int c0 = static_cast<int>(std::floor(std::min(sa.x(), sb.x()))) - 1;
    const int c1 = static_cast<int>(std::floor(std::max(sa.x(), sb.x()))) + 1;
    const int r0 = static_cast<int>(std::floor(std::min(sa.y(), sb.y()))) - 1;
    const int r1 = static_cast<int>(std::floor(std::max(sa.y(), sb.y()))) + 1;
    for (int r = r0; r <= r1; ++r)
      for (int c = c0; c <= c1; ++c) {
        const bool in = s.count({c, r}) > 0;
        if (segment_meets_square(sa, sb, c, r, true)) EXPECT_TRUE(in) << "missed cell " << c << "," << r;
        if (in) EXPECT_TRUE(segment_meets_square(sa, sb, c, r, false)) << "extra cell " << c << "," << r;
      }
  }
}

TEST(Supercover, RejectsNonFinite) {
  EXPECT_THROW(SupercoverSegment(Point(std::nan(""), 0), Point(1, 1)), InvalidArgument);
  EXPECT_THROW(SupercoverSegment(Point(0, 0), Point(1e300, 1)), InvalidArgument);
}

TEST(LineOfSight, DiagonalWallsBlock) {
  OccupancyGrid g(2, 2, kFree);
  g(0, 1) = kOccupied;
  g(1, 0) = kOccupied;
  EXPECT_FALSE(line_of_sight(g.view(), {0.5, 0.5}, {1.5, 1.5}));
  EXPECT_FALSE(line_of_sight(g.view(), {1.5, 1.5}, {0.5, 0.5}));
  EXPECT_TRUE(line_of_sight(g.view(), {0.5, 0.5}, {0.9, 0.2}));
}

TEST(LineOfSight, BordersUnknownAndTinyMaps) {
  OccupancyGrid one(1, 1, kFree);
  EXPECT_TRUE(line_of_sight(one.view(), {0.1, 0.1}, {0.9, 0.9}));
  EXPECT_FALSE(line_of_sight(one.view(), {0.1, 0.1}, {1.0, 0.5}));  // b on the far border: outside
  OccupancyGrid unknown(5, 5, kUnknown), full(5, 5, kOccupied);
  EXPECT_FALSE(line_of_sight(unknown.view(), {0.5, 0.5}, {0.6, 0.5}));
  EXPECT_FALSE(line_of_sight(full.view(), {0.5, 0.5}, {4.5, 4.5}));
  OccupancyGrid open(5, 8, kFree);
  EXPECT_TRUE(line_of_sight(open.view(), {0.0, 0.0}, {7.999, 4.999}));
  open(4, 0) = kOccupied;  // corner cell (row 4, col 0), touched only by segments ending there
  EXPECT_TRUE(line_of_sight(open.view(), {0.5, 0.5}, {7.5, 4.5}));
  EXPECT_FALSE(line_of_sight(open.view(), {0.5, 4.5}, {7.5, 4.5}));
}

TEST(SimulateScan, OpenRoomAndWall) {
  OccupancyGrid truth(40, 40, kFree), belief(40, 40, kUnknown);
  for (int r = 0; r < 40; ++r) truth(r, 25) = kOccupied;
  const Point origin(10.5, 20.5);
  const int changed = simulate_scan(truth.view(), belief.view(), origin, 30.0, 720);
  int written = 0;
  for (int r = 0; r < 40; ++r)
    for (int c = 0; c < 40; ++c) {
      if (belief(r, c) != kUnknown) ++written;
      if (c > 25) EXPECT_EQ(belief(r, c), kUnknown) << "saw through the wall at " << c << "," << r;
      if (belief(r, c) == kFree) EXPECT_LE(std::hypot(c + 0.5 - origin.x(), r + 0.5 - origin.y()), 31.5);
    }
  EXPECT_EQ(changed, written);
  EXPECT_EQ(belief(20, 25), kOccupied);  // beam 0 marks the wall
  for (int c = 10; c < 25; ++c) EXPECT_EQ(belief(20, c), kFree);
  EXPECT_EQ(simulate_scan(truth.view(), belief.view(), origin, 30.0, 720), 0);  // idempotent
}

TEST(SimulateScan, ExactDiagonalBeamsDoNotSlipThroughCorners) {
  OccupancyGrid truth(9, 9, kFree), belief(9, 9, kUnknown);
  truth(3, 4) = kOccupied;  // (col 4, row 3) and (col 3, row 4): diagonal wall across the 45 degree beam
  truth(4, 3) = kOccupied;
  simulate_scan(truth.view(), belief.view(), {1.5, 1.5}, 20.0, 8);
  EXPECT_EQ(belief(3, 3), kFree);
  EXPECT_EQ(belief(3, 4), kOccupied);
  EXPECT_EQ(belief(4, 4), kUnknown);  // behind the diagonal wall
  EXPECT_EQ(belief(7, 7), kUnknown);
}

TEST(SimulateScan, RejectsBadArguments) {
  OccupancyGrid truth(4, 4, kFree), belief(4, 4, kUnknown), other(3, 4, kUnknown);
  EXPECT_THROW(simulate_scan(truth.view(), belief.view(), {4.0, 1.0}, 3.0), InvalidArgument);
  EXPECT_THROW(simulate_scan(truth.view(), belief.view(), {1.0, 1.0}, -1.0), InvalidArgument);
  EXPECT_THROW(simulate_scan(truth.view(), belief.view(), {1.0, 1.0}, 3.0, 0), InvalidArgument);
  EXPECT_THROW(simulate_scan(truth.view(), other.view(), {1.0, 1.0}, 3.0), InvalidArgument);
  EXPECT_THROW(simulate_scan(truth.view(), belief.view(), {std::nan(""), 1.0}, 3.0), InvalidArgument);
}

// Brute-force reference scan: beam i walks the supercover cells of (0.5, 0.5) -> (0.5, 0.5) + r d_i shifted by the
// origin cell, one beam after the other (no table, no shared prefixes), with the documented write/stop rules.
Point reference_direction(int i, int n) {
  if ((8LL * i) % n == 0) {
    const double s = std::sqrt(0.5);
    const Point table[8] = {{1, 0}, {s, s}, {0, 1}, {-s, s}, {-1, 0}, {-s, -s}, {0, -1}, {s, -s}};
    return table[(8LL * i / n) % 8];
  }
  const double angle = 2.0 * M_PI * static_cast<double>(i) / static_cast<double>(n);
  return {std::cos(angle), std::sin(angle)};
}

int reference_scan(const OccupancyGrid& truth, OccupancyGrid& belief, const Point& origin, double max_range,
                   int n_beams) {
  const int c0 = static_cast<int>(std::floor(origin.x())), r0 = static_cast<int>(std::floor(origin.y()));
  const double range = std::min(max_range, std::hypot(double(truth.cols()), double(truth.rows())) + 2.0);
  int changed = 0;
  const Point centre(0.5, 0.5);
  for (int i = 0; i < n_beams; ++i) {
    for (const auto& cell : supercover_cells(centre, centre + range * reference_direction(i, n_beams))) {
      const int c = c0 + cell.x(), r = r0 + cell.y();
      if (c < 0 || r < 0 || c >= truth.cols() || r >= truth.rows()) break;
      const std::int8_t v = truth(r, c);
      if (is_free(v)) {
        changed += belief(r, c) != kFree;
        belief(r, c) = kFree;
        continue;
      }
      if (is_occupied(v)) {
        changed += belief(r, c) != kOccupied;
        belief(r, c) = kOccupied;
      }
      break;
    }
  }
  return changed;
}

OccupancyGrid random_grid(int rows, int cols, std::mt19937& rng, const std::vector<std::int8_t>& values) {
  OccupancyGrid g(rows, cols, kUnknown);
  std::uniform_int_distribution<std::size_t> pick(0, values.size() - 1);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) g(r, c) = values[pick(rng)];
  return g;
}

int count_differences(const OccupancyGrid& a, const OccupancyGrid& b) {
  int n = 0;
  for (int r = 0; r < a.rows(); ++r)
    for (int c = 0; c < a.cols(); ++c) n += a(r, c) != b(r, c);
  return n;
}

void expect_same_grid(const OccupancyGrid& a, const OccupancyGrid& b, const std::string& what) {
  ASSERT_EQ(count_differences(a, b), 0) << what;
}

TEST(SimulateScan, MatchesBruteForceReferenceOnRandomGrids) {
  std::mt19937 rng(11);
  const std::vector<std::int8_t> truth_values = {kFree, kFree, kFree, kFree, 10, kOccupied, 70, kUnknown, 40};
  const std::vector<std::int8_t> belief_values = {kUnknown, kFree, kOccupied, 40};
  const int beam_counts[] = {1, 3, 8, 13, 720, 1441};
  const double ranges[] = {0.0, 0.3, 1.0, 2.5, 17.0, 100.0, 150.0};
  const std::pair<int, int> shapes[] = {{1, 1}, {1, 7}, {6, 1}, {2, 2}, {9, 14}, {33, 41}};
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int cases = 0;
  for (const auto& [rows, cols] : shapes)
    for (int n : beam_counts)
      for (double range : ranges)
        for (int trial = 0; trial < 2; ++trial) {
          // Mostly free truth so beams run far; every second trial is denser.
          OccupancyGrid truth = random_grid(rows, cols, rng, trial ? truth_values : std::vector<std::int8_t>{kFree, kFree, kFree, kFree, kFree, kFree, kFree, kOccupied});
          const OccupancyGrid before = random_grid(rows, cols, rng, belief_values);
          // Origins anywhere, including the border cells and the last sub-cell positions.
          Point origin(unit(rng) * cols, unit(rng) * rows);
          if (trial == 0) origin = Point(cols - 1e-9 * cols, unit(rng) * rows);
          if (n == 3) origin = Point(0.0, rows - 0.25);
          origin = Point(std::min(origin.x(), std::nextafter(double(cols), 0.0)),
                         std::min(origin.y(), std::nextafter(double(rows), 0.0)));
          OccupancyGrid ours = before, ref = before;
          const int changed = simulate_scan(truth.view(), ours.view(), origin, range, n);
          const int ref_changed = reference_scan(truth, ref, origin, range, n);
          const std::string what = "shape " + std::to_string(rows) + "x" + std::to_string(cols) + " n_beams " +
                                   std::to_string(n) + " range " + std::to_string(range);
          expect_same_grid(ours, ref, what);
          EXPECT_EQ(changed, ref_changed) << what;
          EXPECT_EQ(changed, count_differences(ours, before)) << what;
          // belief aliasing truth: the same cells, and only occupied/free values normalised.
          OccupancyGrid alias = truth, alias_ref = truth;
          const int alias_changed = simulate_scan(alias.view(), alias.view(), origin, range, n);
          EXPECT_EQ(alias_changed, reference_scan(alias_ref, alias_ref, origin, range, n)) << what;
          expect_same_grid(alias, alias_ref, what + " aliased");
          EXPECT_EQ(alias_changed, count_differences(alias, truth)) << what;
          ++cases;
        }
  EXPECT_EQ(cases, 6 * 6 * 7 * 2);
}

TEST(SimulateScan, SubCellOriginDoesNotMatter) {
  std::mt19937 rng(12);
  const OccupancyGrid truth = random_grid(30, 30, rng, {kFree, kFree, kFree, kFree, kFree, kOccupied, kUnknown});
  OccupancyGrid a(30, 30, kUnknown), b(30, 30, kUnknown);
  const int na = simulate_scan(truth.view(), a.view(), {12.5, 17.5}, 40.0, 720);
  const int nb = simulate_scan(truth.view(), b.view(), {12.01, 17.99}, 40.0, 720);
  EXPECT_EQ(na, nb);
  expect_same_grid(a, b, "same origin cell");
}

TEST(SimulateScan, RepeatedCallsWithAlternatingParametersAgree) {
  std::mt19937 rng(13);
  // Two map widths (tables hold row-major offsets for one width) and more distinct (n_beams, range) pairs than the
  // cache holds: hits, misses and evictions.
  const OccupancyGrid wide = random_grid(60, 50, rng, {kFree, kFree, kFree, kFree, kFree, kFree, kOccupied, 10});
  const OccupancyGrid tall = random_grid(50, 60, rng, {kFree, kFree, kFree, kFree, kFree, kFree, kOccupied, 10});
  const std::pair<int, double> params[] = {{720, 100.0}, {3, 1.0},  {720, 100.0}, {1441, 150.0}, {8, 5.0},
                                           {9, 5.0},     {10, 5.0}, {11, 5.0},    {12, 5.0},     {13, 5.0},
                                           {14, 5.0},    {15, 5.0}, {720, 100.0}, {3, 1.0},      {720, 99.0},
                                           {720, 100.0}};
  std::vector<OccupancyGrid> first;
  for (int round = 0; round < 2; ++round)
    for (std::size_t k = 0; k < std::size(params); ++k) {
      const auto [n, range] = params[k];
      const OccupancyGrid& truth = k % 3 == 1 ? tall : wide;
      const Point origin(std::fmod(1.0 + k * 3.7, truth.cols()), std::fmod(2.0 + k * 4.1, truth.rows()));
      OccupancyGrid ours(truth.rows(), truth.cols(), kUnknown), ref(truth.rows(), truth.cols(), kUnknown);
      const int changed = simulate_scan(truth.view(), ours.view(), origin, range, n);
      EXPECT_EQ(changed, reference_scan(truth, ref, origin, range, n));
      expect_same_grid(ours, ref, "call " + std::to_string(k));
      if (round == 0) first.push_back(ours);
      else expect_same_grid(ours, first[k], "repeat " + std::to_string(k));
    }
}

TEST(SimulateScan, HugeRangesAndBeamCountsTraverseDirectly) {
  std::mt19937 rng(14);
  // Map diagonal above the table range limit (4096 cells): direct traversal.
  const OccupancyGrid wide = random_grid(2, 4200, rng, {kFree, kFree, kFree, kFree, kFree, kFree, kFree, kFree, kOccupied});
  for (const Point origin : {Point(0.5, 0.5), Point(2100.3, 1.7), Point(4199.9, 0.2)}) {
    OccupancyGrid ours(2, 4200, kUnknown), ref(2, 4200, kUnknown);
    const int changed = simulate_scan(wide.view(), ours.view(), origin, 1e9, 64);
    EXPECT_EQ(changed, reference_scan(wide, ref, origin, 1e9, 64));
    expect_same_grid(ours, ref, "wide map");
  }
  // A table above 2^24 cells would be built: direct traversal too.
  const OccupancyGrid small = random_grid(20, 20, rng, {kFree, kFree, kFree, kOccupied});
  OccupancyGrid ours(20, 20, kUnknown), ref(20, 20, kUnknown);
  const int changed = simulate_scan(small.view(), ours.view(), {10.2, 3.9}, 50.0, 200000);
  EXPECT_EQ(changed, reference_scan(small, ref, {10.2, 3.9}, 50.0, 200000));
  expect_same_grid(ours, ref, "many beams");
}

TEST(CastRays, RangesToWallAndBorder) {
  OccupancyGrid truth(20, 30, kFree);
  for (int r = 0; r < 20; ++r) truth(r, 20) = kOccupied;
  std::vector<double> ranges(4);
  bool hits[4];
  RayCastOptions opt;
  opt.n_beams = 4;
  cast_rays(truth.view(), {10.5, 10.5}, 50.0, opt, ranges.data(), hits);
  EXPECT_TRUE(hits[0]);
  EXPECT_NEAR(ranges[0], 9.5, 1e-4);   // enters column 20 at x = 20
  EXPECT_FALSE(hits[1]);
  EXPECT_NEAR(ranges[1], 9.5, 1e-4);   // leaves the map at y = 20
  EXPECT_NEAR(ranges[2], 10.5, 1e-4);  // leaves at x = 0
  EXPECT_NEAR(ranges[3], 10.5, 1e-4);
  cast_rays(truth.view(), {10.5, 10.5}, 5.0, opt, ranges.data(), hits);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(ranges[i], 5.0);
  opt.dropout = 1.0;
  cast_rays(truth.view(), {10.5, 10.5}, 50.0, opt, ranges.data(), hits);
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(std::isnan(ranges[i]) && !hits[i]);
}

TEST(CountVisible, MatchesPairwiseLineOfSight) {
  std::mt19937 rng(11);
  OccupancyGrid g(60, 70, kFree);
  std::bernoulli_distribution wall(0.08), unknown(0.05);
  for (int r = 0; r < 60; ++r)
    for (int c = 0; c < 70; ++c) g(r, c) = wall(rng) ? kOccupied : unknown(rng) ? kUnknown : kFree;
  std::uniform_real_distribution<double> ux(-2.0, 72.0), uy(-2.0, 62.0);
  std::vector<Point> points(25), targets(600);
  for (auto& p : points) p = Point(ux(rng), uy(rng));
  for (auto& t : targets) t = Point(std::floor(ux(rng)), std::floor(uy(rng)));
  for (double range : {0.0, 7.5, 25.0, 1e9}) {
    std::vector<std::int32_t> counts(points.size());
    count_visible(g.view(), points.data(), points.size(), targets.data(), targets.size(), range, counts.data());
    for (std::size_t i = 0; i < points.size(); ++i) {
      int expected = 0;
      for (const auto& t : targets) {
        const Point centre(t.x() + 0.5, t.y() + 0.5);
        if (!g.view().contains(centre) || (centre - points[i]).squaredNorm() > range * range) continue;
        expected += line_of_sight(g.view(), points[i], centre);
      }
      EXPECT_EQ(counts[i], expected) << "point " << i << " range " << range;
    }
  }
}

