// Entry point of the macronav._core extension. Each module of the core has its own binding file.
#include <pybind11/pybind11.h>

#include "macronav/grid.hpp"
#include "macronav/version.hpp"

namespace py = pybind11;

namespace macronav::bind {
void bind_grid(py::module_& m);
void bind_raycast(py::module_& m);
void bind_frontiers(py::module_& m);
void bind_graph(py::module_& m);
void bind_distance(py::module_& m);
void bind_sampling(py::module_& m);
void bind_geodesic(py::module_& m);
void bind_context(py::module_& m);
void bind_mapgen(py::module_& m);
void bind_occupancy3d(py::module_& m);
void bind_logodds(py::module_& m);
void bind_image_io(py::module_& m);
}  // namespace macronav::bind

PYBIND11_MODULE(_core, m) {
  m.doc() = "MacroNav map core (C++): raycasting, frontiers, sampling, graphs, geodesics, context maps";
  m.attr("__version__") = macronav::kVersion;
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const macronav::InvalidArgument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  macronav::bind::bind_grid(m);
  macronav::bind::bind_raycast(m);
  macronav::bind::bind_frontiers(m);
  macronav::bind::bind_graph(m);
  macronav::bind::bind_distance(m);
  macronav::bind::bind_sampling(m);
  macronav::bind::bind_geodesic(m);
  macronav::bind::bind_context(m);
  macronav::bind::bind_mapgen(m);
  macronav::bind::bind_occupancy3d(m);
  macronav::bind::bind_logodds(m);
  macronav::bind::bind_image_io(m);
}
