#include <benchmark/benchmark.h>

#include <random>

#include "bench_fixtures.hpp"
#include "macronav/graph.hpp"

namespace {

std::vector<macronav::Point> free_nodes(const macronav::OccupancyGrid& g, std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(0.0, g.cols()), uy(0.0, g.rows());
  std::vector<macronav::Point> pts;
  while (pts.size() < n) {
    const macronav::Point p(ux(rng), uy(rng));
    if (macronav::is_free(g(static_cast<int>(p.y()), static_cast<int>(p.x())))) pts.push_back(p);
  }
  return pts;
}

// kNN (k = 10) + line of sight over the test map; Arg = number of points, second = method.
void BM_KnnGraph(benchmark::State& state) {
  const auto grid = macronav::bench::make_test_map();
  const auto pts = free_nodes(grid, static_cast<std::size_t>(state.range(0)), 11);
  const auto method = state.range(1) == 0 ? macronav::KnnMethod::kBruteForce : macronav::KnnMethod::kKdTree;
  std::size_t edges = 0;
  for (auto _ : state) {
    edges = macronav::knn_graph(pts.data(), pts.size(), 10, grid.view(), method).size();
    benchmark::DoNotOptimize(edges);
  }
  // candidate segments checked per second (n * k directed pairs bound the undirected candidates)
  state.counters["rays/s"] = benchmark::Counter(static_cast<double>(pts.size() * 10),
                                                benchmark::Counter::kIsIterationInvariantRate);
  state.counters["edges"] = static_cast<double>(edges);
}
BENCHMARK(BM_KnnGraph)->Args({22, 0})->Args({200, 0})->Args({200, 1})->Args({2000, 1});

}  // namespace
