#include <benchmark/benchmark.h>

#include "bench_fixtures.hpp"
#include "macronav/mapgen.hpp"

namespace {

// One 640 x 480 procedural map per iteration, a new seed each time.
void BM_GenerateMap(benchmark::State& state, const char* style) {
  macronav::OccupancyGrid g(macronav::bench::kRows, macronav::bench::kCols);
  std::uint64_t seed = 0;
  for (auto _ : state) {
    macronav::generate_map(g.view(), seed++, style);
    benchmark::DoNotOptimize(g.data());
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(g.storage().size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK_CAPTURE(BM_GenerateMap, dungeon, "dungeon")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_GenerateMap, field, "field")->Unit(benchmark::kMillisecond);

}  // namespace
