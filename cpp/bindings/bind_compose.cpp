// energyaction._core.compose: the bimanual ComposedField (DESIGN §3).
#include <pybind11/pybind11.h>

#include "bindings/field_binding.hpp"
#include "compose/composed_field.hpp"

namespace py = pybind11;
using ea::compose::ComposedField;
using ea::denoise::Field;

namespace {
py::object field_or_none(const ea::denoise::FieldPtr& f) {
  if (!f) return py::none();
  auto mutable_ptr = std::const_pointer_cast<Field>(f);
  if (auto pf = std::dynamic_pointer_cast<ea::bindings::PythonField>(mutable_ptr)) return pf->wrapped();
  return py::cast(mutable_ptr);
}
}  // namespace

void bind_compose(py::module_& m) {
  m.doc() = "Composition of arm fields into a bimanual field (DESIGN §3)";
  py::class_<ComposedField, Field, std::shared_ptr<ComposedField>>(m, "ComposedField")
      .def(py::init([](const py::object& left, const py::object& right, const py::object& prior, double w_left,
                       double w_right) {
             if (left.is_none()) throw std::invalid_argument("left: expected a field, got None");
             if (right.is_none()) throw std::invalid_argument("right: expected a field, got None");
             return std::make_shared<ComposedField>(ea::bindings::as_field(left), ea::bindings::as_field(right),
                                                    prior.is_none() ? nullptr : ea::bindings::as_field(prior), w_left,
                                                    w_right);
           }),
           py::arg("left"), py::arg("right"), py::arg("prior") = py::none(), py::arg("w_left") = 1.0,
           py::arg("w_right") = 1.0)
      .def_property_readonly("left", [](const ComposedField& c) { return field_or_none(c.left()); })
      .def_property_readonly("right", [](const ComposedField& c) { return field_or_none(c.right()); })
      .def_property_readonly("prior", [](const ComposedField& c) { return field_or_none(c.prior()); })
      .def_property_readonly("w_left", &ComposedField::w_left)
      .def_property_readonly("w_right", &ComposedField::w_right)
      .def("set_weights", &ComposedField::set_weights, py::arg("w_left"), py::arg("w_right"));
}
