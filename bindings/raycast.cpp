// Bindings for macronav/raycast.hpp: simulated LiDAR, line of sight and visibility counts.
#include "macronav/raycast.hpp"

#include <limits>

#include "bind_common.hpp"

namespace macronav::bind {

namespace {

// The most beams one scan may have, the same for simulate_scan and cast_rays (more would only exhaust memory).
constexpr long long kMaxBeams = 1 << 24;

int simulate_scan_py(const py::object& truth_obj, const py::object& belief_obj, const py::object& origin_obj,
                     const py::object& max_range_obj, const py::object& n_beams_obj) {
  const ConstOccupancyView truth = occupancy_arg(truth_obj, "truth");
  const OccupancyView belief = writable_occupancy_arg(belief_obj, "belief");
  if (belief.rows != truth.rows || belief.cols != truth.cols)
    throw py::value_error("belief: shape (" + std::to_string(belief.rows) + ", " + std::to_string(belief.cols) +
                          ") must match truth (" + std::to_string(truth.rows) + ", " + std::to_string(truth.cols) +
                          ")");
  const Point origin = point_in_grid_arg(origin_obj, truth, "origin");
  const double max_range = real_arg(max_range_obj, "max_range");
  require_non_negative(max_range, "max_range");
  const int n_beams = int_in_range_arg(n_beams_obj, "n_beams", 1, kMaxBeams);
  py::gil_scoped_release release;
  return simulate_scan(truth, belief, origin, max_range, n_beams);
}

py::tuple cast_rays_py(const py::object& truth_obj, const py::object& origin_obj, const py::object& max_range_obj,
                       const py::object& n_beams_obj, const py::object& noise_obj, const py::object& dropout_obj,
                       const py::object& seed_obj) {
  const ConstOccupancyView truth = occupancy_arg(truth_obj, "truth");
  const Point origin = point_in_grid_arg(origin_obj, truth, "origin");
  const double max_range = real_arg(max_range_obj, "max_range");
  require_non_negative(max_range, "max_range");
  RayCastOptions options;
  options.n_beams = int_in_range_arg(n_beams_obj, "n_beams", 1, kMaxBeams);
  options.range_noise = real_arg(noise_obj, "range_noise");
  require_non_negative(options.range_noise, "range_noise");
  options.dropout = real_arg(dropout_obj, "dropout");
  if (!(options.dropout >= 0.0 && options.dropout <= 1.0))
    throw py::value_error("dropout: expected a probability in [0, 1], got " + std::to_string(options.dropout));
  const long long seed = int_arg(seed_obj, "seed");
  if (seed < 0) throw py::value_error("seed: expected a non-negative integer, got " + std::to_string(seed));
  options.seed = static_cast<std::uint64_t>(seed);
  py::array_t<double> ranges(options.n_beams);
  py::array_t<bool> hits(options.n_beams);
  double* r = ranges.mutable_data();
  bool* h = hits.mutable_data();
  {
    py::gil_scoped_release release;
    cast_rays(truth, origin, max_range, options, r, h);
  }
  return py::make_tuple(ranges, hits);
}

bool line_of_sight_py(const py::object& grid_obj, const py::object& a_obj, const py::object& b_obj) {
  const ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
  const Point a = point_arg(a_obj, "a"), b = point_arg(b_obj, "b");
  py::gil_scoped_release release;
  return line_of_sight(grid, a, b);
}

py::array_t<bool> line_of_sight_many_py(const py::object& grid_obj, const py::object& a_obj,
                                        const py::object& b_obj) {
  const ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
  const std::vector<Point> a = points_arg(a_obj, "a"), b = points_arg(b_obj, "b");
  if (a.size() != b.size())
    throw py::value_error("b: expected as many points as a (" + std::to_string(a.size()) + "), got " +
                          std::to_string(b.size()));
  py::array_t<bool> out(static_cast<py::ssize_t>(a.size()));
  bool* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    line_of_sight_many(grid, a.data(), b.data(), a.size(), o);
  }
  return out;
}

py::array_t<std::int32_t> count_visible_py(const py::object& grid_obj, const py::object& points_obj,
                                           const py::object& targets_obj, const py::object& max_range_obj) {
  const ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
  const std::vector<Point> points = points_arg(points_obj, "points");
  const std::vector<Point> targets = points_arg(targets_obj, "targets");
  const double max_range = real_arg(max_range_obj, "max_range");
  require_non_negative(max_range, "max_range");
  py::array_t<std::int32_t> out(static_cast<py::ssize_t>(points.size()));
  std::int32_t* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    count_visible(grid, points.data(), points.size(), targets.data(), targets.size(), max_range, o);
  }
  return out;
}

py::array_t<std::int32_t> count_visible_mask_py(const py::object& grid_obj, const py::object& points_obj,
                                                const py::object& mask_obj, const py::object& max_range_obj) {
  const ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
  const std::vector<Point> points = points_arg(points_obj, "points");
  // bool (a numpy mask such as frontier_mask's) or uint8; both are one byte a cell, nonzero = target.
  const py::array mask_array = as_ndarray(mask_obj, "mask");
  GridView<const std::uint8_t> mask;
  if (has_dtype<bool>(mask_array)) {
    const GridView<const bool> m = grid_arg<bool>(mask_obj, "mask");
    mask = {reinterpret_cast<const std::uint8_t*>(m.data), m.rows, m.cols};
  } else if (has_dtype<std::uint8_t>(mask_array)) {
    mask = grid_arg<std::uint8_t>(mask_obj, "mask");
  } else {
    throw py::type_error("mask: expected dtype bool or uint8, got " + dtype_name(mask_array));
  }
  const double max_range = real_arg(max_range_obj, "max_range");
  require_non_negative(max_range, "max_range");
  py::array_t<std::int32_t> out(static_cast<py::ssize_t>(points.size()));
  std::int32_t* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    count_visible_mask(grid, points.data(), points.size(), mask, max_range, o);
  }
  return out;
}

}  // namespace

void bind_raycast(py::module_& m) {
  m.def("simulate_scan", &simulate_scan_py, py::arg("truth"), py::arg("belief"), py::arg("origin"),
        py::arg("max_range"), py::arg("n_beams") = 720,
        R"doc(Simulated 2-D LiDAR scan from ``origin`` on ``truth``, written into ``belief`` in place.

All beams start at the centre of the cell containing ``origin`` (its sub-cell position is not used). Beam ``i``
leaves at angle ``2*pi*i/n_beams`` (from +x towards +y; multiples of 45 degrees exact) and covers the supercover
cells of the segment ``(0.5, 0.5) -> (0.5, 0.5) + r*(cos, sin)`` shifted by the origin cell, with
``r = min(max_range, hypot(W, H) + 2)``. Free truth cells are written FREE, the first occupied cell is written
OCCUPIED and ends the beam; beams also end (unwritten) at the map border and at unknown/uncertain truth cells, so
they never see through walls.

Args:
    truth: int8 (H, W) ground truth, C-contiguous (not modified unless it is ``belief``).
    belief: int8 (H, W) writeable belief, updated in place.
    origin: (x, y) in cell units, inside the map; the beams start at the centre of its cell.
    max_range: beam length in cells (>= 0).
    n_beams: number of beams (1 .. 2**24).

Returns:
    int: number of belief cells whose value changed.)doc");
  m.def("cast_rays", &cast_rays_py, py::arg("truth"), py::arg("origin"), py::arg("max_range"),
        py::arg("n_beams") = 720, py::arg("range_noise") = 0.0, py::arg("dropout") = 0.0, py::arg("seed") = 0,
        R"doc(Ranges of simulated beams (the beam geometry of ``simulate_scan``) on ``truth``.

A beam that enters an occupied cell reports the distance from ``origin`` to where it enters it, with hit=True, plus
seeded Gaussian noise of std ``range_noise`` cells clamped to [0, max_range]. Otherwise it reports ``max_range`` or
the distance to the map border / an unknown truth cell, with hit=False. With probability ``dropout`` a beam is
dropped: range NaN, hit=False.

Returns:
    (ranges float64 (n_beams,), hit bool (n_beams,)).)doc");
  m.def("line_of_sight", &line_of_sight_py, py::arg("grid"), py::arg("a"), py::arg("b"),
        R"doc(True when the segment ``a -> b`` crosses only free cells of ``grid`` (int8 (H, W)).

Supercover traversal in exact integer arithmetic on a 1/65536-cell lattice: every cell the segment passes through
counts, and all four cells around a corner it passes exactly through, so it cannot slip between two diagonal
walls. Unknown and occupied cells block; points outside the map give False. Symmetric in ``a`` and ``b``.)doc");
  m.def("line_of_sight_many", &line_of_sight_many_py, py::arg("grid"), py::arg("a"), py::arg("b"),
        R"doc(Batched ``line_of_sight``: a, b are (n, 2) float (x, y) arrays; returns bool (n,).)doc");
  m.def("count_visible", &count_visible_py, py::arg("grid"), py::arg("points"), py::arg("targets"),
        py::arg("max_range"),
        R"doc(Node utility: for each point, how many targets are within ``max_range`` and in line of sight.

Args:
    grid: int8 (H, W) belief.
    points: (n, 2) float (x, y) viewpoints in cell units.
    targets: (m, 2) (x, y) target cells, e.g. ``frontiers(belief).cells``; a target stands for the cell containing
        it, whose centre must be within ``max_range`` of the point and visible by ``line_of_sight``.
    max_range: range in cells (>= 0).

Returns:
    int32 (n,) counts; exactly ``sum_j line_of_sight(grid, p, centre_j) and |centre_j - p| <= max_range``.)doc");
  m.def("count_visible_mask", &count_visible_mask_py, py::arg("grid"), py::arg("points"), py::arg("mask"),
        py::arg("max_range"),
        R"doc(``count_visible`` with the targets given as a mask: for each point, how many cells with a nonzero
``mask`` value have their centre within ``max_range`` and in line of sight.

Equals ``count_visible(grid, points, cells, max_range)`` with ``cells`` the (col, row) of every nonzero mask cell,
without building that list: only the mask cells within range of the points are read.

Args:
    grid: int8 (H, W) belief.
    points: (n, 2) float (x, y) viewpoints in cell units; points outside the map see nothing.
    mask: bool or uint8 (H, W), C-contiguous, the target cells (e.g. ``frontier_mask(belief)``).
    max_range: range in cells (>= 0).

Returns:
    int32 (n,) counts.)doc");
}

}  // namespace macronav::bind
