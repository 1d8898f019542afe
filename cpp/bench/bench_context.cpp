#include <benchmark/benchmark.h>

#include "bench_fixtures.hpp"
#include "macronav/context.hpp"

namespace {

// Args: window cells, output size, keep_obstacles (0 or 1).
void BM_RenderContext(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  const int window = static_cast<int>(state.range(0)), size = static_cast<int>(state.range(1));
  const bool keep_obstacles = state.range(2) != 0;
  macronav::Grid<float> out(size, size);
  for (auto _ : state) {
    macronav::render_context(g.view(), macronav::Point(320.5, 240.5), window, size, out.data(),
                             keep_obstacles);
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(window) * window,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_RenderContext)
    ->Args({200, 64, 0})
    ->Args({224, 224, 0})
    ->Args({300, 224, 0})
    ->Args({512, 128, 0})
    ->Args({512, 128, 1})
    ->Args({500, 128, 1})
    ->Unit(benchmark::kMicrosecond);

}  // namespace
