// One line-of-sight rule: the scan, the log-odds insert, the 3-D insert (projected), line_of_sight and count_visible
// all cover the cells of supercover_cells() on the same segments.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "macronav/logodds.hpp"
#include "macronav/occupancy3d.hpp"
#include "macronav/raycast.hpp"

using namespace macronav;

namespace {

using CellSet = std::set<std::pair<int, int>>;  // (col, row)

constexpr int kRows = 36, kCols = 44;

CellSet in_map(const std::vector<Eigen::Vector2i>& cells) {
  CellSet out;
  for (const auto& c : cells)
    if (c.x() >= 0 && c.y() >= 0 && c.x() < kCols && c.y() < kRows) out.insert({c.x(), c.y()});
  return out;
}

// The supercover cells of a -> b up to the first one outside the map (the walk stops at the border).
CellSet covered(const Point& a, const Point& b) {
  CellSet out;
  supercover_line(a, b, [&](int c, int r) {
    if (c < 0 || r < 0 || c >= kCols || r >= kRows) return false;
    out.insert({c, r});
    return true;
  });
  return out;
}

CellSet logodds_cells(const Point& a, const Point& b, bool* end_hit) {
  Grid<float> lo(kRows, kCols, 0.0f);
  insert_scan(lo.view(), a, &b, 1, 1000.0);
  CellSet out;
  *end_hit = false;
  for (int r = 0; r < kRows; ++r)
    for (int c = 0; c < kCols; ++c)
      if (lo(r, c) != 0.0f) {
        out.insert({c, r});
        if (lo(r, c) > 0.0f) *end_hit = r == static_cast<int>(std::floor(b.y())) && c == static_cast<int>(std::floor(b.x()));
      }
  return out;
}

// The 3-D insert of the same segment at mid-height of one voxel layer (1 m voxels over a 1 m grid), projected.
CellSet octree_cells(const Point& a, const Point& b) {
  OccupancyMap3D map(1.0);
  const double xyz[3] = {b.x(), b.y(), 0.5};
  map.insert_point_cloud(xyz, 1, Eigen::Vector3d(a.x(), a.y(), 0.5), -1.0);
  OccupancyGrid g(kRows, kCols, kUnknown);
  map.project(0.5, 0.5, GridFrame{kRows, kCols, 1.0, 0.0, 0.0}, g.view());
  CellSet out;
  for (int r = 0; r < kRows; ++r)
    for (int c = 0; c < kCols; ++c)
      if (g(r, c) != kUnknown) out.insert({c, r});
  return out;
}

// Whether a -> b meets the closed cell (c, r) in a single point only (a corner crossing).
bool touches_corner_only(const Point& a, const Point& b, int c, int r) {
  double t0 = 0.0, t1 = 1.0;
  const double lo[2] = {double(c), double(r)}, pa[2] = {a.x(), a.y()}, d[2] = {b.x() - a.x(), b.y() - a.y()};
  for (int k = 0; k < 2; ++k) {
    if (d[k] == 0) continue;
    double ta = (lo[k] - pa[k]) / d[k], tb = (lo[k] + 1 - pa[k]) / d[k];
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta);
    t1 = std::min(t1, tb);
  }
  return t1 - t0 < 1e-9;
}

// Every covered cell blocks line_of_sight (and count_visible, for a target cell) when it is the one wall; a
// neighbouring cell off the segment does not.
void expect_blocking_agrees(const Point& a, const Point& b, const CellSet& cells, bool with_count) {
  OccupancyGrid g(kRows, kCols, kFree);
  std::set<std::pair<int, int>> probe = cells;
  for (const auto& [c, r] : cells)
    for (int dc = -1; dc <= 1; ++dc)
      for (int dr = -1; dr <= 1; ++dr)
        if (c + dc >= 0 && r + dr >= 0 && c + dc < kCols && r + dr < kRows) probe.insert({c + dc, r + dr});
  for (const auto& [c, r] : probe) {
    g(r, c) = kOccupied;
    const bool on = cells.count({c, r}) == 1;
    ASSERT_EQ(line_of_sight(g.view(), a, b), !on) << "cell " << c << "," << r;
    if (with_count) {
      std::int32_t seen = -1;
      count_visible(g.view(), &a, 1, &b, 1, 1e6, &seen);
      ASSERT_EQ(seen, on ? 0 : 1) << "cell " << c << "," << r;
    }
    g(r, c) = kFree;
  }
}

}  // namespace

// Segments from a cell centre to the centre of another cell (count_visible's segments) and to arbitrary points.
TEST(LineOfSightRule, InsertsLineOfSightAndCountVisibleCoverTheSameCells) {
  std::mt19937 rng(13);
  std::uniform_int_distribution<int> col(0, kCols - 1), row(0, kRows - 1);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 60; ++trial) {
    const Point a(col(rng) + 0.5, row(rng) + 0.5);
    const bool centre = trial % 2 == 0;
    const Point b = centre ? Point(col(rng) + 0.5, row(rng) + 0.5) : Point(kCols * u(rng), kRows * u(rng));
    const CellSet cells = in_map(supercover_cells(a, b));
    ASSERT_EQ(cells, covered(a, b));
    bool end_hit = false;
    EXPECT_EQ(logodds_cells(a, b, &end_hit), cells) << "trial " << trial;
    EXPECT_TRUE(end_hit || a == b);
    // OctoMap's traversal steps one axis at a time and has no corner rule: where the segment passes exactly
    // through a grid corner it takes one of the two side cells. Elsewhere it covers the same cells.
    const CellSet octree = octree_cells(a, b);
    for (const auto& cell : octree) EXPECT_EQ(cells.count(cell), 1u) << "trial " << trial;
    for (const auto& [c, r] : cells)
      if (octree.count({c, r}) == 0) EXPECT_TRUE(touches_corner_only(a, b, c, r)) << "trial " << trial;
    expect_blocking_agrees(a, b, cells, centre);
  }
}

// The beams of a scan: simulate_scan observes the union of the beams' cells, insert_scan of the same beams (as
// cast_rays ranges) updates exactly those cells, and each beam's cells are the ones that block its line of sight.
TEST(LineOfSightRule, ScanBeamsCoverTheSameCells) {
  const int n_beams = 13;  // no multiple of 45 degrees but 0, so cos / sin below are the scan's directions
  const double range = 15.0;
  OccupancyGrid truth(kRows, kCols, kFree);
  for (const Point origin : {Point(20.5, 17.5), Point(3.5, 30.5)}) {
    OccupancyGrid belief(kRows, kCols, kUnknown);
    simulate_scan(truth.view(), belief.view(), origin, range, n_beams);
    std::vector<double> ranges(n_beams);
    std::vector<char> hit_flags(n_beams);
    RayCastOptions opt;
    opt.n_beams = n_beams;
    cast_rays(truth.view(), origin, range, opt, ranges.data(), reinterpret_cast<bool*>(hit_flags.data()));
    CellSet all, seen;
    std::vector<Point> ends;
    for (int i = 0; i < n_beams; ++i) {
      const double angle = 2.0 * M_PI * i / n_beams;
      const Point end = origin + range * Point(std::cos(angle), std::sin(angle));
      const CellSet cells = covered(origin, end);
      all.insert(cells.begin(), cells.end());
      ends.push_back(origin + ranges[i] * Point(std::cos(angle), std::sin(angle)));
      if (end.x() >= 0 && end.y() >= 0 && end.x() < kCols && end.y() < kRows) expect_blocking_agrees(origin, end, cells, false);
    }
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c < kCols; ++c)
        if (belief(r, c) != kUnknown) seen.insert({c, r});
    EXPECT_EQ(seen, all);
    Grid<float> lo(kRows, kCols, 0.0f);
    std::vector<std::uint8_t> no_hits(n_beams, 0);
    insert_scan(lo.view(), origin, ends.data(), ends.size(), range, {}, no_hits.data());
    CellSet updated;
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c < kCols; ++c)
        if (lo(r, c) != 0.0f) updated.insert({c, r});
    EXPECT_EQ(updated, all);
  }
}

// A wall cell reported by cast_rays (range to where the beam enters it, either side of the edge after rounding)
// gets the hit of insert_scan.
TEST(LineOfSightRule, CastRaysHitsAreInsertedIntoTheWallCell) {
  OccupancyGrid truth(kRows, kCols, kFree);
  for (int r = 0; r < kRows; ++r) truth(r, 5) = truth(r, 38) = kOccupied;
  for (int c = 0; c < kCols; ++c) truth(3, c) = truth(32, c) = kOccupied;
  const Point origin(20.5, 17.5);
  RayCastOptions opt;
  opt.n_beams = 360;
  std::vector<double> ranges(opt.n_beams);
  std::vector<char> hit_flags(opt.n_beams);
  cast_rays(truth.view(), origin, 100.0, opt, ranges.data(), reinterpret_cast<bool*>(hit_flags.data()));
  std::vector<Point> ends;
  for (int i = 0; i < opt.n_beams; ++i) {
    const double angle = 2.0 * M_PI * i / opt.n_beams;
    ASSERT_TRUE(hit_flags[i]);
    ends.push_back(origin + ranges[i] * Point(std::cos(angle), std::sin(angle)));
  }
  Grid<float> lo(kRows, kCols, 0.0f);
  insert_scan(lo.view(), origin, ends.data(), ends.size(), 100.0);
  for (int r = 0; r < kRows; ++r)
    for (int c = 0; c < kCols; ++c)
      if (lo(r, c) > 0.0f) EXPECT_TRUE(is_occupied(truth(r, c))) << c << "," << r;
  EXPECT_FLOAT_EQ(lo(17, 5), static_cast<float>(LogOddsParams{}.l_hit));   // the -x beam, exactly on an edge
  EXPECT_FLOAT_EQ(lo(3, 20), static_cast<float>(LogOddsParams{}.l_hit));   // the -y beam
  EXPECT_FLOAT_EQ(lo(17, 38), static_cast<float>(LogOddsParams{}.l_hit));  // the +x beam
}
