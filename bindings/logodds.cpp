// Bindings for macronav/logodds.hpp: planar scans into a float32 log-odds grid.
#include "macronav/logodds.hpp"

#include "bind_common.hpp"

namespace macronav::bind {

namespace {

// (n, 2) endpoints; unlike points_arg, NaN rows are allowed (dropped beams).
std::vector<Point> endpoints_arg(const py::handle& obj) {
  py::array_t<double> a = float64_rows_arg(obj, "endpoints", 2);
  std::vector<Point> pts(static_cast<std::size_t>(a.shape(0)));
  const double* d = a.data();
  for (std::size_t i = 0; i < pts.size(); ++i) {
    pts[i] = Point(d[2 * i], d[2 * i + 1]);
    if (std::isinf(pts[i].x()) || std::isinf(pts[i].y()))
      throw py::value_error("endpoints: row " + std::to_string(i) + " is infinite (use NaN for a dropped beam)");
  }
  return pts;
}

}  // namespace

void bind_logodds(py::module_& m) {
  const LogOddsParams defaults;
  m.def(
      "insert_scan",
      [](py::object logodds_obj, py::object origin_obj, py::object endpoints_obj, py::object max_range_obj,
         py::object l_hit_obj, py::object l_miss_obj, py::object l_min_obj, py::object l_max_obj, py::object hits_obj) {
        FloatView lo = writable_grid_arg<float>(logodds_obj, "logodds");
        const Point origin = point_in_grid_arg(origin_obj, lo, "origin");
        const std::vector<Point> endpoints = endpoints_arg(endpoints_obj);
        const double max_range = real_arg(max_range_obj, "max_range");
        require_positive(max_range, "max_range");
        LogOddsParams p{real_arg(l_hit_obj, "l_hit"), real_arg(l_miss_obj, "l_miss"), real_arg(l_min_obj, "l_min"),
                        real_arg(l_max_obj, "l_max")};
        // A default-constructed array_t is an empty array, not a null handle: track presence explicitly, or
        // hits=None would read hit flags from a zero-length buffer (whatever memory follows it).
        py::array_t<std::uint8_t> hits;
        const std::uint8_t* hp = nullptr;
        if (!hits_obj.is_none()) {
          py::array h = as_ndarray(hits_obj, "hits");
          if (!has_dtype<bool>(h) && !has_dtype<std::uint8_t>(h))
            throw py::type_error("hits: expected dtype bool, got " + dtype_name(h));
          if (h.ndim() != 1 || static_cast<std::size_t>(h.shape(0)) != endpoints.size())
            throw py::value_error("hits: expected shape (n,) matching endpoints");
          hits = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(h.attr("view")("uint8"));
          hp = hits.data();
        }
        py::gil_scoped_release release;
        return insert_scan(lo, origin, endpoints.data(), endpoints.size(), max_range, p, hp);
      },
      py::arg("logodds"), py::arg("origin"), py::arg("endpoints"), py::arg("max_range"),
      py::arg("l_hit") = defaults.l_hit, py::arg("l_miss") = defaults.l_miss, py::arg("l_min") = defaults.l_min,
      py::arg("l_max") = defaults.l_max, py::arg("hits") = py::none(),
      R"doc(Inserts a planar scan into a float32 (H, W) log-odds grid, in place; returns the number of cells updated.

origin (x, y) and endpoints (n, 2) are in cell units; max_range in cells. The cells a beam covers (the
line-of-sight rule of line_of_sight) get l_miss, the endpoint cell l_hit, each cell at most once per scan (a hit
beats a miss); results are clamped to [l_min, l_max]. A NaN endpoint (dropped beam) is skipped; a beam longer than
max_range, or with hits[i] False, scores no hit; an endpoint far outside the map (any size) is moved back to just
outside it and scores no hit.
Defaults are OctoMap's (hit 0.7, miss 0.4, clamps 0.12 / 0.97 as log-odds).)doc");
  m.def(
      "logodds_to_grid",
      [](py::object logodds_obj) {
        ConstFloatView lo = grid_arg<float>(logodds_obj, "logodds");
        py::array_t<std::int8_t> out({static_cast<py::ssize_t>(lo.rows), static_cast<py::ssize_t>(lo.cols)});
        OccupancyView ov(out.mutable_data(), lo.rows, lo.cols);
        {
          py::gil_scoped_release release;
          logodds_to_grid(lo, ov);
        }
        return out;
      },
      py::arg("logodds"),
      "Log-odds float32 (H, W) -> int8 ROS occupancy (H, W): 0 (never updated) -> -1, else round(100 * p).");
}

}  // namespace macronav::bind
