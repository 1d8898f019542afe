find_package(GTest REQUIRED)
include(GoogleTest)

add_executable(macronav_tests
  test_context.cpp
  test_distance.cpp
  test_frontiers.cpp
  test_geodesic.cpp
  test_graph.cpp
  test_grid.cpp
  test_image_io.cpp
  test_line_of_sight_rule.cpp
  test_logodds.cpp
  test_mapgen.cpp
  test_occupancy3d.cpp
  test_random.cpp
  test_raycast.cpp
  test_raycast_count_visible.cpp
  test_sampling.cpp)
# opencv_imgproc: test_context compares with cv::resize directly (the test's own reference, not the core's).
target_link_libraries(macronav_tests PRIVATE macronav::core GTest::gtest GTest::gtest_main opencv_imgproc)
gtest_discover_tests(macronav_tests DISCOVERY_TIMEOUT 60)
