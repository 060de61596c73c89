#include "compose/composed_field.hpp"

#include <atomic>
#include <cmath>
#include <system_error>
#include <thread>

#include "denoise/policy.hpp"

namespace ea::compose {

using denoise::FieldEval;

/// The prior's network evaluated as FlowPolicy::evaluate(x, s, -, false) does, in two stages
/// (ops [0, split) and [split, n)) that may run on different threads, with scratch of its own (the
/// policy's own scratch stays with the policy, which other callers may use meanwhile).
class ComposedField::PriorStages {
 public:
  PriorStages(std::shared_ptr<const nn::Network> net, int split)
      : net_(std::move(net)),
        split_(split),
        ws_(net_->make_workspace(nn::Network::kMaxSmallBatch)),
        x1_(static_cast<std::size_t>(nn::Network::kMaxSmallBatch) * net_->input_dim()),
        t1_(nn::Network::kMaxSmallBatch),
        c1_(static_cast<std::size_t>(nn::Network::kMaxSmallBatch) * net_->cond_dim(), 0.0f),
        o1_(static_cast<std::size_t>(nn::Network::kMaxSmallBatch) * net_->output_dim()) {}

  int split() const { return split_; }

  /// Inputs (x in double, as the policy converts them; zero condition) and ops [0, split).
  void first(const Eigen::Ref<const RowMatrixXd>& x, double s) {
    const Eigen::Index B = x.rows();
    const int D = net_->input_dim();
    const float t = static_cast<float>(s);
    if (B <= nn::Network::kMaxSmallBatch) {
      for (Eigen::Index r = 0; r < B; ++r) {
        for (int j = 0; j < D; ++j) x1_[r * D + j] = static_cast<float>(x(r, j));
        t1_[r] = t;
      }
      net_->begin_rows(x1_.data(), t1_.data(), c1_.data(), static_cast<int>(B), ws_);
      net_->run_rows(static_cast<int>(B), ws_, 0, split_);
    } else {
      xf_ = x.cast<float>();
      tf_.setConstant(B, t);
      cf_.setZero(B, net_->cond_dim());
      buf_.resize(static_cast<std::size_t>(B) * net_->floats_per_row());
      net_->begin_batch(xf_, tf_, cf_, buf_.data());
      net_->run_batch(B, buf_.data(), 0, split_);
    }
  }

  /// Ops [split, n) and the policy's output (velocity, then x1_hat and eps_hat).
  void second(const Eigen::Ref<const RowMatrixXd>& x, double s, FieldEval& out) {
    const Eigen::Index B = x.rows();
    const int O = net_->output_dim();
    if (B <= nn::Network::kMaxSmallBatch) {
      net_->run_rows(static_cast<int>(B), ws_, split_, net_->num_ops());
      net_->end_rows(static_cast<int>(B), o1_.data(), ws_);
      out.v.resize(B, O);
      for (Eigen::Index i = 0; i < B * O; ++i) out.v.data()[i] = o1_[i];
    } else {
      net_->run_batch(B, buf_.data(), split_, net_->num_ops());
      out.v = Eigen::Map<const RowMatrixXf>(net_->batch_output(B, buf_.data()), B, O).cast<double>();
    }
    denoise::complete_from_velocity(x, s, out);
  }

 private:
  std::shared_ptr<const nn::Network> net_;
  int split_;
  nn::Workspace ws_;
  AlignedVector<float> x1_, t1_, c1_, o1_, buf_;
  RowMatrixXf xf_, cf_;
  Eigen::VectorXf tf_;
};

namespace {
/// Weight floats a field's network reads per evaluation, or -1 when it is not a network policy.
double network_cost(const denoise::Field& field) {
  if (const auto* p = dynamic_cast<const denoise::FlowPolicy*>(&field)) return double(p->network().weight_floats(0, p->network().num_ops()));
  if (const auto* p = dynamic_cast<const denoise::DiffusionPolicy*>(&field))
    return double(p->network().weight_floats(0, p->network().num_ops()));
  return -1.0;
}
}  // namespace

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
  if (const auto* flow_prior = dynamic_cast<const denoise::FlowPolicy*>(prior_.get())) {
    // Balance the weight bytes: [prior ops 0..k) + left on the caller, right + [k..n) on the helper.
    const nn::Network& net = flow_prior->network();
    const int n = net.num_ops();
    double cost_left = network_cost(*left_), cost_right = network_cost(*right_);
    if (cost_left < 0 || cost_right < 0) cost_left = cost_right = 0;  // unknown arms: split the prior in half
    const double total = double(net.weight_floats(0, n));
    int best = 0;
    double best_gap = -1;
    for (int k = 0; k <= n; ++k) {
      const double head = double(net.weight_floats(0, k));
      const double gap = std::abs((head + cost_left) - (cost_right + total - head));
      if (best_gap < 0 || gap < best_gap) {
        best = k;
        best_gap = gap;
      }
    }
    stages_ = std::make_unique<PriorStages>(flow_prior->network_ptr(), best);
  }
}

ComposedField::~ComposedField() = default;

int ComposedField::split_op() const { return stages_ ? stages_->split() : -1; }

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

void ComposedField::fork_join(const std::function<void()>& main, const std::function<void()>& side) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  run_arms(main, side);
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

double ComposedField::prior_until() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  return prior_until_;
}

void ComposedField::set_prior_until(double prior_until) {
  require(std::isfinite(prior_until) && prior_until >= 0.0 && prior_until <= 1.0, "prior_until",
          "expected a value in [0, 1], got " + std::to_string(prior_until));
  const std::lock_guard<std::mutex> lock(mutex_);
  prior_until_ = prior_until;
}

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
  const bool use_prior = prior_ && s <= prior_until_;

  if (!use_condition) {
    if (use_prior) {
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
  if (use_prior && stages_ && parallel_ && right_distinct_) {
    // Staged prior: ops [0, k) here before the left arm; the right arm, then ops [k, n) on the helper.
    denoise::check_evaluate_args(*prior_, x, s, no_cond, false);
    std::atomic<int> first_done{0};  // 1: stage one finished, 2: it threw
    run_arms(
        [&] {
          try {
            stages_->first(x, s);
          } catch (...) {
            first_done.store(2, std::memory_order_release);
            throw;
          }
          first_done.store(1, std::memory_order_release);
          left_->evaluate_pair(x_left, s, c_left, left_c_, left_u_);
        },
        [&] {
          right_->evaluate_pair(x_right, s, c_right, right_c_, right_u_);
          int state;
          for (int spins = 0; (state = first_done.load(std::memory_order_acquire)) == 0; ++spins) {
            if (spins < 2000) {
              cpu_relax();
            } else {
              std::this_thread::yield();  // the caller was preempted: let it have the core
            }
          }
          if (state == 1) stages_->second(x, s, prior_eval_);
        });
    out.v = prior_eval_.v;
    add_difference(v_left, left_c_, left_u_, w_left_);
    add_difference(v_right, right_c_, right_u_, w_right_);
  } else if (use_prior) {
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
