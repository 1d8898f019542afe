# The core library: no Python in it, so that robots can link it directly.
file(GLOB MACRONAV_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
file(GLOB MACRONAV_CORE_HEADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/include/macronav/*.hpp)

add_library(macronav_core ${MACRONAV_CORE_SOURCES} ${MACRONAV_CORE_HEADERS})
add_library(macronav::core ALIAS macronav_core)
set_target_properties(macronav_core PROPERTIES
  EXPORT_NAME core
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR})
target_include_directories(macronav_core PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(macronav_core PUBLIC cxx_std_17)
target_compile_options(macronav_core PRIVATE -Wall -Wextra -Wpedantic)
target_include_directories(macronav_core SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(macronav_core
  PUBLIC Eigen3::Eigen
  PRIVATE ${OpenCV_LIBS} octomap octomath $<BUILD_INTERFACE:nanoflann::nanoflann>)

include(CMakePackageConfigHelpers)

install(TARGETS macronav_core EXPORT macronav_coreTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT cpp
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT cpp
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT cpp
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/macronav DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT cpp)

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
