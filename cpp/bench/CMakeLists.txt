find_package(benchmark REQUIRED)

add_executable(macronav_bench
  bench_fixtures.hpp
  bench_context.cpp
  bench_distance.cpp
  bench_frontiers.cpp
  bench_geodesic.cpp
  bench_graph.cpp
  bench_grid.cpp
  bench_logodds.cpp
  bench_mapgen.cpp
  bench_occupancy3d.cpp
  bench_raycast.cpp
  bench_sampling.cpp)
target_link_libraries(macronav_bench PRIVATE macronav::core benchmark::benchmark benchmark::benchmark_main)
