// Bindings for macronav/mapgen.hpp: seeded procedural maps.
#include "macronav/mapgen.hpp"

#include <pybind11/stl.h>

#include "bind_common.hpp"

namespace macronav::bind {

namespace {

std::uint64_t seed_arg(const py::handle& obj) {
  if (!py::isinstance<py::int_>(obj) || py::isinstance<py::bool_>(obj))
    throw py::type_error("seed: expected an int, got " + py::str(py::type::of(obj).attr("__name__")).cast<std::string>());
  const unsigned long long v = PyLong_AsUnsignedLongLong(obj.ptr());
  if (v == static_cast<unsigned long long>(-1) && PyErr_Occurred()) {
    PyErr_Clear();
    throw py::value_error("seed: expected an integer in [0, 2**64), got " + py::str(obj).cast<std::string>());
  }
  return static_cast<std::uint64_t>(v);
}

int size_arg(const py::handle& obj, const char* name) {
  if (!py::isinstance<py::int_>(obj) || py::isinstance<py::bool_>(obj))
    throw py::type_error(std::string(name) + ": expected an int");
  return int_in_range_arg(obj, name, 1, 1 << 15);  // a ValueError also beyond 64 bits
}

}  // namespace

void bind_mapgen(py::module_& m) {
  m.def(
      "generate_map",
      [](py::object width, py::object height, py::object seed, std::string style, py::kwargs kwargs) {
        const int w = size_arg(width, "width"), h = size_arg(height, "height");
        const std::uint64_t s = seed_arg(seed);
        std::map<std::string, double> params;
        for (auto item : kwargs) {
          const std::string name = py::str(item.first).cast<std::string>();
          py::handle v = item.second;
          if (py::isinstance<py::bool_>(v) || !(py::isinstance<py::int_>(v) || py::isinstance<py::float_>(v)))
            throw py::value_error(name + ": expected a number, got " +
                                  py::str(py::type::of(v).attr("__name__")).cast<std::string>());
          params[name] = v.cast<double>();
        }
        // Validate names and values before allocating (cheap), then generate without the GIL.
        (void)map_style_defaults(style);
        py::array_t<std::int8_t> out({static_cast<py::ssize_t>(h), static_cast<py::ssize_t>(w)});
        OccupancyView view(out.mutable_data(), h, w);
        {
          py::gil_scoped_release release;
          generate_map(view, s, style, params);
        }
        return out;
      },
      py::arg("width"), py::arg("height"), py::arg("seed"), py::arg("style") = "dungeon",
      R"doc(Seeded procedural map: int8 (height, width), FREE=0 / OCCUPIED=100, border occupied, one 4-connected free region.

Same (width, height, seed, style, params) -> same map on every machine.
Styles and their parameters (lengths in cells; see map_style_defaults(style)):
  dungeon: rooms (0 = scale with area), room_min, room_max, corridor_width, wall_thickness, margin, snap,
           loopiness (0..1), dead_ends, clutter (blocks per room), clutter_size
  field:   border, obstacles (0 = scale with area), obstacle_min, obstacle_max, disc_fraction (0..1)
Unknown parameters or bad values raise ValueError naming them.)doc");
  m.def("map_styles", &map_styles, "Names of the procedural map styles.");
  m.def("map_style_defaults", &map_style_defaults, py::arg("style"),
        "Default parameters of a procedural map style, as a dict name -> value.");
}

}  // namespace macronav::bind
