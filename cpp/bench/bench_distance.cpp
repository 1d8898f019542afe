#include <benchmark/benchmark.h>

#include "bench_fixtures.hpp"
#include "macronav/distance.hpp"

namespace {

void BM_DistanceToObstacle(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  macronav::Grid<float> out(g.rows(), g.cols());
  for (auto _ : state) {
    macronav::distance_to_obstacle(g.view(), out.view());
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(g.storage().size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_DistanceToObstacle)->Unit(benchmark::kMillisecond);

}  // namespace
