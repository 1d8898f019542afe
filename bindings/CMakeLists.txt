# The Python extension macronav._core; only this target sees Python.
find_package(Python 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)

file(GLOB MACRONAV_BINDING_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
pybind11_add_module(_core ${MACRONAV_BINDING_SOURCES})
target_link_libraries(_core PRIVATE macronav::core)
target_include_directories(_core SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(_core PRIVATE ${OpenCV_LIBS} octomap octomath)

if(DEFINED SKBUILD)
  install(TARGETS _core LIBRARY DESTINATION macronav COMPONENT python)
else()
  # Developer build: assemble an importable package in the build tree
  # (PYTHONPATH=<build>/python), so several checkouts never fight over site-packages.
  set(_pkg ${CMAKE_BINARY_DIR}/python/macronav)
  set_target_properties(_core PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${_pkg})
  add_custom_target(macronav_python_sources ALL
    COMMAND ${CMAKE_COMMAND} -E copy_directory ${PROJECT_SOURCE_DIR}/python/macronav ${_pkg}
    COMMENT "Copying python/macronav into the build tree")
  add_dependencies(_core macronav_python_sources)
endif()
