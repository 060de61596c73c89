#pragma once
/// Binding of plain parameter structs (energy::CoordinationParams, energy::GammaSchedule) as the
/// Python API itself: keyword (or positional, in field order) construction over the struct's C++
/// defaults, per-field conversion errors naming the field, T::validate() on construction and on
/// every assignment (a failed assignment leaves the object unchanged), value equality, a repr that
/// round-trips, pickling, replace(**changes), to_dict() and fields(). Bindings only, never the core.
#include <pybind11/pybind11.h>

#include <cmath>
#include <functional>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace ea::bindings {

namespace py = pybind11;

/// One field of a bound struct: its Python name, docstring, and conversions.
template <class T>
struct ValueField {
  std::string name;
  std::string doc;
  std::function<py::object(const T&)> get;
  /// Converts and stores a Python value; throws py::value_error naming the field.
  std::function<void(T&, const py::handle&)> set;
};

namespace value_detail {

inline bool is_bool(const py::handle& v) {
  if (PyBool_Check(v.ptr())) return true;
  const py::object numpy_bool = py::module_::import("numpy").attr("bool_");
  return py::isinstance(v, numpy_bool);
}

inline std::string repr_of(const py::handle& v) { return py::repr(v).cast<std::string>(); }

}  // namespace value_detail

/// A real number (int, float or numpy scalar; not bool); finite unless allow_inf (then ±inf too).
inline double to_real(const std::string& name, const py::handle& v, bool allow_inf = false) {
  const py::object real_type = py::module_::import("numbers").attr("Real");
  if (value_detail::is_bool(v) || !py::isinstance(v, real_type))
    throw py::value_error(name + ": expected a real number, got " + value_detail::repr_of(v));
  const double x = v.cast<double>();
  if (std::isnan(x) || (!allow_inf && std::isinf(x)))
    throw py::value_error(name + ": expected a finite number, got " + value_detail::repr_of(v));
  return x;
}

/// An integer (int or numpy integer; not bool) within the C++ int range.
inline int to_int(const std::string& name, const py::handle& v) {
  const py::object integral_type = py::module_::import("numbers").attr("Integral");
  if (value_detail::is_bool(v) || !py::isinstance(v, integral_type))
    throw py::value_error(name + ": expected an integer, got " + value_detail::repr_of(v));
  const py::object index = py::reinterpret_steal<py::object>(PyNumber_Index(v.ptr()));
  if (!index) throw py::error_already_set();
  int overflow = 0;
  const long long x = PyLong_AsLongLongAndOverflow(index.ptr(), &overflow);
  if (overflow != 0 || x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max())
    throw py::value_error(name + ": expected an integer within the C++ int range, got " + value_detail::repr_of(v));
  return static_cast<int>(x);
}

/// A field of type double (member pointer), converted with to_real.
template <class T>
ValueField<T> real_field(const char* name, double T::*member, const char* doc, bool allow_inf = false) {
  const std::string n = name;
  return {n, doc, [member](const T& t) { return py::object(py::float_(t.*member)); },
          [n, member, allow_inf](T& t, const py::handle& v) { t.*member = to_real(n, v, allow_inf); }};
}

/// A field of type int (member pointer), converted with to_int.
template <class T>
ValueField<T> int_field(const char* name, int T::*member, const char* doc) {
  const std::string n = name;
  return {n, doc, [member](const T& t) { return py::object(py::int_(t.*member)); },
          [n, member](T& t, const py::handle& v) { t.*member = to_int(n, v); }};
}

/// Binds T (default-constructible, copyable, with `void validate() const` throwing
/// std::invalid_argument) as a value type with the given fields. frozen: read-only fields and a
/// hash (immutable, like a frozen dataclass); else assignable fields and no hash (like a dataclass).
/// The class docstring is `doc` followed by the list of fields with their C++ defaults.
template <class T>
py::class_<T> bind_value_struct(py::module_& m, const char* class_name, const std::string& doc,
                                std::vector<ValueField<T>> fields_in, bool frozen) {
  using Fields = std::vector<ValueField<T>>;
  const auto fields = std::make_shared<const Fields>(std::move(fields_in));
  const std::string cls_name = class_name;

  const T defaults{};
  std::string full_doc = doc + "\n\nFields (C++ default):\n";
  for (const auto& f : *fields) full_doc += "    " + f.name + " = " + value_detail::repr_of(f.get(defaults)) + "\n";

  auto set_from = [fields, cls_name](T& t, const py::tuple& args, const py::dict& kwargs) {
    if (args.size() > fields->size())
      throw py::type_error(cls_name + "() takes at most " + std::to_string(fields->size()) +
                           " positional arguments, got " + std::to_string(args.size()));
    std::vector<bool> given(fields->size(), false);
    for (size_t i = 0; i < args.size(); ++i) {
      (*fields)[i].set(t, args[i]);
      given[i] = true;
    }
    for (const auto& item : kwargs) {
      const std::string key = item.first.cast<std::string>();
      size_t i = 0;
      while (i < fields->size() && (*fields)[i].name != key) ++i;
      if (i == fields->size()) throw py::type_error(cls_name + "() got an unexpected keyword argument '" + key + "'");
      if (given[i]) throw py::type_error(cls_name + "() got multiple values for argument '" + key + "'");
      (*fields)[i].set(t, item.second);
      given[i] = true;
    }
    t.validate();
  };
  auto to_dict = [fields](const T& t) {
    py::dict d;
    for (const auto& f : *fields) d[py::str(f.name)] = f.get(t);
    return d;
  };

  py::class_<T> cls(m, class_name, full_doc.c_str());
  cls.def(py::init([set_from](const py::args& args, const py::kwargs& kwargs) {
            T t{};
            set_from(t, args, kwargs);
            return t;
          }),
          "Fields by keyword (or position, in field order); the others keep their defaults.");
  for (const auto& f : *fields) {
    if (frozen) {
      cls.def_property_readonly(f.name.c_str(), f.get, f.doc.c_str());
    } else {
      const auto set = f.set;
      cls.def_property(
          f.name.c_str(), f.get,
          [set](T& t, const py::object& v) {
            T changed = t;
            set(changed, v);
            changed.validate();
            t = changed;
          },
          f.doc.c_str());
    }
  }
  cls.def_static(
      "fields", [fields]() {
        py::tuple names(fields->size());
        for (size_t i = 0; i < fields->size(); ++i) names[i] = py::str((*fields)[i].name);
        return names;
      },
      "Field names, in constructor order.");
  cls.def("to_dict", to_dict, "{field: value}.");
  cls.def(
      "replace",
      [set_from](const T& t, const py::kwargs& changes) {
        T out = t;
        set_from(out, py::tuple(), changes);
        return out;
      },
      "A copy with the given fields changed (validated).");
  cls.def("validate", &T::validate, "Raises ValueError naming the first invalid field.");
  cls.def(
      "__eq__",
      [to_dict](const T& a, const py::object& b) -> py::object {
        if (!py::isinstance<T>(b)) return py::reinterpret_borrow<py::object>(Py_NotImplemented);
        return py::bool_(to_dict(a).equal(to_dict(b.cast<const T&>())));
      },
      py::is_operator());
  if (frozen) {
    cls.def("__hash__", [to_dict](const T& t) {
      py::list values;
      for (const auto& item : to_dict(t)) values.append(item.second);
      return py::hash(py::tuple(values));
    });
  } else {
    cls.attr("__hash__") = py::none();
  }
  cls.def("__repr__", [fields, cls_name](const T& t) {
    std::string s = cls_name + "(";
    for (size_t i = 0; i < fields->size(); ++i)
      s += (i ? ", " : "") + (*fields)[i].name + "=" + value_detail::repr_of((*fields)[i].get(t));
    return s + ")";
  });
  cls.def("__copy__", [](const T& t) { return T(t); });
  cls.def("__deepcopy__", [](const T& t, const py::object&) { return T(t); }, py::arg("memo"));
  cls.def(py::pickle([to_dict](const T& t) { return to_dict(t); },
                     [set_from](const py::dict& state) {
                       T t{};
                       set_from(t, py::tuple(), state);
                       return t;
                     }));
  return cls;
}

}  // namespace ea::bindings
