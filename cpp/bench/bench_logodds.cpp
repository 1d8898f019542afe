#include <benchmark/benchmark.h>

#include <cmath>

#include "bench_fixtures.hpp"
#include "macronav/logodds.hpp"
#include "macronav/raycast.hpp"

namespace {

// insert_scan of one 720-beam scan (ranges from cast_rays on the fixture map, range 120 cells).
void BM_InsertScan720(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  const macronav::Point origin(40.5, 60.5);
  const double max_range = 120.0;
  macronav::RayCastOptions o;
  o.n_beams = 720;
  std::vector<double> ranges(720);
  std::vector<char> hits_c(720);
  macronav::cast_rays(g.view(), origin, max_range, o, ranges.data(), reinterpret_cast<bool*>(hits_c.data()));
  std::vector<macronav::Point> ends(720);
  std::vector<std::uint8_t> hits(720);
  for (int i = 0; i < 720; ++i) {
    const double a = 2.0 * M_PI * i / 720;
    ends[i] = origin + ranges[i] * macronav::Point(std::cos(a), std::sin(a));
    hits[i] = hits_c[i] != 0;
  }
  macronav::Grid<float> lo(g.rows(), g.cols(), 0.0f);
  for (auto _ : state) {
    benchmark::DoNotOptimize(macronav::insert_scan(lo.view(), origin, ends.data(), ends.size(), max_range, {}, hits.data()));
  }
  state.counters["rays/s"] = benchmark::Counter(720.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_InsertScan720)->Unit(benchmark::kMicrosecond);

}  // namespace
