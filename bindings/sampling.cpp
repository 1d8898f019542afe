// Bindings for macronav/sampling.hpp.
#include "macronav/sampling.hpp"
#include "bind_common.hpp"

namespace macronav::bind {
void bind_sampling(py::module_& m) {
  m.def(
      "sample_waypoints",
      [](const py::object& belief_obj, const py::object& center_obj, const py::object& radius_obj,
         const py::object& k_obj, const py::object& clearance_obj, const py::object& seed_obj) {
        ConstOccupancyView belief = occupancy_arg(belief_obj, "belief");
        SamplingOptions opts;
        const Point center = point_in_grid_arg(center_obj, belief, "center");
        opts.radius = real_arg(radius_obj, "radius");
        require_non_negative(opts.radius, "radius");
        opts.k = positive_int_arg(k_obj, "k");
        opts.clearance = real_arg(clearance_obj, "clearance");
        require_non_negative(opts.clearance, "clearance");
        const long long seed = int_arg(seed_obj, "seed");
        if (seed < 0) throw py::value_error("seed: expected a non-negative integer, got " + std::to_string(seed));
        opts.seed = static_cast<std::uint64_t>(seed);
        std::vector<Point> points;
        {
          py::gil_scoped_release release;
          points = sample_waypoints(belief, center, opts);
        }
        return points_to_array(points);
      },
      py::arg("belief"), py::arg("center"), py::arg("radius"), py::arg("k"), py::arg("clearance") = 0.0,
      py::arg("seed") = 0,
      R"doc(Up to k distinct collision-free waypoints, uniform over the reachable free cells of a disk.

A candidate cell has its centre within `radius` of `center`, is known free (0 <= v < 25), has
distance_to_obstacle >= `clearance` (unknown cells and the map border count as obstacles), and is
4-connected to the centre's cell through candidate cells inside the disk. The flood fill starts at the
centre's cell whatever it holds (the robot stands there, so it may lack clearance); that cell is returned
only when it is a candidate itself. Only the disk's bounding box plus a clearance margin is read.

Args:
    belief: int8 (H, W) occupancy grid.
    center: (x, y) robot position in cell units, inside the map.
    radius: disk radius in cells, >= 0.
    k: most points returned, >= 1.
    clearance: minimum clearance in cells, >= 0.
    seed: non-negative integer; the same seed gives the same points on every machine
        (SplitMix64 and a partial Fisher-Yates shuffle of the row-major candidate list).

Returns:
    float64 (k', 2) cell centres (x, y) in draw order; k' < k only when fewer candidates exist.
)doc");
}
}  // namespace macronav::bind
