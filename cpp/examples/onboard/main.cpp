// One planning cycle of an onboard stack, using only the installed macronav_core package:
// scan into a belief map, find frontiers, sample candidate waypoints, join them into a line-of-sight kNN graph,
// score them by visible frontier cells, and plan a path on the optimistic belief.
// Exits non-zero when any stage produces an inconsistent result, so CI can run it as a test.
#include <cstdio>
#include <vector>

#include <macronav/macronav.hpp>

int main() {
  using namespace macronav;
  const OccupancyGrid truth = generate_map(320, 240, /*seed=*/7, "dungeon");
  OccupancyGrid belief(truth.rows(), truth.cols(), kUnknown);

  // Start at the first free cell with clearance, scanning with a 20 m LiDAR at 0.2 m/cell.
  const Grid<float> clearance = distance_to_obstacle(truth.view());
  Point robot(-1, -1);
  for (int r = 0; r < truth.rows() && robot.x() < 0; ++r)
    for (int c = 0; c < truth.cols(); ++c)
      if (is_free(truth(r, c)) && clearance(r, c) >= 3.0f) {
        robot = cell_center(r, c);
        break;
      }
  if (robot.x() < 0) return 1;
  const int changed = simulate_scan(truth.view(), belief.view(), robot, /*max_range=*/100.0, /*n_beams=*/720);

  const Frontiers fr = frontiers(belief.view());
  SamplingOptions sampling;
  sampling.radius = 15.0;  // r_local = 3 m
  sampling.k = 20;
  sampling.clearance = 1.5;
  sampling.seed = 1;
  std::vector<Point> nodes = sample_waypoints(belief.view(), robot, sampling);
  nodes.insert(nodes.begin(), robot);
  const auto edges = knn_graph(nodes.data(), nodes.size(), /*k=*/10, belief.view());

  std::vector<Point> targets;
  for (std::size_t i = 0; i < fr.num_cells(); ++i) targets.push_back(cell_center(fr.cells[2 * i + 1], fr.cells[2 * i]));
  std::vector<std::int32_t> utility(nodes.size());
  count_visible(belief.view(), nodes.data(), nodes.size(), targets.data(), targets.size(), 100.0, utility.data());

  // Optimistic plan (unknown counts as free) from the robot to the far corner of the map's free space.
  GeodesicOptions optimistic;
  optimistic.unknown_is_free = true;
  Point goal = robot;
  for (int r = truth.rows() - 1; r >= 0 && goal == robot; --r)
    for (int c = truth.cols() - 1; c >= 0; --c)
      if (is_free(truth(r, c))) {
        goal = cell_center(r, c);
        break;
      }
  const Grid<float> field = geodesic_field(belief.view(), goal, optimistic);
  const std::vector<Point> path = shortest_path(field.view(), robot, goal);

  int best = 0;
  for (std::size_t i = 1; i < nodes.size(); ++i)
    if (utility[i] > utility[best]) best = static_cast<int>(i);
  std::printf("macronav_core %s\n", kVersion);
  std::printf("scan changed %d cells; %zu frontier cells in %zu clusters\n", changed, fr.num_cells(),
              fr.num_clusters());
  std::printf("%zu candidates, %zu line-of-sight edges; best node %d sees %d frontier cells\n", nodes.size() - 1,
              edges.size(), best, utility[best]);
  std::printf("optimistic path: %zu points, %.1f cells\n", path.size(), path_length(path));
  const bool ok = changed > 0 && fr.num_cells() > 0 && nodes.size() > 1 && !edges.empty() && path.size() >= 2;
  return ok ? 0 : 1;
}
