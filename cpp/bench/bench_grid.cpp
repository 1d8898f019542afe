#include <benchmark/benchmark.h>

#include "bench_fixtures.hpp"

namespace {

// Baseline: one pass over a 640 x 480 grid, the floor every map operation is compared with.
void BM_GridScanBaseline(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  for (auto _ : state) {
    int free_cells = 0;
    for (std::int8_t v : g.storage()) free_cells += macronav::is_free(v);
    benchmark::DoNotOptimize(free_cells);
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(g.storage().size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_GridScanBaseline);

}  // namespace
