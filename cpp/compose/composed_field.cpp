#include "compose/composed_field.hpp"

#include <cmath>
#include <system_error>
#include <thread>

namespace ea::compose {

using denoise::FieldEval;

ComposedField::ComposedField(denoise::FieldPtr left, denoise::FieldPtr right, denoise::FieldPtr prior, double w_left,
                             double w_right, bool parallel)
    : left_(std::move(left)), right_(std::move(right)), prior_(std::move(prior)), parallel_(parallel) {
  require(left_ != nullptr, "left", "expected a field, got None");
  require(right_ != nullptr, "right", "expected a field, got None");
  dim_left_ = left_->dim();
  dim_right_ = right_->dim();
  cond_left_ = left_->cond_dim();
  cond_right_ = right_->cond_dim();
  require(dim_left_ >= 1, "left", "expected dim >= 1, got " + std::to_string(dim_left_));
  require(dim_right_ >= 1, "right", "expected dim >= 1, got " + std::to_string(dim_right_));
  if (prior_) {
    require(prior_->dim() == dim_left_ + dim_right_, "prior",
            "expected dim = left.dim + right.dim = " + std::to_string(dim_left_ + dim_right_) + ", got " +
                std::to_string(prior_->dim()));
  }
  set_weights(w_left, w_right);
  right_distinct_ = right_ != left_;  // (right cannot be the prior: their dims differ)
}

ComposedField::~ComposedField() = default;

bool ComposedField::default_parallel() { return std::thread::hardware_concurrency() > 1; }

bool ComposedField::parallel() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return parallel_;
}

void ComposedField::set_parallel(bool parallel) {
  const std::lock_guard<std::mutex> lock(mutex_);
  parallel_ = parallel;
  if (!parallel && helper_) {
    helper_evaluations_done_ += helper_->tasks_on_helper();
    helper_.reset();
  }
}

long ComposedField::helper_evaluations() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return helper_evaluations_done_ + (helper_ ? helper_->tasks_on_helper() : 0);
}

template <typename LeftTask, typename RightTask>
void ComposedField::run_arms(LeftTask&& left_task, RightTask&& right_task) const {
  if (parallel_ && right_distinct_ && !helper_) {
    try {
      helper_ = std::make_unique<HelperThread>();
    } catch (const std::system_error&) {
      // No thread available (resource limits): evaluate sequentially.
    }
  }
  if (parallel_ && right_distinct_ && helper_) {
    helper_->run(left_task, right_task);
  } else {
    left_task();
    right_task();
  }
}

void ComposedField::set_weights(double w_left, double w_right) {
  require(std::isfinite(w_left), "w_left", "expected a finite weight, got " + std::to_string(w_left));
  require(std::isfinite(w_right), "w_right", "expected a finite weight, got " + std::to_string(w_right));
  const std::lock_guard<std::mutex> lock(mutex_);
  w_left_ = w_left;
  w_right_ = w_right;
}

namespace {
/// out = uncond + w (cond - uncond) written into a column block.
template <typename Block>
void add_difference(Block&& dst, const FieldEval& c, const FieldEval& u, double w) {
  dst += w * (c.v - u.v);
}
}  // namespace

void ComposedField::evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                             bool use_condition, FieldEval& out) const {
  denoise::check_evaluate_args(*this, x, s, cond, use_condition);
  const std::lock_guard<std::mutex> lock(mutex_);
  const Eigen::Index B = x.rows();
  const auto x_left = x.leftCols(dim_left_);
  const auto x_right = x.rightCols(dim_right_);
  const RowMatrixXd no_cond;  // 0×0, never allocates
  out.v.resize(B, dim());
  auto v_left = out.v.leftCols(dim_left_);
  auto v_right = out.v.rightCols(dim_right_);

  if (!use_condition) {
    if (prior_) {
      prior_->evaluate(x, s, no_cond, false, prior_eval_);
      out.v = prior_eval_.v;
    } else {
      run_arms([&] { left_->evaluate(x_left, s, no_cond, false, left_u_); },
               [&] { right_->evaluate(x_right, s, no_cond, false, right_u_); });
      v_left = left_u_.v;
      v_right = right_u_.v;
    }
    denoise::complete_from_velocity(x, s, out);
    return;
  }

  const auto c_left = cond.leftCols(cond_left_);
  const auto c_right = cond.rightCols(cond_right_);
  if (prior_) {
    run_arms(
        [&] {
          prior_->evaluate(x, s, no_cond, false, prior_eval_);
          left_->evaluate_pair(x_left, s, c_left, left_c_, left_u_);
        },
        [&] { right_->evaluate_pair(x_right, s, c_right, right_c_, right_u_); });
    out.v = prior_eval_.v;
    add_difference(v_left, left_c_, left_u_, w_left_);
    add_difference(v_right, right_c_, right_u_, w_right_);
  } else {
    // Default prior [v_L(none); v_R(none)]: v_i(none) + w_i (v_i(c) - v_i(none)); with w_i = 1
    // this is exactly v_i(c_i), so the unconditional evaluation is skipped.
    const bool left_alone = w_left_ == 1.0, right_alone = w_right_ == 1.0;
    run_arms(
        [&] {
          if (left_alone) {
            left_->evaluate(x_left, s, c_left, true, left_c_);
          } else {
            left_->evaluate_pair(x_left, s, c_left, left_c_, left_u_);
          }
        },
        [&] {
          if (right_alone) {
            right_->evaluate(x_right, s, c_right, true, right_c_);
          } else {
            right_->evaluate_pair(x_right, s, c_right, right_c_, right_u_);
          }
        });
    if (left_alone) {
      v_left = left_c_.v;
    } else {
      v_left = left_u_.v;
      add_difference(v_left, left_c_, left_u_, w_left_);
    }
    if (right_alone) {
      v_right = right_c_.v;
    } else {
      v_right = right_u_.v;
      add_difference(v_right, right_c_, right_u_, w_right_);
    }
  }
  denoise::complete_from_velocity(x, s, out);
}

}  // namespace ea::compose
