#pragma once
/// Bimanual composition of two arm fields (docs/design.md §3, paper §3.2).
#include <memory>
#include <mutex>

#include "common/helper_thread.hpp"
#include "denoise/field.hpp"

namespace ea::compose {

/// v(x, s) = v_bi(x, s | none) + w_L lift_L(v_L(x_L, s | c_L) - v_L(x_L, s | none))
///                             + w_R lift_R(v_R(x_R, s | c_R) - v_R(x_R, s | none)),
/// x = [x_L; x_R] (dim = dim_L + dim_R, 20 for two arms), cond = [c_L, c_R] (cond_dim = C_L + C_R).
/// The prior v_bi is an unconditional field over the joint vector (evaluated with the condition
/// dropped); without one it is [v_L(x_L|none); v_R(x_R|none)], and the composition reduces to
/// [v_L(c_L) ... ] two independent (weighted) conditional policies, with the unconditional arm
/// evaluations shared. Arms and prior may be of any kind (flow, diffusion, analytic, Python): all
/// are combined in the common frame, where x1_hat, eps_hat and v are affine in each other, so the
/// same combination holds for them. use_condition = false returns the prior alone.
///
/// Prior interval (prior_until, default 1 = the paper's composition at every s): the prior is used
/// for s <= prior_until only; above it the default prior [v_L(x_L|none); v_R(x_R|none)] takes its
/// place, so the low-noise end of the integration is the arms' own (see docs/design.md §3).
///
/// Parallel evaluation (default on multi-core machines): the right arm runs on a persistent helper
/// thread (HelperThread) while the calling thread runs the prior and the left arm. When the prior
/// is a FlowPolicy, its network is split in two stages (split_op()): the calling thread runs the
/// first ops and the left arm, the helper the right arm and then the prior's remaining ops, so the
/// two threads stream about the same weight bytes. The combination is done afterwards in the same
/// order, and each part is the same code as the whole, so results are bit-identical to the
/// sequential path. It is used
/// only when right is a different object from left (otherwise they would serialise on
/// the field's own lock). Exceptions of either side are rethrown on the caller (the caller's side
/// first). Fields implemented in Python reacquire the GIL themselves and every Python entry point
/// releases it, so they are safe here (they simply take turns on the GIL).
class ComposedField : public denoise::Field {
 public:
  /// left/right: arm fields; prior: dim_L + dim_R unconditional field or nullptr (default prior);
  /// parallel: evaluate the right arm on a helper thread (see above).
  ComposedField(denoise::FieldPtr left, denoise::FieldPtr right, denoise::FieldPtr prior = nullptr,
                double w_left = 1.0, double w_right = 1.0, bool parallel = default_parallel());
  ~ComposedField() override;

  /// True when std::thread::hardware_concurrency() > 1.
  static bool default_parallel();

  int dim() const override { return dim_left_ + dim_right_; }
  int cond_dim() const override { return cond_left_ + cond_right_; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, denoise::FieldEval& out) const override;

  const denoise::FieldPtr& left() const { return left_; }
  const denoise::FieldPtr& right() const { return right_; }
  /// nullptr when the default prior is used.
  const denoise::FieldPtr& prior() const { return prior_; }
  double w_left() const { return w_left_; }
  double w_right() const { return w_right_; }
  /// Weights are finite (negative allowed: it subtracts that arm's guidance).
  void set_weights(double w_left, double w_right);
  /// Largest s at which the prior is used (in [0, 1]; 1: always). See the class comment.
  double prior_until() const;
  /// Throws std::invalid_argument ("prior_until: ...") outside [0, 1] or when not finite.
  void set_prior_until(double prior_until);
  /// Whether parallel evaluation is requested (it applies when right is a different object from left).
  bool parallel() const;
  /// Turn parallel evaluation on or off; off stops the helper thread (started again on demand).
  void set_parallel(bool parallel);
  /// Right-arm evaluations that ran on the helper thread so far (0 when sequential); with
  /// fork_join(), also the side tasks a wrapping field ran on it.
  long helper_evaluations() const;
  /// Field::fork_join on this field's helper thread when parallel evaluation applies (the same
  /// thread, back-off and lock as evaluate()), else main() then side() here.
  void fork_join(const std::function<void()>& main, const std::function<void()>& side) const override;
  /// Op index where the prior's network is split between the threads (-1: no staged prior, i.e.
  /// no prior or a prior that is not a FlowPolicy). Ops [0, split_op()) run with the left arm.
  int split_op() const;

  class PriorStages;  ///< the prior's staged evaluation (internal)

 private:
  /// Runs left_task() (and the prior) here and right_task() on the helper when parallel applies,
  /// else both here, left first.
  template <typename LeftTask, typename RightTask>
  void run_arms(LeftTask&& left_task, RightTask&& right_task) const;

  denoise::FieldPtr left_, right_, prior_;
  double w_left_ = 1.0, w_right_ = 1.0;
  double prior_until_ = 1.0;
  int dim_left_ = 0, dim_right_ = 0, cond_left_ = 0, cond_right_ = 0;
  bool parallel_ = false;
  bool right_distinct_ = false;  // right is not the same object as left (parallel may apply)
  mutable std::mutex mutex_;     // serialises concurrent callers (scratch and helper below)
  mutable std::unique_ptr<HelperThread> helper_;  // started on first parallel evaluation
  long helper_evaluations_done_ = 0;               // by helpers stopped by set_parallel(false)
  mutable denoise::FieldEval left_c_, left_u_, right_c_, right_u_, prior_eval_;
  std::unique_ptr<PriorStages> stages_;  // FlowPolicy prior: its two stages (scratch of its own)
};

}  // namespace ea::compose
