// Bindings for macronav/geodesic.hpp.
#include "macronav/geodesic.hpp"
#include "bind_common.hpp"

namespace macronav::bind {
namespace {
GeodesicOptions geodesic_options_arg(const py::object& unknown_obj, const py::object& clearance_obj) {
  GeodesicOptions opts;
  opts.unknown_is_free = flag_arg(unknown_obj, "unknown_is_free");
  opts.clearance = real_arg(clearance_obj, "clearance");
  require_non_negative(opts.clearance, "clearance");
  return opts;
}
}  // namespace

void bind_geodesic(py::module_& m) {
  m.def(
      "geodesic_field",
      [](const py::object& grid_obj, const py::object& goal_obj, const py::object& unknown_obj,
         const py::object& clearance_obj) {
        ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
        const Point goal = point_in_grid_arg(goal_obj, grid, "goal");
        const GeodesicOptions opts = geodesic_options_arg(unknown_obj, clearance_obj);
        py::array_t<float> out({static_cast<py::ssize_t>(grid.rows), static_cast<py::ssize_t>(grid.cols)});
        FloatView view{out.mutable_data(), grid.rows, grid.cols};
        {
          py::gil_scoped_release release;
          geodesic_field(grid, goal, view, opts);
        }
        return out;
      },
      py::arg("grid"), py::arg("goal"), py::arg("unknown_is_free") = false, py::arg("clearance") = 0.0,
      R"doc(Shortest collision-free path length (cells) from every cell centre to `goal`.

Traversable cells: known free (0 <= v < 25), plus unknown (v < 0) when `unknown_is_free`; occupied and
intermediate (25..64) cells block. With `clearance` > 0, cells whose distance_to_obstacle (obstacles:
occupied, unknown unless unknown_is_free, and the map border) is below it block too; the goal cell stays
a source if traversable. Second-order fast marching over the 4-neighbourhood, seeded with exact
Euclidean distances within 3 cells of the goal; on an open map it is well within 1% of the Euclidean
distance (the tests measure it).

Args:
    grid: int8 (H, W) occupancy grid.
    goal: (x, y) in cell units, inside the map.
    unknown_is_free: treat unknown cells as traversable (optimistic planning).
    clearance: robot clearance in cells, >= 0.

Returns:
    float32 (H, W); +inf on blocked and unreachable cells (everywhere if the goal cell is blocked).
)doc");

  m.def(
      "geodesic_field_to",
      [](const py::object& grid_obj, const py::object& goal_obj, const py::object& targets_obj,
         const py::object& margin_obj, const py::object& unknown_obj, const py::object& clearance_obj) {
        ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
        const Point goal = point_in_grid_arg(goal_obj, grid, "goal");
        const std::vector<Point> targets = points_arg(targets_obj, "targets");
        const double margin = real_arg(margin_obj, "margin");
        require_non_negative(margin, "margin");
        const GeodesicOptions opts = geodesic_options_arg(unknown_obj, clearance_obj);
        py::array_t<float> out({static_cast<py::ssize_t>(grid.rows), static_cast<py::ssize_t>(grid.cols)});
        FloatView view{out.mutable_data(), grid.rows, grid.cols};
        GeodesicReach reach;
        {
          py::gil_scoped_release release;
          reach = geodesic_field_to(grid, goal, targets, margin, view, opts);
        }
        return py::make_tuple(out, reach.complete);
      },
      py::arg("grid"), py::arg("goal"), py::arg("targets"), py::arg("margin") = 0.0,
      py::arg("unknown_is_free") = false, py::arg("clearance") = 0.0,
      R"doc(geodesic_field, marching only as far as `targets` need.

The march stops once the cell of every traversable target is accepted and the front has passed `margin`
cells beyond the largest of their values. Accepted cells hold exactly geodesic_field's values (fast
marching never revises an accepted cell); the others are +inf, which means unreachable only when
`complete` is True (a target that cannot be reached makes the march run to the end). The cost grows with
the area within the targets' distance of the goal rather than with the map.

Args:
    grid, goal, unknown_is_free, clearance: as for geodesic_field.
    targets: float (n, 2) points (x, y) in cell units inside the map, whose cells must be computed.
    margin: cells to march on past the farthest target, >= 0 (so that nearby later queries are covered).

Returns:
    (field, complete): float32 (H, W), and whether every reachable cell was computed.
)doc");

  m.def(
      "coarsen_obstacles",
      [](const py::object& grid_obj, const py::object& factor_obj) {
        ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
        const int factor = int_in_range_arg(factor_obj, "factor", 1, kMaxCoarsenFactor);
        OccupancyGrid coarse;
        {
          py::gil_scoped_release release;
          coarse = coarsen_obstacles(grid, factor);
        }
        return vector_to_array(std::move(coarse.storage()), {coarse.rows(), coarse.cols()});
      },
      py::arg("grid"), py::arg("factor"),
      R"doc(Obstacle max-pool for planning on blocks of `factor x factor` cells.

A block is occupied (100) when any of its cells is occupied (v >= 65), and unknown (-1) otherwise, so
geodesic_field(..., unknown_is_free=True) plans through it with a margin of up to a block from walls.
Blocks past the map edge count their missing cells as free.

Args:
    grid: int8 (H, W) occupancy grid.
    factor: block side in cells, 1..4096.

Returns:
    int8 (ceil(H / factor), ceil(W / factor)).
)doc");

  m.def(
      "shortest_path",
      [](const py::object& field_obj, const py::object& start_obj, const py::object& goal_obj) {
        ConstFloatView field = grid_arg<float>(field_obj, "field");
        const Point start = point_in_grid_arg(start_obj, field, "start");
        std::optional<Point> goal;
        if (!goal_obj.is_none()) goal = point_in_grid_arg(goal_obj, field, "goal");
        std::vector<Point> path;
        {
          py::gil_scoped_release release;
          path = shortest_path(field, start, goal);
        }
        return points_to_array(path);
      },
      py::arg("field"), py::arg("start"), py::arg("goal") = py::none(),
      R"doc(Polyline from `start` down a distance field (e.g. geodesic_field) to its minimum.

Steepest descent over the 8 neighbours (diagonal steps only when both side cells are finite), then
string pulling: consecutive points have line of sight through finite cells (supercover test, no slipping
between diagonal obstacles). Vertices between the ends are cell centres.

Args:
    field: float32 (H, W); non-finite cells are obstacles.
    start: (x, y) in cell units, inside the map, on a finite cell.
    goal: optional (x, y); must lie in the cell where descent ends (the goal cell of geodesic_field),
        and then ends the path instead of that cell's centre.

Returns:
    float64 (m, 2) points (x, y), starting at `start`; a single point when start lies in the final cell
    (and no different goal is given).

Raises:
    ValueError: when the start cell is not finite (unreachable), naming `start`.
)doc");

  m.def(
      "path_length",
      [](const py::object& points_obj) { return path_length(points_arg(points_obj, "points")); },
      py::arg("points"), "Total length (cells) of an (m, 2) polyline; 0 for fewer than two points.");
}
}  // namespace macronav::bind
