# The Python extension macronav._core; only this target sees Python.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(_core
  bind_common.hpp
  context.cpp
  distance.cpp
  frontiers.cpp
  geodesic.cpp
  graph.cpp
  grid.cpp
  image_io.cpp
  logodds.cpp
  mapgen.cpp
  module.cpp
  occupancy3d.cpp
  raycast.cpp
  sampling.cpp)
target_link_libraries(_core PRIVATE macronav::core)  # its usage requirements bring OpenCV and OctoMap

if(DEFINED SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION macronav COMPONENT python)
  # The demo's default policy ships inside the package (macronav/checkpoints/small-ssl.pt), so `macronav demo`
  # never picks up a checkpoint from the current directory.
  install(FILES ${PROJECT_SOURCE_DIR}/checkpoints/small-ssl.pt DESTINATION macronav/checkpoints COMPONENT python)
else()
  # Developer build: assemble an importable package in the build tree
  # (PYTHONPATH=<build>/python), so several checkouts never fight over site-packages.
  set(_pkg ${CMAKE_BINARY_DIR}/python/macronav)
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${_pkg})
  add_custom_target(macronav_python_sources ALL
    COMMAND ${CMAKE_COMMAND} -E copy_directory ${PROJECT_SOURCE_DIR}/python/macronav ${_pkg}
    COMMAND ${CMAKE_COMMAND} -E copy ${PROJECT_SOURCE_DIR}/checkpoints/small-ssl.pt ${_pkg}/checkpoints/small-ssl.pt
    COMMENT "Copying python/macronav into the build tree")
  add_dependencies(_core macronav_python_sources)
endif()
