// Bindings for macronav/frontiers.hpp: frontier mask and frontier clusters.
#include "macronav/frontiers.hpp"

#include <limits>

#include "bind_common.hpp"

namespace macronav::bind {

namespace {

/// Python-side result of frontiers(): numpy arrays owned by the object.
struct FrontiersPy {
  py::array_t<std::int32_t> cells, labels, sizes;
  py::array_t<double> centroids;
};

py::array_t<bool> frontier_mask_py(const py::object& belief_obj) {
  const ConstOccupancyView belief = occupancy_arg(belief_obj, "belief");
  py::array_t<bool> out({static_cast<py::ssize_t>(belief.rows), static_cast<py::ssize_t>(belief.cols)});
  static_assert(sizeof(bool) == 1, "numpy bool is one byte");
  auto* dst = reinterpret_cast<std::uint8_t*>(out.mutable_data());
  {
    py::gil_scoped_release release;
    frontier_mask(belief, dst);
  }
  return out;
}

FrontiersPy frontiers_py(const py::object& belief_obj, const py::object& min_size_obj) {
  const ConstOccupancyView belief = occupancy_arg(belief_obj, "belief");
  const int min_size = int_in_range_arg(min_size_obj, "min_cluster_size", 1, std::numeric_limits<int>::max());
  Frontiers f;
  {
    py::gil_scoped_release release;
    f = frontiers(belief, min_size);
  }
  const auto m = static_cast<py::ssize_t>(f.num_cells()), c = static_cast<py::ssize_t>(f.num_clusters());
  return {vector_to_array(std::move(f.cells), {m, 2}), vector_to_array(std::move(f.labels), {m}),
          vector_to_array(std::move(f.sizes), {c}), vector_to_array(std::move(f.centroids), {c, 2})};
}

}  // namespace

void bind_frontiers(py::module_& m) {
  py::class_<FrontiersPy>(m, "Frontiers", "Frontier clusters of a belief map (see ``frontiers``).")
      .def_readonly("cells", &FrontiersPy::cells, "int32 (M, 2) frontier cells (x, y) = (col, row), raster order")
      .def_readonly("labels", &FrontiersPy::labels, "int32 (M,) cluster of each cell, 0..C-1")
      .def_readonly("sizes", &FrontiersPy::sizes, "int32 (C,) cells per cluster")
      .def_readonly("centroids", &FrontiersPy::centroids,
                    "float64 (C, 2) mean (x, y) of the cluster's cell centres, in cell units")
      .def("__len__", [](const FrontiersPy& f) { return f.sizes.size(); }, "number of clusters C")
      .def("__repr__", [](const FrontiersPy& f) {
        return "Frontiers(cells=" + std::to_string(f.labels.size()) + ", clusters=" + std::to_string(f.sizes.size()) +
               ")";
      });
  m.def("frontier_mask", &frontier_mask_py, py::arg("belief"),
        R"doc(Frontier cells of ``belief`` (int8 (H, W)): known free with at least one unknown 8-neighbour.

Cells outside the map are not neighbours, so the map border alone makes no frontier. Returns bool (H, W).)doc");
  m.def("frontiers", &frontiers_py, py::arg("belief"), py::arg("min_cluster_size") = 1,
        R"doc(8-connected clusters of the frontier cells (OpenCV connected components).

Clusters smaller than ``min_cluster_size`` (>= 1) are dropped; clusters are numbered 0..C-1 in the raster order
of their first cell. Returns a ``Frontiers`` with ``cells`` int32 (M, 2) (x, y) in raster order, ``labels`` int32
(M,), ``sizes`` int32 (C,) and ``centroids`` float64 (C, 2) (mean cell centre (x, y)).)doc");
}

}  // namespace macronav::bind
