// Bindings for macronav/distance.hpp.
#include "macronav/distance.hpp"

#include "bind_common.hpp"

namespace macronav::bind {
void bind_distance(py::module_& m) {
  m.def(
      "distance_to_obstacle",
      [](const py::object& grid_obj, const py::object& unknown_obj, const py::object& border_obj) {
        ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
        const bool unknown_is_obstacle = flag_arg(unknown_obj, "unknown_is_obstacle");
        const bool border_is_obstacle = flag_arg(border_obj, "border_is_obstacle");
        py::array_t<float> out({static_cast<py::ssize_t>(grid.rows), static_cast<py::ssize_t>(grid.cols)});
        FloatView view{out.mutable_data(), grid.rows, grid.cols};
        DistanceOptions opts;
        opts.unknown_is_obstacle = unknown_is_obstacle;
        opts.border_is_obstacle = border_is_obstacle;
        {
          py::gil_scoped_release release;
          distance_to_obstacle(grid, view, opts);
        }
        return out;
      },
      py::arg("grid"), py::arg("unknown_is_obstacle") = true, py::arg("border_is_obstacle") = true,
      R"doc(Exact Euclidean distance from each cell centre to the nearest blocking cell centre.

Args:
    grid: int8 (H, W) occupancy grid, C-contiguous.
    unknown_is_obstacle: unknown cells (v < 0) block, as occupied cells (v >= 65) always do.
        Free and intermediate (25..64) cells never block.
    border_is_obstacle: the outside of the map blocks, as a ring of blocking cells around the grid
        (a cell in the first row is at most 1 from an obstacle), since a robot cannot leave the map.

Returns:
    float32 (H, W) distances in cells; 0 on blocking cells; +inf everywhere when nothing blocks
    (possible only with border_is_obstacle=False). Computed with OpenCV distanceTransform
    (DIST_L2, DIST_MASK_PRECISE), which is exact.
)doc");
}
}  // namespace macronav::bind
