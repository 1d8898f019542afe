cmake_minimum_required(VERSION 3.22)
project(macronav VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Map core of MacroNav: raycasting, frontiers, sampling, graphs, geodesics")

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# scikit-build-core sets SKBUILD; then only the library and the extension are built.
if(DEFINED SKBUILD)
  set(_macronav_default_dev OFF)
  set(_macronav_default_python ON)
else()
  set(_macronav_default_dev ON)
  set(_macronav_default_python OFF)
endif()
option(MACRONAV_BUILD_PYTHON "Build the macronav._core extension" ${_macronav_default_python})
option(MACRONAV_BUILD_TESTS "Build gtest tests" ${_macronav_default_dev})
option(MACRONAV_BUILD_BENCH "Build Google Benchmark micro-benchmarks" ${_macronav_default_dev})
option(MACRONAV_SANITIZE "Build with AddressSanitizer and UBSan" OFF)

if(MACRONAV_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(octomap REQUIRED)
find_package(nanoflann REQUIRED)

add_subdirectory(cpp)

if(MACRONAV_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

if(MACRONAV_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(MACRONAV_BUILD_BENCH)
  add_subdirectory(cpp/bench)
endif()
