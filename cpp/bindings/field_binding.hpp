#pragma once
/// Python-side Field support shared by the bind_*.cpp files (bindings only, never the core).
#include <pybind11/pybind11.h>

#include <memory>

#include "denoise/field.hpp"

namespace ea::bindings {

/// A Field implemented in Python: any object with int attributes `dim`, `cond_dim` and a method
/// `evaluate(x, s, cond, use_condition) -> (x1_hat, eps_hat, v)` (numpy float64, x and outputs
/// (B, dim), cond (B, cond_dim) or empty when the condition is dropped). evaluate() reacquires
/// the GIL, so C++ samplers may run it with the GIL released; exceptions raised by the Python
/// method propagate unchanged (pybind11::error_already_set); outputs are shape- and finiteness-checked.
class PythonField : public denoise::Field {
 public:
  explicit PythonField(pybind11::object obj);
  ~PythonField() override;
  int dim() const override { return dim_; }
  int cond_dim() const override { return cond_dim_; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, denoise::FieldEval& out) const override;
  pybind11::object wrapped() const { return obj_; }

 private:
  pybind11::object obj_;
  int dim_ = 0, cond_dim_ = 0;
};

/// A C++ Field as is, or any other object wrapped in a PythonField.
std::shared_ptr<denoise::Field> as_field(const pybind11::object& obj);

}  // namespace ea::bindings
