#include <benchmark/benchmark.h>

#include "bench_fixtures.hpp"
#include "macronav/occupancy3d.hpp"

namespace {

// Ray insertion of a 10,000-point cloud (evenly thinned from a 1000 x 16-beam simulated LiDAR scan, walls and
// floor, range 20 m) into a fresh octree with 0.2 m voxels (the map resolution).
void BM_OctomapInsert10k(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  macronav::GridFrame frame{g.rows(), g.cols(), 0.2, 0.0, 0.0};
  macronav::Lidar3DOptions o;
  o.n_azimuth = 1000;
  o.max_range = 20.0;
  const Eigen::Vector3d sensor(0.2 * 40.5, 0.2 * 60.5, 1.0);
  auto all = macronav::simulate_lidar_3d(g.view(), frame, sensor, o);
  std::vector<Eigen::Vector3d> pts;
  for (std::size_t i = 0; i < 10000 && all.size() >= 10000; ++i) pts.push_back(all[i * all.size() / 10000]);
  std::vector<double> xyz;
  for (const auto& p : pts) xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
  for (auto _ : state) {
    macronav::OccupancyMap3D map(0.2);
    map.insert_point_cloud(xyz.data(), pts.size(), sensor, 20.0);
    benchmark::DoNotOptimize(map.num_leaves());
  }
  state.counters["points"] = static_cast<double>(pts.size());
  state.counters["rays/s"] =
      benchmark::Counter(static_cast<double>(pts.size()), benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_OctomapInsert10k)->Unit(benchmark::kMillisecond);

void BM_OctomapProject(benchmark::State& state) {
  auto g = macronav::bench::make_test_map();
  macronav::GridFrame frame{g.rows(), g.cols(), 0.2, 0.0, 0.0};
  macronav::Lidar3DOptions o;
  o.n_azimuth = 625;
  const Eigen::Vector3d sensor(0.2 * 40.5, 0.2 * 60.5, 1.0);
  auto pts = macronav::simulate_lidar_3d(g.view(), frame, sensor, o);
  std::vector<double> xyz;
  for (const auto& p : pts) xyz.insert(xyz.end(), {p.x(), p.y(), p.z()});
  macronav::OccupancyMap3D map(0.2);
  map.insert_point_cloud(xyz.data(), pts.size(), sensor, 20.0);
  macronav::OccupancyGrid out(g.rows(), g.cols());
  for (auto _ : state) {
    map.project(0.2, 1.8, frame, out.view());
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["cells/s"] = benchmark::Counter(static_cast<double>(out.storage().size()),
                                                 benchmark::Counter::kIsIterationInvariantRate);
}
BENCHMARK(BM_OctomapProject)->Unit(benchmark::kMillisecond);

}  // namespace
