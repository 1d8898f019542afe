#include <benchmark/benchmark.h>

#include "bench_fixtures.hpp"
#include "macronav/geodesic.hpp"

namespace {

void BM_GeodesicField(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  macronav::Grid<float> out(g.rows(), g.cols());
  macronav::GeodesicOptions opts;
  opts.clearance = static_cast<double>(state.range(0));
  for (auto _ : state) {
    macronav::geodesic_field(g.view(), macronav::Point(40.5, 40.5), out.view(), opts);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(g.storage().size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_GeodesicField)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Arg: block factor. The obstacle max-pool that OptimisticCostToGo plans on (factor 2 in the environment).
void BM_CoarsenObstacles(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  const int factor = static_cast<int>(state.range(0));
  for (auto _ : state) {
    auto coarse = macronav::coarsen_obstacles(g.view(), factor);
    benchmark::DoNotOptimize(coarse.data());
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(g.storage().size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_CoarsenObstacles)->Arg(2)->Arg(4)->Unit(benchmark::kMicrosecond);

void BM_ShortestPath(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  auto field = macronav::geodesic_field(g.view(), macronav::Point(40.5, 40.5));
  std::size_t cells = 0;
  for (auto _ : state) {
    auto path = macronav::shortest_path(field.view(), macronav::Point(600.5, 440.5));
    benchmark::DoNotOptimize(path.data());
    cells = static_cast<std::size_t>(macronav::path_length(path));
  }
  state.counters["cells/s"] =
      benchmark::Counter(static_cast<double>(cells), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_ShortestPath)->Unit(benchmark::kMicrosecond);

}  // namespace
