# A robot-side consumer of the installed macronav_core package, built in the test suite:
#   cmake -S cpp/examples/onboard -B build/onboard -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.22)
project(macronav_onboard_example LANGUAGES CXX)

find_package(macronav_core 0.1 REQUIRED)

add_executable(onboard_example main.cpp)
target_link_libraries(onboard_example PRIVATE macronav::core)
