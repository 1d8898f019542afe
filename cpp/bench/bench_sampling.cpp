#include <benchmark/benchmark.h>

#include "bench_fixtures.hpp"
#include "macronav/sampling.hpp"

namespace {

// One environment step's draw: K = 20 in a 15-cell disk (3 m at 0.2 m/px), clearance 1 cell.
void BM_SampleWaypoints(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  macronav::SamplingOptions opts{15.0, 20, 1.0, 0};
  const macronav::Point centers[] = {{40.5, 60.5}, {200.5, 300.5}, {500.5, 100.5}, {610.5, 440.5}};
  std::size_t i = 0;
  for (auto _ : state) {
    opts.seed = i;
    auto pts = macronav::sample_waypoints(g.view(), centers[i++ % 4], opts);
    benchmark::DoNotOptimize(pts.data());
  }
  const double disk_cells = 3.14159265 * 15 * 15;  // cells examined per draw, about
  state.counters["cells/s"] = benchmark::Counter(disk_cells,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_SampleWaypoints)->Unit(benchmark::kMicrosecond);

}  // namespace
