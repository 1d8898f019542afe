#include <benchmark/benchmark.h>

#include <random>

#include "bench_fixtures.hpp"
#include "macronav/frontiers.hpp"
#include "macronav/raycast.hpp"

namespace {

// A belief after six seeded 720-beam scans of the test map: realistic frontier clusters.
macronav::OccupancyGrid explored_belief() {
  const auto truth = macronav::bench::make_test_map();
  macronav::OccupancyGrid belief(truth.rows(), truth.cols(), macronav::kUnknown);
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> ux(0.0, truth.cols()), uy(0.0, truth.rows());
  for (int scans = 0; scans < 6;) {
    const macronav::Point p(ux(rng), uy(rng));
    if (!macronav::is_free(truth(static_cast<int>(p.y()), static_cast<int>(p.x())))) continue;
    macronav::simulate_scan(truth.view(), belief.view(), p, 100.0, 720);
    ++scans;
  }
  return belief;
}

void BM_FrontierMask(benchmark::State& state) {
  const auto belief = explored_belief();
  std::vector<std::uint8_t> mask(belief.view().size());
  for (auto _ : state) {
    macronav::frontier_mask(belief.view(), mask.data());
    benchmark::DoNotOptimize(mask.data());
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(mask.size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_FrontierMask);

void BM_Frontiers(benchmark::State& state) {
  const auto belief = explored_belief();
  std::size_t clusters = 0;
  for (auto _ : state) {
    const auto f = macronav::frontiers(belief.view(), 1);
    clusters = f.num_clusters();
    benchmark::DoNotOptimize(clusters);
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(belief.view().size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
  state.counters["clusters"] = static_cast<double>(clusters);
}
BENCHMARK(BM_Frontiers);

}  // namespace
