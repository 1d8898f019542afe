# The core library: no Python in it, so that robots can link it directly.
set(MACRONAV_CORE_SOURCES
  src/context.cpp
  src/distance.cpp
  src/frontiers.cpp
  src/geodesic.cpp
  src/graph.cpp
  src/grid.cpp
  src/image_io.cpp
  src/logodds.cpp
  src/mapgen.cpp
  src/occupancy3d.cpp
  src/raycast.cpp
  src/sampling.cpp
  src/file_bytes.hpp)
set(MACRONAV_CORE_HEADERS
  include/macronav/context.hpp
  include/macronav/distance.hpp
  include/macronav/frontiers.hpp
  include/macronav/geodesic.hpp
  include/macronav/graph.hpp
  include/macronav/grid.hpp
  include/macronav/image_io.hpp
  include/macronav/logodds.hpp
  include/macronav/macronav.hpp
  include/macronav/mapgen.hpp
  include/macronav/occupancy3d.hpp
  include/macronav/random.hpp
  include/macronav/raycast.hpp
  include/macronav/sampling.hpp)

# The one version: project(VERSION) of the top-level CMakeLists.txt, written into version.hpp here.
set(MACRONAV_GENERATED_INCLUDE ${CMAKE_CURRENT_BINARY_DIR}/include)
configure_file(include/macronav/version.hpp.in ${MACRONAV_GENERATED_INCLUDE}/macronav/version.hpp @ONLY)

add_library(macronav_core ${MACRONAV_CORE_SOURCES} ${MACRONAV_CORE_HEADERS}
            ${MACRONAV_GENERATED_INCLUDE}/macronav/version.hpp)
add_library(macronav::core ALIAS macronav_core)
set_target_properties(macronav_core PROPERTIES
  EXPORT_NAME core
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR})
target_include_directories(macronav_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${MACRONAV_GENERATED_INCLUDE}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(macronav_core PUBLIC cxx_std_17)
target_compile_options(macronav_core PRIVATE -Wall -Wextra -Wpedantic)
# Usage requirements carry the dependencies to every consumer (the extension, tests, bench, installed users):
# Eigen and OctoMap appear in the public headers (OccupancyMap3D::tree()); OpenCV and nanoflann are internal
# (a static macronav_core still passes OpenCV on as link-only).
target_link_libraries(macronav_core
  PUBLIC Eigen3::Eigen octomap octomath
  PRIVATE ${OpenCV_LIBS} $<BUILD_INTERFACE:nanoflann::nanoflann>)

include(CMakePackageConfigHelpers)

install(TARGETS macronav_core EXPORT macronav_coreTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT cpp
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT cpp
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT cpp
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/macronav DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT cpp
        FILES_MATCHING PATTERN "*.hpp")
install(FILES ${MACRONAV_GENERATED_INCLUDE}/macronav/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/macronav COMPONENT cpp)

set(MACRONAV_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/macronav_core)
install(EXPORT macronav_coreTargets NAMESPACE macronav:: DESTINATION ${MACRONAV_CMAKE_DIR} COMPONENT cpp)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/macronav_coreConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/macronav_coreConfig.cmake
  INSTALL_DESTINATION ${MACRONAV_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/macronav_coreConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/macronav_coreConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/macronav_coreConfigVersion.cmake
        DESTINATION ${MACRONAV_CMAKE_DIR} COMPONENT cpp)
