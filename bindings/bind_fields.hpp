// Small argument helpers for the field bindings (distance, sampling, geodesic, context).
#pragma once

#include <cstdint>
#include <limits>
#include <string>

#include "bind_common.hpp"

namespace macronav::bind {

/// An integer argument (Python int or numpy integer; bool and float are rejected with TypeError).
inline long long integer_arg(const py::handle& obj, const char* name) {
  if (PyBool_Check(obj.ptr()) || !PyIndex_Check(obj.ptr()))
    throw py::type_error(std::string(name) + ": expected an integer, got " +
                         py::str(py::type::of(obj).attr("__name__")).cast<std::string>());
  py::int_ value = py::reinterpret_steal<py::int_>(PyNumber_Index(obj.ptr()));
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(value.ptr(), &overflow);
  if (overflow != 0) throw py::value_error(std::string(name) + ": integer out of range");
  return v;
}

/// A positive `int` argument (ValueError naming it unless 1 <= v <= INT_MAX).
inline int positive_int_arg(const py::handle& obj, const char* name) {
  const long long v = integer_arg(obj, name);
  if (v <= 0 || v > std::numeric_limits<int>::max())
    throw py::value_error(std::string(name) + ": expected a positive integer, got " + std::to_string(v));
  return static_cast<int>(v);
}

/// A real number argument (int or float), as a double; TypeError otherwise (NaN/inf are checked by callers).
inline double real_arg(const py::handle& obj, const char* name) {
  if (PyBool_Check(obj.ptr()) || !(PyFloat_Check(obj.ptr()) || PyIndex_Check(obj.ptr()) ||
                                   py::isinstance(obj, py::module_::import("numpy").attr("floating"))))
    throw py::type_error(std::string(name) + ": expected a real number, got " +
                         py::str(py::type::of(obj).attr("__name__")).cast<std::string>());
  return PyFloat_AsDouble(obj.ptr());
}

/// points_arg, with the shape of an ndarray checked first (points_arg's own shape message needs
/// pybind11/stl.h, which bind_common.hpp does not include).
inline std::vector<Point> points_array_arg(const py::handle& obj, const char* name) {
  if (py::isinstance<py::array>(obj)) {
    py::array a = py::reinterpret_borrow<py::array>(obj);
    if (a.ndim() != 2 || a.shape(a.ndim() - 1) != 2) {
      std::string shape = "(";
      for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
      throw py::value_error(std::string(name) + ": expected shape (n, 2), got " + shape + (a.ndim() == 1 ? ",)" : ")"));
    }
  }
  return points_arg(obj, name);
}

}  // namespace macronav::bind
