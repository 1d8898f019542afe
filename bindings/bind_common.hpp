// Argument validation shared by every binding file. Every check names the argument, so a Python user
// sees e.g. "belief: expected dtype int8, got float64" instead of a crash or a silent copy.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/stl.h>  // points_arg formats shapes through std::vector
#include <pybind11/pybind11.h>

#include <Python.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "macronav/grid.hpp"

namespace macronav::bind {

namespace py = pybind11;

inline std::string dtype_name(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

/// Casts `obj` to a numpy array without converting it (no copy). TypeError when it is not an ndarray.
inline py::array as_ndarray(const py::handle& obj, const char* name) {
  if (!py::isinstance<py::array>(obj))
    throw py::type_error(std::string(name) + ": expected a numpy.ndarray, got " +
                         py::str(py::type::of(obj).attr("__name__")).cast<std::string>());
  return py::reinterpret_borrow<py::array>(obj);
}

/// True when `a` has dtype `T`. Equivalence, not identity: unpickled arrays (e.g. from Ray workers) carry equal but
/// distinct dtype objects.
template <class T>
bool has_dtype(const py::array& a) {
  return py::detail::npy_api::get().PyArray_EquivTypes_(a.dtype().ptr(), py::dtype::of<T>().ptr());
}

/// Checks dtype, rank 2, C-contiguity and non-emptiness of a grid argument; returns a zero-copy view.
template <class T>
GridView<const T> grid_arg(const py::handle& obj, const char* name) {
  py::array a = as_ndarray(obj, name);
  if (!has_dtype<T>(a))
    throw py::type_error(std::string(name) + ": expected dtype " + py::str(py::dtype::of<T>()).cast<std::string>() +
                         ", got " + dtype_name(a));
  if (a.ndim() != 2)
    throw py::value_error(std::string(name) + ": expected a 2-D array (H, W), got " + std::to_string(a.ndim()) +
                          "-D");
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(std::string(name) + ": expected a C-contiguous array (use numpy.ascontiguousarray)");
  if (a.shape(0) <= 0 || a.shape(1) <= 0)
    throw py::value_error(std::string(name) + ": grid must be non-empty, got shape (" + std::to_string(a.shape(0)) +
                          ", " + std::to_string(a.shape(1)) + ")");
  if (a.shape(0) > (1 << 30) / 2 || a.shape(1) > (1 << 30) / 2)
    throw py::value_error(std::string(name) + ": grid is too large");
  return {static_cast<const T*>(a.data()), static_cast<int>(a.shape(0)), static_cast<int>(a.shape(1))};
}

/// As grid_arg, and also requires a writeable array; returns a mutable zero-copy view.
template <class T>
GridView<T> writable_grid_arg(const py::handle& obj, const char* name) {
  GridView<const T> v = grid_arg<T>(obj, name);
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.writeable()) throw py::value_error(std::string(name) + ": array must be writeable (it is updated in place)");
  return {const_cast<T*>(v.data), v.rows, v.cols};
}

inline ConstOccupancyView occupancy_arg(const py::handle& obj, const char* name) {
  return grid_arg<std::int8_t>(obj, name);
}
inline OccupancyView writable_occupancy_arg(const py::handle& obj, const char* name) {
  return writable_grid_arg<std::int8_t>(obj, name);
}

/// Converts `obj` to float64 like numpy would, but only from real numbers: complex values (whose imaginary part
/// a cast would drop), strings (which a cast would parse), booleans, objects and None are a TypeError naming
/// `name`. Returns an empty array when `obj` is not array-like at all (the caller words that error).
inline py::array_t<double, py::array::c_style | py::array::forcecast> real_float64_arg(const py::handle& obj,
                                                                                     const char* name) {
  py::array raw;
  try {
    raw = py::module_::import("numpy").attr("asarray")(obj);
  } catch (const py::error_already_set&) {
    return {};
  }
  const char kind = raw.dtype().kind();
  if (kind != 'i' && kind != 'u' && kind != 'f')
    throw py::type_error(std::string(name) + ": expected real numbers, got dtype " + dtype_name(raw) +
                         (kind == 'c' ? " (complex values are not cast)" : ""));
  try {
    return py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(raw);
  } catch (const py::error_already_set&) {
    return {};
  }
}

/// A true/false flag: Python bool or numpy.bool_ only (pybind11's bool would take None, and int casts hide typos).
inline bool flag_arg(const py::handle& obj, const char* name) {
  if (PyBool_Check(obj.ptr())) return obj.ptr() == Py_True;
  const py::object np_bool = py::module_::import("numpy").attr("bool_");
  if (py::isinstance(obj, np_bool)) return obj.attr("__bool__")().cast<bool>();
  throw py::type_error(std::string(name) + ": expected True or False, got " +
                       (obj.is_none() ? std::string("None")
                                      : py::str(py::type::of(obj).attr("__name__")).cast<std::string>()));
}

/// A point `(x, y)`: any sequence or array of two real numbers, both finite.
inline Point point_arg(const py::handle& obj, const char* name) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a = real_float64_arg(obj, name);
  if (!a || a.ndim() != 1 || a.shape(0) != 2) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": expected a point (x, y) of two numbers");
  }
  Point p(a.at(0), a.at(1));
  if (!std::isfinite(p.x()) || !std::isfinite(p.y()))
    throw py::value_error(std::string(name) + ": coordinates must be finite, got (" + std::to_string(p.x()) + ", " +
                          std::to_string(p.y()) + ")");
  return p;
}

/// As point_arg, and the point must lie inside the map area of `g`.
template <class T>
Point point_in_grid_arg(const py::handle& obj, const GridView<T>& g, const char* name) {
  Point p = point_arg(obj, name);
  if (!g.contains(p))
    throw py::value_error(std::string(name) + ": point (" + std::to_string(p.x()) + ", " + std::to_string(p.y()) +
                          ") lies outside the map [0, " + std::to_string(g.cols) + ") x [0, " +
                          std::to_string(g.rows) + ")");
  return p;
}

/// A float64 C-contiguous `(n, cols)` array converted from any real array (a copy only when the input is not
/// already one); TypeError / ValueError name `name`.
inline py::array_t<double> float64_rows_arg(const py::handle& obj, const char* name, int cols) {
  py::array_t<double, py::array::c_style | py::array::forcecast> a = real_float64_arg(obj, name);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": expected an (n, " + std::to_string(cols) + ") array of numbers");
  }
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw py::value_error(std::string(name) + ": expected shape (n, " + std::to_string(cols) + "), got " +
                          py::str(py::tuple(py::cast(std::vector<py::ssize_t>(a.shape(), a.shape() + a.ndim()))))
                              .cast<std::string>());
  return a;
}

/// An `(n, 2)` array of finite points (any real dtype; copied into Eigen points, which are small).
inline std::vector<Point> points_arg(const py::handle& obj, const char* name) {
  const py::array_t<double> a = float64_rows_arg(obj, name, 2);
  const py::ssize_t n = a.shape(0);
  std::vector<Point> pts(static_cast<std::size_t>(n));
  const double* d = a.data();
  for (py::ssize_t i = 0; i < n; ++i) {
    pts[i] = Point(d[2 * i], d[2 * i + 1]);
    if (!std::isfinite(pts[i].x()) || !std::isfinite(pts[i].y()))
      throw py::value_error(std::string(name) + ": row " + std::to_string(i) + " is not finite");
  }
  return pts;
}

/// Copies points into a new `(n, 2)` float64 array.
inline py::array_t<double> points_to_array(const std::vector<Point>& pts) {
  py::array_t<double> out({static_cast<py::ssize_t>(pts.size()), static_cast<py::ssize_t>(2)});
  auto m = out.mutable_unchecked<2>();
  for (std::size_t i = 0; i < pts.size(); ++i) {
    m(i, 0) = pts[i].x();
    m(i, 1) = pts[i].y();
  }
  return out;
}

/// Throws ValueError naming `name` unless `v > 0` (and finite).
inline void require_positive(double v, const char* name) {
  if (!(std::isfinite(v) && v > 0.0))
    throw py::value_error(std::string(name) + ": expected a positive finite number, got " + std::to_string(v));
}
/// Throws ValueError naming `name` unless `v >= 0` (and finite).
inline void require_non_negative(double v, const char* name) {
  if (!(std::isfinite(v) && v >= 0.0))
    throw py::value_error(std::string(name) + ": expected a non-negative finite number, got " + std::to_string(v));
}

/// A real number (Python int/float or numpy scalar, not bool or str). TypeError naming `name` otherwise.
inline double real_arg(const py::handle& obj, const char* name) {
  if (PyBool_Check(obj.ptr()) || PyUnicode_Check(obj.ptr()) || !PyNumber_Check(obj.ptr()))
    throw py::type_error(std::string(name) + ": expected a real number, got " +
                         py::str(py::type::of(obj).attr("__name__")).cast<std::string>());
  const double v = PyFloat_AsDouble(obj.ptr());
  if (v == -1.0 && PyErr_Occurred()) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": expected a real number");
  }
  return v;
}

/// An integer (Python int or numpy integer, not bool or float). TypeError naming `name` otherwise.
inline long long int_arg(const py::handle& obj, const char* name) {
  if (PyBool_Check(obj.ptr()) || !PyIndex_Check(obj.ptr()))
    throw py::type_error(std::string(name) + ": expected an integer, got " +
                         py::str(py::type::of(obj).attr("__name__")).cast<std::string>());
  int overflow = 0;
  py::object index = py::reinterpret_steal<py::object>(PyNumber_Index(obj.ptr()));
  if (!index) throw py::error_already_set();
  const long long v = PyLong_AsLongLongAndOverflow(index.ptr(), &overflow);
  if (overflow != 0) throw py::value_error(std::string(name) + ": integer out of range");
  return v;
}

/// An int in [lo, hi], ValueError naming `name` outside it.
inline int int_in_range_arg(const py::handle& obj, const char* name, long long lo, long long hi) {
  const long long v = int_arg(obj, name);
  if (v < lo || v > hi)
    throw py::value_error(std::string(name) + ": expected an integer in [" + std::to_string(lo) + ", " +
                          std::to_string(hi) + "], got " + std::to_string(v));
  return static_cast<int>(v);
}

/// A positive int, ValueError naming `name` otherwise.
inline int positive_int_arg(const py::handle& obj, const char* name) {
  return int_in_range_arg(obj, name, 1, std::numeric_limits<int>::max());
}

/// Hands a vector to numpy without copying: the array owns the vector through a capsule.
template <class T>
py::array_t<T> vector_to_array(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* owner = new std::vector<T>(std::move(values));
  py::capsule free_when_done(owner, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owner->data(), free_when_done);
}

}  // namespace macronav::bind
