// Bindings for macronav/graph.hpp: kNN line-of-sight graphs.
#include "macronav/graph.hpp"

#include <limits>

#include "bind_common.hpp"

namespace macronav::bind {

namespace {

KnnMethod method_arg(const py::object& obj) {
  if (!py::isinstance<py::str>(obj)) throw py::type_error("method: expected 'auto', 'brute' or 'kdtree'");
  const std::string s = obj.cast<std::string>();
  if (s == "auto") return KnnMethod::kAuto;
  if (s == "brute") return KnnMethod::kBruteForce;
  if (s == "kdtree") return KnnMethod::kKdTree;
  throw py::value_error("method: expected 'auto', 'brute' or 'kdtree', got '" + s + "'");
}

py::array_t<std::int32_t> knn_graph_py(const py::object& points_obj, const py::object& k_obj,
                                       const py::object& grid_obj, const py::object& method_obj) {
  const std::vector<Point> points = points_arg(points_obj, "points");
  const int k = int_in_range_arg(k_obj, "k", 1, std::numeric_limits<int>::max());
  const ConstOccupancyView grid = occupancy_arg(grid_obj, "grid");
  const KnnMethod method = method_arg(method_obj);
  std::vector<std::array<std::int32_t, 2>> edges;
  {
    py::gil_scoped_release release;
    edges = knn_graph(points.data(), points.size(), k, grid, method);
  }
  std::vector<std::int32_t> flat(2 * edges.size());
  for (std::size_t e = 0; e < edges.size(); ++e) {
    flat[2 * e] = edges[e][0];
    flat[2 * e + 1] = edges[e][1];
  }
  return vector_to_array(std::move(flat), {static_cast<py::ssize_t>(edges.size()), 2});
}

py::array_t<std::int32_t> knn_neighbours_py(const py::object& points_obj, const py::object& k_obj,
                                            const py::object& method_obj) {
  const std::vector<Point> points = points_arg(points_obj, "points");
  const int k = int_in_range_arg(k_obj, "k", 1, std::numeric_limits<int>::max());
  const KnnMethod method = method_arg(method_obj);
  std::vector<std::int32_t> nbrs;
  {
    py::gil_scoped_release release;
    nbrs = knn_neighbours(points.data(), points.size(), k, method);
  }
  const auto n = static_cast<py::ssize_t>(points.size());
  const py::ssize_t kk = n == 0 ? 0 : static_cast<py::ssize_t>(nbrs.size()) / n;
  return vector_to_array(std::move(nbrs), {n, kk});
}

}  // namespace

void bind_graph(py::module_& m) {
  m.def("knn_graph", &knn_graph_py, py::arg("points"), py::arg("k"), py::arg("grid"), py::arg("method") = "auto",
        R"doc(kNN graph of ``points`` pruned by line of sight on ``grid``.

Args:
    points: (n, 2) real (x, y) in cell units, finite and within +-1e12 (ValueError otherwise).
    k: neighbours per point (>= 1; fewer when n - 1 < k).
    grid: int8 (H, W) belief; occupied and unknown cells block (``line_of_sight``).
    method: 'auto' (brute force up to 256 points, else nanoflann k-d tree), 'brute' or 'kdtree'; all identical.

Returns:
    int32 (E, 2) undirected edges (i, j), i < j, sorted: j among i's k nearest (ties to the smaller index) or the
    reverse, with line of sight between the two points.)doc");
  m.def("knn_neighbours", &knn_neighbours_py, py::arg("points"), py::arg("k"), py::arg("method") = "auto",
        R"doc(The min(k, n-1) nearest other points of each point: int32 (n, min(k, n-1)), nearest first, ties to the
smaller index. ValueError for non-finite points or a coordinate beyond +-1e12 cells.)doc");
}

}  // namespace macronav::bind
