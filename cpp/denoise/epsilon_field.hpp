#pragma once
/// Common-frame adapter for VP epsilon-prediction models (DDPM/DDIM policies, analytic ones).
#include <mutex>

#include "denoise/field.hpp"
#include "denoise/schedule.hpp"

namespace ea::denoise {

/// A VP epsilon model queried in the common frame (docs/design.md §2). evaluate(x_s, s) maps s to the
/// continuous level with matching SNR (DiffusionSchedule::level_for_time), rescales the input to
/// the VP frame, calls predict_epsilon(), and converts back:
///   inside the SNR range: x_k = x_s sqrt(ab)/s (= x_s sqrt(1-ab)/(1-s)), eps_hat = model eps,
///     x1_hat = (x_s - (1-s) eps_hat)/s, v = (x_s - eps_hat)/s.
/// Numerically, for s < 1/2 the same quantities are computed without dividing by s:
///   x_k = x_s sqrt(1-ab)/(1-s), x1_hat = (x_k - sqrt(1-ab) eps)/sqrt(ab), v = (x1_hat - x_s)/(1-s);
/// for s ≥ 1/2: x_k = x_s sqrt(ab)/s, v = (x_s - eps)/s; then x1_hat = x_s + (1-s) v,
/// eps_hat = x_s - s v (identical inside the range). Outside the range (s → 0 or s → 1, clamped
/// level) these formulas stay finite: at s = 0 eps_hat = x_s and x1_hat is the model's clean
/// estimate at level K-1; at s = 1 x1_hat = x_s.
class EpsilonField : public Field {
 public:
  explicit EpsilonField(DiffusionSchedule schedule) : schedule_(std::move(schedule)) {}
  const DiffusionSchedule& schedule() const { return schedule_; }

  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override;

  /// The model: noise prediction on the VP-frame input x_k (B×D) at continuous train level
  /// `level` ∈ [0, K-1] whose alpha_bar is `alpha_bar`. eps is resized to B×D.
  virtual void predict_epsilon(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                               const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                               RowMatrixXd& eps) const = 0;
  /// Conditioned and condition-dropped predictions at once (default: two predict_epsilon calls).
  virtual void predict_epsilon_pair(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                                    const Eigen::Ref<const RowMatrixXd>& cond, RowMatrixXd& eps_cond,
                                    RowMatrixXd& eps_uncond) const {
    predict_epsilon(x_k, level, alpha_bar, cond, true, eps_cond);
    predict_epsilon(x_k, level, alpha_bar, cond, false, eps_uncond);
  }
  /// Common-frame pair evaluation through predict_epsilon_pair (one level mapping).
  void evaluate_pair(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                     FieldEval& conditioned, FieldEval& unconditioned) const override;

 private:
  /// out from the model noise `eps` at (x, s) with the VP input scale chosen by evaluate().
  void finish(const Eigen::Ref<const RowMatrixXd>& x, double s, double alpha_bar, const RowMatrixXd& eps,
              FieldEval& out) const;
  DiffusionSchedule schedule_;
  mutable std::mutex mutex_;                // serialises concurrent callers (scratch below)
  mutable RowMatrixXd x_k_, eps_, eps_u_;
};

}  // namespace ea::denoise
