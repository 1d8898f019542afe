#include <benchmark/benchmark.h>

#include <algorithm>
#include <memory>
#include <random>

#include "bench_fixtures.hpp"
#include "macronav/frontiers.hpp"
#include "macronav/raycast.hpp"

namespace {

using macronav::Point;

std::vector<Point> free_points(const macronav::OccupancyGrid& g, std::size_t n, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(0.0, g.cols()), uy(0.0, g.rows());
  std::vector<Point> pts;
  while (pts.size() < n) {
    const Point p(ux(rng), uy(rng));
    if (macronav::is_free(g(static_cast<int>(p.y()), static_cast<int>(p.x())))) pts.push_back(p);
  }
  return pts;
}

// 720-beam scan, range 100 cells (20 m at 0.2 m/px), into a fresh belief.
void BM_SimulateScan(benchmark::State& state) {
  const auto truth = macronav::bench::make_test_map();
  macronav::OccupancyGrid belief(truth.rows(), truth.cols(), macronav::kUnknown);
  const auto origins = free_points(truth, 16, 1);
  std::size_t k = 0;
  for (auto _ : state) {
    std::fill(belief.storage().begin(), belief.storage().end(), macronav::kUnknown);
    benchmark::DoNotOptimize(macronav::simulate_scan(truth.view(), belief.view(), origins[k++ % origins.size()],
                                                     static_cast<double>(state.range(0)), 720));
  }
  state.counters["rays/s"] = benchmark::Counter(720.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_SimulateScan)->Arg(100)->Arg(150);

void BM_CastRays(benchmark::State& state) {
  const auto truth = macronav::bench::make_test_map();
  const auto origins = free_points(truth, 16, 2);
  std::vector<double> ranges(720);
  std::unique_ptr<bool[]> hits(new bool[720]);
  macronav::RayCastOptions opt;
  opt.range_noise = 0.1;
  std::size_t k = 0;
  for (auto _ : state) {
    macronav::cast_rays(truth.view(), origins[k++ % origins.size()], 100.0, opt, ranges.data(), hits.get());
    benchmark::DoNotOptimize(ranges.data());
  }
  state.counters["rays/s"] = benchmark::Counter(720.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_CastRays);

// Random segments of up to ~100 cells between free points.
void BM_LineOfSight(benchmark::State& state) {
  const auto grid = macronav::bench::make_test_map();
  const auto a = free_points(grid, 1024, 3);
  auto b = a;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> off(-70.0, 70.0);
  for (auto& p : b)
    p = Point(std::clamp(p.x() + off(rng), 0.0, grid.cols() - 1e-3), std::clamp(p.y() + off(rng), 0.0, grid.rows() - 1e-3));
  std::unique_ptr<bool[]> out(new bool[a.size()]);
  for (auto _ : state) {
    macronav::line_of_sight_many(grid.view(), a.data(), b.data(), a.size(), out.get());
    benchmark::DoNotOptimize(out.get());
  }
  state.counters["rays/s"] = benchmark::Counter(static_cast<double>(a.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_LineOfSight);

// The node utility of the environment: 22 nodes near the robot against the frontier cells of an explored belief.
struct UtilityScene {
  macronav::OccupancyGrid belief;
  macronav::Frontiers frontiers;
  std::vector<Point> nodes;

  UtilityScene() {
    const auto truth = macronav::bench::make_test_map();
    belief = macronav::OccupancyGrid(truth.rows(), truth.cols(), macronav::kUnknown);
    for (const auto& p : free_points(truth, 6, 5)) macronav::simulate_scan(truth.view(), belief.view(), p, 100.0, 720);
    frontiers = macronav::frontiers(belief.view());
    const Point robot = free_points(belief, 1, 6)[0];
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> off(-15.0, 15.0);
    nodes = {robot};
    while (nodes.size() < 22) {
      const Point p = robot + Point(off(rng), off(rng));
      if (belief.view().contains(p) && macronav::is_free(belief(static_cast<int>(p.y()), static_cast<int>(p.x()))))
        nodes.push_back(p);
    }
  }
  void set_counters(benchmark::State& state) const {
    state.counters["rays/s"] = benchmark::Counter(static_cast<double>(nodes.size() * frontiers.num_cells()),
                                                  benchmark::Counter::kIsIterationInvariantRate);
    state.counters["targets"] = static_cast<double>(frontiers.num_cells());
  }
};

void BM_CountVisible(benchmark::State& state) {
  const UtilityScene scene;
  const auto& f = scene.frontiers;
  std::vector<Point> targets(f.num_cells());
  for (std::size_t i = 0; i < targets.size(); ++i) targets[i] = Point(f.cells[2 * i] + 0.5, f.cells[2 * i + 1] + 0.5);
  std::vector<std::int32_t> out(scene.nodes.size());
  for (auto _ : state) {
    macronav::count_visible(scene.belief.view(), scene.nodes.data(), scene.nodes.size(), targets.data(),
                            targets.size(), 100.0, out.data());
    benchmark::DoNotOptimize(out.data());
  }
  scene.set_counters(state);
}
BENCHMARK(BM_CountVisible);

// The same utility from the frontier mask (count_visible_mask, what the environment calls): no target list.
void BM_CountVisibleMask(benchmark::State& state) {
  const UtilityScene scene;
  const auto& f = scene.frontiers;
  macronav::Grid<std::uint8_t> mask(scene.belief.rows(), scene.belief.cols(), 0);
  for (std::size_t i = 0; i < f.num_cells(); ++i) mask(f.cells[2 * i + 1], f.cells[2 * i]) = 1;
  std::vector<std::int32_t> out(scene.nodes.size());
  for (auto _ : state) {
    macronav::count_visible_mask(scene.belief.view(), scene.nodes.data(), scene.nodes.size(), mask.view(), 100.0,
                                 out.data());
    benchmark::DoNotOptimize(out.data());
  }
  scene.set_counters(state);
}
BENCHMARK(BM_CountVisibleMask);

// The supercover traversal over the same scan geometry (no map access): the floor the scan is compared with.
void BM_SupercoverTraversal(benchmark::State& state) {
  for (auto _ : state) {
    long cells = 0;
    for (int i = 0; i < 720; ++i) {
      const double a = 2.0 * M_PI * i / 720.0;
      const macronav::Point o(320.5, 240.5);
      macronav::supercover_line(o, o + 100.0 * macronav::Point(std::cos(a), std::sin(a)), [&](int x, int y) {
        cells += x + y;
        return true;
      });
    }
    benchmark::DoNotOptimize(cells);
  }
  state.counters["rays/s"] = benchmark::Counter(720.0, benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_SupercoverTraversal);

}  // namespace
