// Bindings for macronav/context.hpp.
#include "macronav/context.hpp"
#include "bind_common.hpp"

namespace macronav::bind {
void bind_context(py::module_& m) {
  m.def(
      "render_context",
      [](const py::object& belief_obj, const py::object& center_obj, const py::object& window_obj,
         const py::object& size_obj, const py::object& keep_obj) {
        ConstOccupancyView belief = occupancy_arg(belief_obj, "belief");
        const Point center = point_in_grid_arg(center_obj, belief, "center");
        const int window = positive_int_arg(window_obj, "window");
        const int size = positive_int_arg(size_obj, "size");
        const bool keep_obstacles = flag_arg(keep_obj, "keep_obstacles");
        if (window > kMaxContextSide) throw py::value_error("window: at most " + std::to_string(kMaxContextSide));
        if (size > kMaxContextSide) throw py::value_error("size: at most " + std::to_string(kMaxContextSide));
        py::array_t<float> out({static_cast<py::ssize_t>(size), static_cast<py::ssize_t>(size)});
        float* data = out.mutable_data();
        {
          py::gil_scoped_release release;
          render_context(belief, center, window, size, data, keep_obstacles);
        }
        return out;
      },
      py::arg("belief"), py::arg("center"), py::arg("window"), py::arg("size"), py::arg("keep_obstacles") = false,
      R"doc(Robot-centred context image: a square belief window, area-resampled.

The window holds `window x window` cells starting at round(center - window / 2) on each axis (snapped to
whole cells, so off-centre by at most half a cell). Cells map to free +1, occupied -1, unknown 0;
intermediate probabilities (25..64) are 0 too, and cells outside the map count as unknown (0). The window
is area-resampled to `size x size`, as OpenCV INTER_AREA does: each pixel is the area-weighted mean of
the cells under it, downsampling or upsampling (an integer factor gives block means / repeated cells).
Only the window is read. With `keep_obstacles`, every pixel whose footprint holds an occupied cell
is -1, so thin walls survive the downsampling: any occupied cell of the block for an integer factor,
an occupied area share above 1e-6 of the pixel otherwise.

Args:
    belief: int8 (H, W) occupancy grid.
    center: (x, y) in cell units, inside the map.
    window: window side in cells, 1..4096.
    size: output side in pixels, 1..4096.
    keep_obstacles: mark pixels that hold an occupied cell -1 (see above).

Returns:
    float32 (size, size) in [-1, 1], row = y.
)doc");
}
}  // namespace macronav::bind
