#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>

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

// Arg: the target's geodesic distance from the goal, in percent of the farthest reachable cell's. The bounded
// march's cost follows the area nearer the goal than its target (100 % costs what BM_GeodesicField/0 does).
void BM_GeodesicFieldTo(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  const macronav::Point goal(40.5, 40.5);
  macronav::Grid<float> out = macronav::geodesic_field(g.view(), goal);
  float farthest = 0.0f;
  for (float v : out.storage())
    if (std::isfinite(v)) farthest = std::max(farthest, v);
  const float wanted = farthest * static_cast<float>(state.range(0)) / 100.0f;
  int best_r = 0, best_c = 0;
  for (int r = 0; r < out.rows(); ++r)
    for (int c = 0; c < out.cols(); ++c)
      if (std::isfinite(out(r, c)) && std::abs(out(r, c) - wanted) < std::abs(out(best_r, best_c) - wanted)) {
        best_r = r;
        best_c = c;
      }
  const std::vector<macronav::Point> targets{macronav::Point(best_c + 0.5, best_r + 0.5)};
  for (auto _ : state) {
    macronav::geodesic_field_to(g.view(), goal, targets, 8.0, out.view());
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_GeodesicFieldTo)->Arg(25)->Arg(50)->Arg(100)->Unit(benchmark::kMillisecond);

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
