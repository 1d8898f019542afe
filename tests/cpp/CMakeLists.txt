find_package(GTest REQUIRED)
include(GoogleTest)

file(GLOB MACRONAV_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(macronav_tests ${MACRONAV_TEST_SOURCES})
target_link_libraries(macronav_tests PRIVATE macronav::core GTest::gtest GTest::gtest_main)
target_include_directories(macronav_tests SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(macronav_tests PRIVATE ${OpenCV_LIBS} octomap octomath)
gtest_discover_tests(macronav_tests DISCOVERY_TIMEOUT 60)
