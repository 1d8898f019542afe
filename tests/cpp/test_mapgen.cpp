#include <gtest/gtest.h>

#include <deque>

#include "macronav/mapgen.hpp"

using namespace macronav;

namespace {

// Independent 4-connected flood fill: number of free regions.
int count_free_regions(OccupancyGrid g) {
  std::vector<char> seen(g.storage().size(), 0);
  int regions = 0;
  for (int r0 = 0; r0 < g.rows(); ++r0)
    for (int c0 = 0; c0 < g.cols(); ++c0) {
      if (seen[r0 * g.cols() + c0] || !is_free(g(r0, c0))) continue;
      ++regions;
      std::deque<std::pair<int, int>> q{{r0, c0}};
      seen[r0 * g.cols() + c0] = 1;
      while (!q.empty()) {
        auto [r, c] = q.front();
        q.pop_front();
        const int nb[4][2] = {{r + 1, c}, {r - 1, c}, {r, c + 1}, {r, c - 1}};
        for (auto& n : nb) {
          if (n[0] < 0 || n[1] < 0 || n[0] >= g.rows() || n[1] >= g.cols()) continue;
          if (!seen[n[0] * g.cols() + n[1]] && is_free(g(n[0], n[1]))) {
            seen[n[0] * g.cols() + n[1]] = 1;
            q.push_back({n[0], n[1]});
          }
        }
      }
    }
  return regions;
}

std::uint64_t fnv1a(OccupancyGrid g) {
  std::uint64_t h = 1469598103934665603ULL;
  for (std::int8_t v : g.storage()) h = (h ^ static_cast<std::uint8_t>(v)) * 1099511628211ULL;
  return h;
}

}  // namespace

TEST(Mapgen, DeterministicAndSeedDependent) {
  for (const char* style : {"dungeon", "field"}) {
    auto a = generate_map(640, 480, 11, style), b = generate_map(640, 480, 11, style);
    auto c = generate_map(640, 480, 12, style);
    EXPECT_EQ(a.storage(), b.storage()) << style;
    EXPECT_NE(a.storage(), c.storage()) << style;
  }
}

TEST(Mapgen, GoldenChecksumsArePortable) {
  // Computed once; a different value on another platform means the generator is not portable.
  EXPECT_EQ(fnv1a(generate_map(640, 480, 0, "dungeon")), 1960073928383536003ULL);
  EXPECT_EQ(fnv1a(generate_map(320, 240, 7, "field")), 12496545260727324883ULL);
}

TEST(Mapgen, OneConnectedRegionBorderOccupiedOnlyFreeOrOccupied) {
  for (std::uint64_t seed = 0; seed < 25; ++seed)
    for (const char* style : {"dungeon", "field"}) {
      const int w = 200 + 37 * static_cast<int>(seed % 7), h = 160 + 23 * static_cast<int>(seed % 5);
      std::map<std::string, double> params;
      if (std::string(style) == "dungeon") params = {{"clutter", 2.0}, {"loopiness", 0.8}};
      auto g = generate_map(w, h, seed, style, params);
      ASSERT_EQ(g.rows(), h);
      ASSERT_EQ(g.cols(), w);
      EXPECT_EQ(count_free_regions(g), 1) << style << " seed " << seed;
      std::size_t free_cells = 0;
      for (std::int8_t v : g.storage()) {
        EXPECT_TRUE(v == kFree || v == kOccupied);
        free_cells += v == kFree;
      }
      EXPECT_GT(free_cells, g.storage().size() / 20) << style << " seed " << seed;
      for (int c = 0; c < w; ++c) EXPECT_TRUE(is_occupied(g(0, c)) && is_occupied(g(h - 1, c)));
      for (int r = 0; r < h; ++r) EXPECT_TRUE(is_occupied(g(r, 0)) && is_occupied(g(r, w - 1)));
    }
}

TEST(Mapgen, SmallFieldMapsAreNeverAllWalls) {
  // generate_map(40, 30, 1, "field") and 95 of 100 seeds at 20 x 20 used to come back all walls.
  for (const auto& [w, h] : {std::pair{40, 30}, std::pair{20, 20}, std::pair{18, 18}})
    for (std::uint64_t seed = 0; seed < 100; ++seed) {
      auto g = generate_map(w, h, seed, "field", {});
      EXPECT_EQ(count_free_regions(g), 1) << w << "x" << h << " seed " << seed;
    }
  // Dungeon rooms filled by clutter fall back to the layout without it.
  for (std::uint64_t seed = 0; seed < 20; ++seed) {
    auto g = generate_map(120, 120, seed, "dungeon", {{"clutter", 400.0}, {"clutter_size", 8}});
    EXPECT_EQ(count_free_regions(g), 1) << "dungeon seed " << seed;
  }
}

TEST(Mapgen, KeepLargestFreeRegion) {
  OccupancyGrid g(5, 7, kOccupied);
  g(1, 1) = g(1, 2) = kFree;                      // size 2
  g(3, 3) = g(3, 4) = g(3, 5) = g(2, 5) = kFree;  // size 4
  g(1, 4) = 10;                                    // free value, alone (diagonal to (2,5) only)
  EXPECT_EQ(keep_largest_free_region(g.view()), 4u);
  EXPECT_EQ(g(1, 1), kOccupied);
  EXPECT_EQ(g(1, 4), kOccupied);
  EXPECT_EQ(g(3, 3), kFree);
  OccupancyGrid full(3, 3, kOccupied);
  EXPECT_EQ(keep_largest_free_region(full.view()), 0u);
}

TEST(Mapgen, BadArgumentsNameTheProblem) {
  auto message = [](auto&& f) {
    try {
      f();
    } catch (const InvalidArgument& e) {
      return std::string(e.what());
    }
    return std::string("no exception");
  };
  EXPECT_NE(message([] { generate_map(640, 480, 0, "maze"); }).find("style"), std::string::npos);
  EXPECT_NE(message([] { generate_map(640, 480, 0, "dungeon", {{"roomz", 3}}); }).find("roomz"), std::string::npos);
  EXPECT_NE(message([] { generate_map(640, 480, 0, "dungeon", {{"loopiness", 2}}); }).find("loopiness"),
            std::string::npos);
  EXPECT_NE(message([] { generate_map(640, 480, 0, "dungeon", {{"rooms", 2.5}}); }).find("rooms"), std::string::npos);
  EXPECT_NE(message([] { generate_map(640, 480, 0, "dungeon", {{"room_max", 10}}); }).find("room_max"),
            std::string::npos);
  EXPECT_NE(message([] { generate_map(40, 40, 0, "dungeon"); }).find("room_min"), std::string::npos);
  EXPECT_NE(message([] { generate_map(0, 40, 0, "field"); }).find("width"), std::string::npos);
  EXPECT_NE(message([] { generate_map(64, 64, 0, "field", {{"obstacle_min", 0}}); }).find("obstacle_min"),
            std::string::npos);
}

TEST(Mapgen, DefaultsListEveryParameter) {
  auto d = map_style_defaults("dungeon");
  EXPECT_EQ(d.at("corridor_width"), 32);
  EXPECT_EQ(d.size(), 11u);
  EXPECT_EQ(map_style_defaults("field").size(), 5u);
  EXPECT_THROW(map_style_defaults("nope"), InvalidArgument);
}
