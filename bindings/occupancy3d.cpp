// Bindings for macronav/occupancy3d.hpp: OctoMap point clouds, projection, .bt files, simulated 3-D LiDAR.
#include "macronav/occupancy3d.hpp"

#include <pybind11/stl.h>

#include <functional>
#include <memory>

#include "bind_common.hpp"
#include "macronav/image_io.hpp"

namespace macronav::bind {

// Defined in image_io.cpp.
std::string path_arg(const py::handle& obj, const char* name);
void translating_file_errors(const std::function<void()>& f);

namespace {

Eigen::Vector3d vec3_arg(const py::handle& obj, const char* name) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a = real_float64_arg(obj, name);
  if (!a || a.ndim() != 1 || a.shape(0) != 3) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": expected a point (x, y, z) of three numbers");
  }
  Eigen::Vector3d v(a.at(0), a.at(1), a.at(2));
  if (!v.allFinite()) throw py::value_error(std::string(name) + ": coordinates must be finite");
  return v;
}

// A grid frame from a GridMap-like object (attributes shape, resolution, origin; origin_yaw must be 0).
GridFrame frame_arg(const py::handle& spec, const char* name) {
  GridFrame f;
  try {
    py::tuple shape = py::tuple(spec.attr("shape"));
    py::sequence origin = spec.attr("origin");
    if (shape.size() != 2 || origin.size() != 2) throw py::value_error("");
    f.rows = shape[0].cast<int>();
    f.cols = shape[1].cast<int>();
    f.resolution = spec.attr("resolution").cast<double>();
    f.origin_x = origin[0].cast<double>();
    f.origin_y = origin[1].cast<double>();
  } catch (const py::error_already_set&) {
    throw py::type_error(std::string(name) + ": expected a GridMap (shape (H, W), resolution, origin (x, y))");
  } catch (const py::cast_error&) {
    throw py::type_error(std::string(name) + ": expected a GridMap (shape (H, W), resolution, origin (x, y))");
  } catch (const py::value_error&) {
    throw py::type_error(std::string(name) + ": expected a GridMap (shape (H, W), resolution, origin (x, y))");
  }
  if (py::hasattr(spec, "origin_yaw") && spec.attr("origin_yaw").cast<double>() != 0.0)
    throw py::value_error(std::string(name) + ": rotated grids (origin_yaw != 0) are not supported");
  if (f.rows <= 0 || f.cols <= 0 || f.rows > (1 << 15) || f.cols > (1 << 15))
    throw py::value_error(std::string(name) + ": shape must be in [1, 32768] x [1, 32768]");
  require_positive(f.resolution, "resolution");
  if (!std::isfinite(f.origin_x) || !std::isfinite(f.origin_y))
    throw py::value_error(std::string(name) + ": origin must be finite");
  return f;
}

}  // namespace

void bind_occupancy3d(py::module_& m) {
  const OctreeSensorModel dm;
  py::class_<OccupancyMap3D>(m, "OccupancyMap3D",
                             "3-D occupancy map wrapping octomap::OcTree (metres). Ray insertion with log-odds, "
                             "height-band projection to 2-D, .bt files.")
      .def(py::init([](double resolution, double prob_hit, double prob_miss, double clamp_min, double clamp_max,
                       double occupancy_threshold) {
             return OccupancyMap3D(resolution,
                                   OctreeSensorModel{prob_hit, prob_miss, clamp_min, clamp_max, occupancy_threshold});
           }),
           py::arg("resolution"), py::arg("prob_hit") = dm.prob_hit, py::arg("prob_miss") = dm.prob_miss,
           py::arg("clamp_min") = dm.clamp_min, py::arg("clamp_max") = dm.clamp_max,
           py::arg("occupancy_threshold") = dm.occupancy_threshold)
      .def_property_readonly("resolution", &OccupancyMap3D::resolution, "Voxel edge (m).")
      .def_property_readonly("num_leaves", &OccupancyMap3D::num_leaves, "Leaf voxels after pruning.")
      .def(
          "insert_point_cloud",
          [](OccupancyMap3D& self, py::object points_obj, py::object origin_obj, double max_range) {
            py::array_t<double> pts = float64_rows_arg(points_obj, "points", 3);
            const Eigen::Vector3d origin = vec3_arg(origin_obj, "origin");
            if (std::isnan(max_range)) throw py::value_error("max_range: must not be NaN");
            const double* data = pts.data();
            const std::size_t n = static_cast<std::size_t>(pts.shape(0));
            py::gil_scoped_release release;
            self.insert_point_cloud(data, n, origin, max_range);
          },
          py::arg("points"), py::arg("origin"), py::arg("max_range") = -1.0,
          "Ray-inserts points (N, 3) seen from origin (3,), metres (OctoMap insertPointCloud, log-odds hit/miss). "
          "Rays beyond max_range, or beyond the octree's extent (+-32767 voxels), are cut there and give no hit; "
          "max_range <= 0 means unlimited; non-finite points skipped.")
      .def(
          "probability",
          [](const OccupancyMap3D& self, py::object p) { return self.probability(vec3_arg(p, "point")); },
          py::arg("point"), "Occupancy probability of the voxel at point (x, y, z), -1 if never observed.")
      .def(
          "project",
          [](const OccupancyMap3D& self, double z_min, double z_max, py::object spec) {
            const GridFrame f = frame_arg(spec, "spec");
            py::array_t<std::int8_t> out({static_cast<py::ssize_t>(f.rows), static_cast<py::ssize_t>(f.cols)});
            OccupancyView ov(out.mutable_data(), f.rows, f.cols);
            {
              py::gil_scoped_release release;
              self.project(z_min, z_max, f, ov);
            }
            return out;
          },
          py::arg("z_min"), py::arg("z_max"), py::arg("spec"),
          "Height band [z_min, z_max] -> int8 grid of spec's shape/resolution/origin (a GridMap): 100 where an "
          "occupied voxel overlaps the band, 0 where only observed-free voxels do, -1 elsewhere.")
      .def(
          "save",
          [](const OccupancyMap3D& self, py::object path) {
            const std::string p = path_arg(path, "path");
            translating_file_errors([&] { self.save(p); });
          },
          py::arg("path"), "Writes the binary .bt file (maximum-likelihood occupancy, as OctoMap's .bt format).")
      .def_static(
          "load",
          [](py::object path) {
            const std::string p = path_arg(path, "path");
            std::unique_ptr<OccupancyMap3D> loaded;
            translating_file_errors([&] { loaded = std::make_unique<OccupancyMap3D>(OccupancyMap3D::load(p)); });
            return loaded;
          },
          py::arg("path"), "Reads a .bt file; ValueError naming the file when it is corrupt or truncated.");

  const Lidar3DOptions dl;
  m.def(
      "simulate_lidar_3d",
      [](py::object grid_obj, double resolution, py::object origin_obj, py::object sensor_obj, int n_azimuth,
         std::vector<double> elevations_deg, double max_range, double wall_height, const py::object& floor_obj, double range_noise,
         double dropout, std::uint64_t seed) {
        ConstOccupancyView g = occupancy_arg(grid_obj, "grid");
        require_positive(resolution, "resolution");
        const Point origin = point_arg(origin_obj, "origin");
        const Eigen::Vector3d sensor = vec3_arg(sensor_obj, "sensor");
        GridFrame f{g.rows, g.cols, resolution, origin.x(), origin.y()};
        const bool floor = flag_arg(floor_obj, "floor");
        Lidar3DOptions o{n_azimuth, elevations_deg, max_range, wall_height, floor, range_noise, dropout, seed};
        std::vector<Eigen::Vector3d> pts;
        {
          py::gil_scoped_release release;
          pts = simulate_lidar_3d(g, f, sensor, o);
        }
        py::array_t<double> out({static_cast<py::ssize_t>(pts.size()), static_cast<py::ssize_t>(3)});
        auto w = out.mutable_unchecked<2>();
        for (std::size_t i = 0; i < pts.size(); ++i)
          for (int k = 0; k < 3; ++k) w(i, k) = pts[i][k];
        return out;
      },
      py::arg("grid"), py::arg("resolution"), py::arg("origin"), py::arg("sensor"), py::arg("n_azimuth") = dl.n_azimuth,
      py::arg("elevations_deg") = dl.elevations_deg, py::arg("max_range") = dl.max_range,
      py::arg("wall_height") = dl.wall_height, py::arg("floor") = dl.floor, py::arg("range_noise") = dl.range_noise,
      py::arg("dropout") = dl.dropout, py::arg("seed") = dl.seed,
      R"doc(Simulated 3-D LiDAR against a 2-D grid extruded to wall_height (metres), with a floor at z = 0.

grid int8 (H, W) with resolution (m/cell) and origin (x, y) of cell (0, 0)'s lower-left corner; sensor (x, y, z) in
metres. Beams: n_azimuth azimuths (2*pi*i/n) x elevations_deg. Returns the hit points, float64 (N, 3); beams past
max_range or leaving the grid return nothing. Seeded Gaussian range_noise (m) and dropout probability.)doc");
}

}  // namespace macronav::bind
