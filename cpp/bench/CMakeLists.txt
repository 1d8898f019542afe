find_package(benchmark REQUIRED)

file(GLOB MACRONAV_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
add_executable(macronav_bench ${MACRONAV_BENCH_SOURCES})
target_link_libraries(macronav_bench PRIVATE macronav::core benchmark::benchmark benchmark::benchmark_main)
target_include_directories(macronav_bench SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(macronav_bench PRIVATE ${OpenCV_LIBS} octomap octomath)
