#pragma once
/// Argument conversions shared by the bind_*.cpp files (bindings only): each raises ValueError
/// naming the argument and what was expected, like the Python package's own checks.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>

#include <string>

namespace ea::bindings::args {

namespace py = pybind11;

[[noreturn]] inline void value_error(const std::string& message) { throw py::value_error(message); }

inline std::string repr_of(const py::handle& v) { return py::repr(v).cast<std::string>(); }

/// (n,) float64 from any real array-like (the package's one vector check, energyaction._validate).
inline Eigen::VectorXd vec(const char* name, const py::handle& value, Eigen::Index n) {
  // Leaked on purpose: a static py::object would be released after the interpreter has finalised.
  static const py::object* check = new py::object(py::module_::import("energyaction._validate").attr("vector"));
  return (*check)(name, value, n).cast<Eigen::VectorXd>();
}

/// A real number (finiteness is the core's check); ValueError naming the argument otherwise.
inline double number(const char* name, const py::handle& value) {
  if (value.is_none() || py::isinstance<py::str>(value) || py::isinstance<py::bytes>(value))
    value_error(std::string(name) + ": expected a number, got " + repr_of(value));
  PyObject* f = PyNumber_Float(value.ptr());
  if (f == nullptr) {
    PyErr_Clear();
    value_error(std::string(name) + ": expected a real number, got " + repr_of(value));
  }
  const double x = PyFloat_AsDouble(f);
  Py_DECREF(f);
  return x;
}

inline bool is_integer(const py::handle& v) {
  static const py::object* integral = new py::object(py::module_::import("numbers").attr("Integral"));  // leaked
  return !PyBool_Check(v.ptr()) && py::isinstance(v, *integral);
}

/// A body id, or None where the core returns -1 (no such body).
inline py::object id_or_none(int id) { return id < 0 ? py::object(py::none()) : py::object(py::int_(id)); }

}  // namespace ea::bindings::args
