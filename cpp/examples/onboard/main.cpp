// Minimal onboard use of macronav_core: build a grid and query it through the installed package.
#include <cstdio>

#include <macronav/macronav.hpp>

int main() {
  macronav::OccupancyGrid belief(48, 64, macronav::kUnknown);
  for (int r = 10; r < 38; ++r)
    for (int c = 10; c < 54; ++c) belief(r, c) = macronav::kFree;
  int free_cells = 0;
  for (auto v : belief.storage()) free_cells += macronav::is_free(v);
  std::printf("macronav_core %s: %d free cells of %d\n", macronav::kVersion, free_cells, 48 * 64);
  return free_cells == 28 * 44 ? 0 : 1;
}
