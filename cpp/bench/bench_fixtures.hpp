// Seeded 640 x 480 inputs shared by the micro-benchmarks.
#pragma once

#include <cstdint>
#include <random>

#include "macronav/grid.hpp"

namespace macronav::bench {

constexpr int kRows = 480;
constexpr int kCols = 640;

/// A room-and-wall test map: occupied border, a lattice of walls with doorways, seeded clutter.
inline OccupancyGrid make_test_map(std::uint32_t seed = 7) {
  OccupancyGrid g(kRows, kCols, kFree);
  std::mt19937 rng(seed);
  for (int r = 0; r < kRows; ++r)
    for (int c = 0; c < kCols; ++c)
      if (r < 4 || c < 4 || r >= kRows - 4 || c >= kCols - 4) g(r, c) = kOccupied;
  for (int wall = 80; wall < kCols - 4; wall += 80)
    for (int r = 4; r < kRows - 4; ++r)
      if ((r / 40) % 3 != 1) g(r, wall) = g(r, wall + 1) = g(r, wall + 2) = kOccupied;
  for (int wall = 120; wall < kRows - 4; wall += 120)
    for (int c = 4; c < kCols - 4; ++c)
      if ((c / 40) % 4 != 2) g(wall, c) = g(wall + 1, c) = g(wall + 2, c) = kOccupied;
  std::uniform_int_distribution<int> rr(8, kRows - 12), cc(8, kCols - 12);
  for (int i = 0; i < 60; ++i) {
    int r0 = rr(rng), c0 = cc(rng);
    for (int r = r0; r < r0 + 4; ++r)
      for (int c = c0; c < c0 + 4; ++c) g(r, c) = kOccupied;
  }
  return g;
}

}  // namespace macronav::bench
