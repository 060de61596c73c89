// energyaction._core.compose: the bimanual ComposedField (docs/design.md §3).
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include "bindings/field_binding.hpp"
#include "compose/composed_field.hpp"

namespace py = pybind11;
using ea::compose::ComposedField;
using ea::denoise::Field;

namespace {
using release_gil = py::call_guard<py::gil_scoped_release>;

py::object field_or_none(const ea::denoise::FieldPtr& f) {
  if (!f) return py::none();
  auto mutable_ptr = std::const_pointer_cast<Field>(f);
  if (auto pf = std::dynamic_pointer_cast<ea::bindings::PythonField>(mutable_ptr)) return pf->wrapped();
  return py::cast(mutable_ptr);
}
}  // namespace

void bind_compose(py::module_& m) {
  m.doc() = "Composition of arm fields into a bimanual field (docs/design.md §3)";
  py::class_<ComposedField, Field, std::shared_ptr<ComposedField>>(m, "ComposedField")
      .def(py::init([](const py::object& left, const py::object& right, const py::object& prior, double w_left,
                       double w_right, std::optional<bool> parallel, double prior_until) {
             if (left.is_none()) throw std::invalid_argument("left: expected a field, got None");
             if (right.is_none()) throw std::invalid_argument("right: expected a field, got None");
             // One wrapper per Python object, so a Python object passed twice is recognised as the same field.
             const auto left_field = ea::bindings::as_field(left);
             const auto right_field = right.is(left) ? left_field : ea::bindings::as_field(right);
             std::shared_ptr<Field> prior_field;
             if (!prior.is_none()) {
               prior_field = prior.is(left)    ? left_field
                             : prior.is(right) ? right_field
                                               : ea::bindings::as_field(prior);
             }
             auto composed = std::make_shared<ComposedField>(left_field, right_field, prior_field, w_left, w_right,
                                                             parallel.value_or(ComposedField::default_parallel()));
             composed->set_prior_until(prior_until);
             return composed;
           }),
           py::arg("left"), py::arg("right"), py::arg("prior") = py::none(), py::arg("w_left") = 1.0,
           py::arg("w_right") = 1.0, py::arg("parallel") = py::none(), py::arg("prior_until") = 1.0)
      .def_property_readonly("left", [](const ComposedField& c) { return field_or_none(c.left()); })
      .def_property_readonly("right", [](const ComposedField& c) { return field_or_none(c.right()); })
      .def_property_readonly("prior", [](const ComposedField& c) { return field_or_none(c.prior()); })
      .def_property_readonly("w_left", &ComposedField::w_left)
      .def_property_readonly("w_right", &ComposedField::w_right)
      // These lock the field, which an evaluation in another thread may hold while its Python arm
      // waits for the GIL: release the GIL first.
      .def("set_weights", &ComposedField::set_weights, py::arg("w_left"), py::arg("w_right"), release_gil())
      .def_property("prior_until", py::cpp_function(&ComposedField::prior_until, release_gil()),
                    py::cpp_function(&ComposedField::set_prior_until, release_gil()),
                    "largest s at which the prior is used, in [0, 1] (1: always)")
      .def_property("parallel", py::cpp_function(&ComposedField::parallel, release_gil()),
                    py::cpp_function(&ComposedField::set_parallel, release_gil()))
      .def_property_readonly("helper_evaluations", py::cpp_function(&ComposedField::helper_evaluations, release_gil()))
      // Fixed at construction (no lock): where the prior's network is split between the threads.
      .def_property_readonly("split_op", &ComposedField::split_op)
      .def_static("default_parallel", &ComposedField::default_parallel);
}
