#include "denoise/epsilon_field.hpp"

#include <cmath>

namespace ea::denoise {

namespace {
/// VP input scale x_k = x_s * scale (s >= 1/2: sqrt(ab)/s, else sqrt(1-ab)/(1-s)).
double input_scale(double s, double alpha_bar) {
  return s >= 0.5 ? std::sqrt(alpha_bar) / s : std::sqrt(1.0 - alpha_bar) / (1.0 - s);
}
}  // namespace

void EpsilonField::finish(const Eigen::Ref<const RowMatrixXd>& x, double s, double alpha_bar, const RowMatrixXd& eps,
                          FieldEval& out) const {
  if (eps.rows() != x.rows() || eps.cols() != x.cols()) require_shape(eps, x.rows(), x.cols(), "eps (predict_epsilon output)");
  out.v.resize(x.rows(), x.cols());
  if (s >= 0.5) {
    out.v = (x - eps) * (1.0 / s);
  } else {
    // v = (x1_hat - x_s)/(1-s) with x1_hat = (x_k - sqrt(1-ab) eps)/sqrt(ab), x_k = x_s sqrt(1-ab)/(1-s).
    const double sa = std::sqrt(alpha_bar), sn = std::sqrt(1.0 - alpha_bar);
    out.v = ((x * (sn / (1.0 - s)) - sn * eps) * (1.0 / sa) - x) * (1.0 / (1.0 - s));
  }
  complete_from_velocity(x, s, out);
}

void EpsilonField::evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                            bool use_condition, FieldEval& out) const {
  check_evaluate_args(*this, x, s, cond, use_condition);
  const std::lock_guard<std::mutex> lock(mutex_);
  const LevelQuery q = schedule_.level_for_time(s);
  x_k_ = x * input_scale(s, q.alpha_bar);
  predict_epsilon(x_k_, q.level, q.alpha_bar, cond, use_condition, eps_);
  finish(x, s, q.alpha_bar, eps_, out);
}

void EpsilonField::evaluate_pair(const Eigen::Ref<const RowMatrixXd>& x, double s,
                                 const Eigen::Ref<const RowMatrixXd>& cond, FieldEval& conditioned,
                                 FieldEval& unconditioned) const {
  check_evaluate_args(*this, x, s, cond, true);
  const std::lock_guard<std::mutex> lock(mutex_);
  const LevelQuery q = schedule_.level_for_time(s);
  x_k_ = x * input_scale(s, q.alpha_bar);
  predict_epsilon_pair(x_k_, q.level, q.alpha_bar, cond, eps_, eps_u_);
  finish(x, s, q.alpha_bar, eps_, conditioned);
  finish(x, s, q.alpha_bar, eps_u_, unconditioned);
}

}  // namespace ea::denoise
