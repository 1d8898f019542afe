#include <gtest/gtest.h>

#include <random>

#include "macronav/frontiers.hpp"

using namespace macronav;

namespace {
// Reference: direct 8-neighbour check per cell.
bool reference_frontier(const OccupancyGrid& g, int r, int c) {
  if (!is_free(g(r, c))) return false;
  for (int dr = -1; dr <= 1; ++dr)
    for (int dc = -1; dc <= 1; ++dc) {
      const int rr = r + dr, cc = c + dc;
      if ((dr || dc) && rr >= 0 && cc >= 0 && rr < g.rows() && cc < g.cols() && is_unknown(g(rr, cc))) return true;
    }
  return false;
}
}  // namespace

TEST(FrontierMask, MatchesNeighbourReferenceOnRandomGrids) {
  std::mt19937 rng(1);
  std::discrete_distribution<int> pick({5, 3, 1, 1});
  const std::int8_t values[4] = {kFree, kUnknown, kOccupied, 30};
  for (int trial = 0; trial < 50; ++trial) {
    const int rows = 1 + trial % 9, cols = 1 + (trial * 7) % 13;
    OccupancyGrid g(rows, cols);
    for (auto& v : g.storage()) v = values[pick(rng)];
    const auto mask = frontier_mask(g.view());
    for (int r = 0; r < rows; ++r)
      for (int c = 0; c < cols; ++c) EXPECT_EQ(mask[g.view().index(r, c)] != 0, reference_frontier(g, r, c));
  }
}

TEST(FrontierMask, BorderIsNotUnknownAndUniformMapsHaveNone) {
  OccupancyGrid free_map(5, 5, kFree), unknown_map(5, 5, kUnknown), one(1, 1, kFree);
  for (auto v : frontier_mask(free_map.view())) EXPECT_EQ(v, 0);
  for (auto v : frontier_mask(unknown_map.view())) EXPECT_EQ(v, 0);
  EXPECT_EQ(frontier_mask(one.view())[0], 0);
  EXPECT_THROW(frontier_mask(OccupancyGrid().view()), InvalidArgument);
}

TEST(Frontiers, ClustersSizesCentroidsAndFiltering) {
  OccupancyGrid g(8, 10, kUnknown);
  for (int r = 1; r <= 3; ++r)
    for (int c = 1; c <= 4; ++c) g(r, c) = kFree;  // ring of 10 frontier cells around (2, 2)-(3, 2)
  g(6, 8) = kFree;                                  // single cell
  g(6, 1) = kFree;
  g(7, 2) = kFree;  // diagonal pair: one 8-connected cluster
  const Frontiers f = frontiers(g.view());
  ASSERT_EQ(f.num_clusters(), 3u);
  EXPECT_EQ(f.sizes, (std::vector<std::int32_t>{10, 2, 1}));  // raster order of first cells: (1,1), (1,6), (8,6)
  EXPECT_NEAR(f.centroids[0], 3.0, 1e-12);
  EXPECT_NEAR(f.centroids[1], 2.5, 1e-12);
  EXPECT_NEAR(f.centroids[2], 2.0, 1e-12);  // mean of x centres 1.5 and 2.5
  EXPECT_NEAR(f.centroids[3], 7.0, 1e-12);
  EXPECT_EQ(f.num_cells(), 13u);
  for (std::size_t i = 1; i < f.num_cells(); ++i) {  // raster order
    const auto prev = std::make_pair(f.cells[2 * i - 1], f.cells[2 * i - 2]);
    const auto cur = std::make_pair(f.cells[2 * i + 1], f.cells[2 * i]);
    EXPECT_LT(prev, cur);
  }
  const Frontiers big = frontiers(g.view(), 2);
  EXPECT_EQ(big.sizes, (std::vector<std::int32_t>{10, 2}));
  EXPECT_EQ(big.num_cells(), 12u);
  for (auto l : big.labels) EXPECT_TRUE(l == 0 || l == 1);
  EXPECT_EQ(frontiers(g.view(), 100).num_clusters(), 0u);
  EXPECT_THROW(frontiers(g.view(), 0), InvalidArgument);
}
