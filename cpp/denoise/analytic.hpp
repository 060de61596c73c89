#pragma once
/// Closed-form fields of Gaussian (mixture) data for tests and demos.
///
/// Data x1 ~ N(m, Sigma), FM path x_s = (1-s) eps + s x1: x_s ~ N(s m, S_s), S_s = s^2 Sigma + (1-s)^2 I,
///   x1_hat = E[x1|x_s] = m + s Sigma S_s^{-1} (x_s - s m),  eps_hat = E[eps|x_s] = (1-s) S_s^{-1} (x_s - s m),
///   v = x1_hat - eps_hat (exact flow-matching velocity; linear in x_s).
#include <vector>

#include "denoise/epsilon_field.hpp"
#include "denoise/field.hpp"

namespace ea::denoise {

/// Exact flow-matching field of N(mean, cov). Takes no condition (cond_dim 0): a conditional and
/// an unconditional distribution are two instances.
class GaussianField : public Field {
 public:
  /// mean: D, cov: D×D symmetric positive definite.
  GaussianField(const Eigen::Ref<const Eigen::VectorXd>& mean, const Eigen::Ref<const RowMatrixXd>& cov);
  int dim() const override { return static_cast<int>(mean_.size()); }
  int cond_dim() const override { return 0; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override;
  const Eigen::VectorXd& mean() const { return mean_; }
  const RowMatrixXd& cov() const { return cov_; }

 private:
  Eigen::VectorXd mean_, eigenvalues_;
  RowMatrixXd cov_, eigenvectors_;
};

/// Exact flow-matching field of a Gaussian mixture sum_j w_j N(m_j, Sigma_j) (posterior-weighted
/// component fields). Takes no condition.
class GaussianMixtureField : public Field {
 public:
  /// weights: J (positive, normalised internally); means: J×D; covs: J matrices D×D, SPD.
  GaussianMixtureField(const Eigen::Ref<const Eigen::VectorXd>& weights, const Eigen::Ref<const RowMatrixXd>& means,
                       const std::vector<RowMatrixXd>& covs);
  int dim() const override { return static_cast<int>(means_.cols()); }
  int cond_dim() const override { return 0; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override;
  const Eigen::VectorXd& weights() const { return weights_; }
  const RowMatrixXd& means() const { return means_; }
  const std::vector<RowMatrixXd>& covs() const { return covs_; }

 private:
  Eigen::VectorXd weights_;
  RowMatrixXd means_;
  std::vector<RowMatrixXd> covs_;
};

/// An analytic "policy" with a condition-dropped variant: `conditioned` when use_condition (the
/// condition is passed on; cond_dim = conditioned.cond_dim()), `unconditioned` (evaluated with the
/// condition dropped) otherwise. Both must have the same dim. E.g. two GaussianFields as an arm's
/// conditional and unconditional distributions.
class ConditionSwitchField : public Field {
 public:
  ConditionSwitchField(FieldPtr conditioned, FieldPtr unconditioned);
  int dim() const override { return conditioned_->dim(); }
  int cond_dim() const override { return conditioned_->cond_dim(); }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, FieldEval& out) const override;
  const FieldPtr& conditioned() const { return conditioned_; }
  const FieldPtr& unconditioned() const { return unconditioned_; }

 private:
  FieldPtr conditioned_, unconditioned_;
};

/// Exact VP epsilon predictor of N(mean, cov) on a schedule (a diffusion-kind analytic field):
/// x_k = sqrt(ab) x0 + sqrt(1-ab) eps  =>  eps_hat = sqrt(1-ab) (ab Sigma + (1-ab) I)^{-1} (x_k - sqrt(ab) m).
/// Queried through the common frame like DiffusionPolicy. Takes no condition.
class GaussianEpsilonField : public EpsilonField {
 public:
  GaussianEpsilonField(const Eigen::Ref<const Eigen::VectorXd>& mean, const Eigen::Ref<const RowMatrixXd>& cov,
                       DiffusionSchedule schedule);
  int dim() const override { return static_cast<int>(mean_.size()); }
  int cond_dim() const override { return 0; }
  void predict_epsilon(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                       const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                       RowMatrixXd& eps) const override;
  const Eigen::VectorXd& mean() const { return mean_; }
  const RowMatrixXd& cov() const { return cov_; }

 private:
  Eigen::VectorXd mean_, eigenvalues_;
  RowMatrixXd cov_, eigenvectors_;
};

}  // namespace ea::denoise
