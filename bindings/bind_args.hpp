// Scalar argument checks and zero-copy vector outputs for the ray, frontier and graph bindings.
// Scalars are taken as py::object so that a wrong type raises TypeError naming the argument (pybind11's own
// overload error does not name it).
#pragma once

#include <Python.h>

#include <memory>
#include <string>
#include <vector>

#include "bind_common.hpp"

namespace macronav::bind {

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

/// Hands a vector to numpy without copying: the array owns the vector through a capsule.
template <class T>
py::array_t<T> vector_to_array(std::vector<T>&& values, std::vector<py::ssize_t> shape) {
  auto* owner = new std::vector<T>(std::move(values));
  py::capsule free_when_done(owner, [](void* p) { delete static_cast<std::vector<T>*>(p); });
  return py::array_t<T>(shape, owner->data(), free_when_done);
}

}  // namespace macronav::bind
