#include "denoise/analytic.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

namespace ea::denoise {

namespace {
/// Validates an SPD covariance and returns its eigen-decomposition (cov = U diag(l) U^T).
void decompose_cov(const Eigen::Ref<const RowMatrixXd>& cov, Eigen::Index dim, const std::string& name,
                   Eigen::VectorXd& eigenvalues, RowMatrixXd& eigenvectors) {
  require_shape(cov, dim, dim, name);
  require_finite(cov, name);
  require((cov - cov.transpose()).cwiseAbs().maxCoeff() <= 1e-9 * (1.0 + cov.cwiseAbs().maxCoeff()), name,
          "expected a symmetric matrix");
  const Eigen::MatrixXd cov_dense = cov;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov_dense);
  require(es.info() == Eigen::Success && es.eigenvalues().minCoeff() > 0.0, name,
          "expected a positive definite matrix");
  eigenvalues = es.eigenvalues();
  eigenvectors = es.eigenvectors();
}

void check_mean(const Eigen::Ref<const Eigen::VectorXd>& mean, const std::string& name) {
  require(mean.size() >= 1, name, "expected at least one dimension");
  require_finite(mean, name);
}
}  // namespace

GaussianField::GaussianField(const Eigen::Ref<const Eigen::VectorXd>& mean, const Eigen::Ref<const RowMatrixXd>& cov)
    : mean_(mean), cov_(cov) {
  check_mean(mean, "mean");
  decompose_cov(cov, mean.size(), "cov", eigenvalues_, eigenvectors_);
}

void GaussianField::evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                             bool use_condition, FieldEval& out) const {
  check_evaluate_args(*this, x, s, cond, use_condition);
  // With cov = U diag(l) U^T: x1_hat = m + (x - s m) U diag(s l/(s^2 l + (1-s)^2)) U^T,
  // eps_hat = (x - s m) U diag((1-s)/(s^2 l + (1-s)^2)) U^T (symmetric gains, row convention).
  const Eigen::ArrayXd denom = s * s * eigenvalues_.array() + (1.0 - s) * (1.0 - s);
  const Eigen::MatrixXd gain_x1 =
      eigenvectors_ * (s * eigenvalues_.array() / denom).matrix().asDiagonal() * eigenvectors_.transpose();
  const Eigen::MatrixXd gain_eps = eigenvectors_ * ((1.0 - s) / denom).matrix().asDiagonal() * eigenvectors_.transpose();
  out.v = x.rowwise() - s * mean_.transpose();  // centred, reused as scratch
  out.x1_hat.noalias() = out.v * gain_x1;
  out.x1_hat.rowwise() += mean_.transpose();
  out.eps_hat.noalias() = out.v * gain_eps;
  out.v = out.x1_hat - out.eps_hat;
}

GaussianMixtureField::GaussianMixtureField(const Eigen::Ref<const Eigen::VectorXd>& weights,
                                           const Eigen::Ref<const RowMatrixXd>& means,
                                           const std::vector<RowMatrixXd>& covs)
    : weights_(weights), means_(means), covs_(covs) {
  require(weights.size() >= 1, "weights", "expected at least one component");
  require_finite(weights, "weights");
  require(weights.minCoeff() > 0.0, "weights", "expected positive weights");
  require_shape(means, weights.size(), -1, "means");
  require(means.cols() >= 1, "means", "expected at least one dimension");
  require_finite(means, "means");
  require(covs.size() == static_cast<std::size_t>(weights.size()), "covs",
          "expected " + std::to_string(weights.size()) + " covariance matrices, got " + std::to_string(covs.size()));
  Eigen::VectorXd l;
  RowMatrixXd u;
  for (std::size_t j = 0; j < covs.size(); ++j) decompose_cov(covs[j], means.cols(), "covs[" + std::to_string(j) + "]", l, u);
  weights_ /= weights_.sum();
}

void GaussianMixtureField::evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s,
                                    const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                                    FieldEval& out) const {
  check_evaluate_args(*this, x, s, cond, use_condition);
  const Eigen::Index B = x.rows(), D = x.cols(), J = weights_.size();
  const Eigen::MatrixXd eye = Eigen::MatrixXd::Identity(D, D);
  Eigen::MatrixXd log_resp(B, J);
  std::vector<RowMatrixXd> x1_j(J), eps_j(J);
  for (Eigen::Index j = 0; j < J; ++j) {
    const Eigen::MatrixXd cov = covs_[j];
    const Eigen::MatrixXd S = s * s * cov + (1.0 - s) * (1.0 - s) * eye;  // marginal covariance of x_s
    const Eigen::LLT<Eigen::MatrixXd> llt(S);
    const RowMatrixXd centred = x.rowwise() - s * means_.row(j);
    const RowMatrixXd solved = llt.solve(centred.transpose()).transpose();  // (x - s m) S^{-1}
    const double log_det = 2.0 * Eigen::MatrixXd(llt.matrixL()).diagonal().array().log().sum();
    log_resp.col(j) = (std::log(weights_[j]) - 0.5 * log_det) - 0.5 * (centred.cwiseProduct(solved)).rowwise().sum().array();
    x1_j[j] = (solved * (s * cov)).rowwise() + means_.row(j);
    eps_j[j] = (1.0 - s) * solved;
  }
  const Eigen::VectorXd row_max = log_resp.rowwise().maxCoeff();
  Eigen::MatrixXd resp = (log_resp.colwise() - row_max).array().exp().matrix();
  resp.array().colwise() /= resp.rowwise().sum().array();
  out.x1_hat.setZero(B, D);
  out.eps_hat.setZero(B, D);
  for (Eigen::Index j = 0; j < J; ++j) {
    out.x1_hat += resp.col(j).asDiagonal() * x1_j[j];
    out.eps_hat += resp.col(j).asDiagonal() * eps_j[j];
  }
  out.v = out.x1_hat - out.eps_hat;
}

ConditionSwitchField::ConditionSwitchField(FieldPtr conditioned, FieldPtr unconditioned)
    : conditioned_(std::move(conditioned)), unconditioned_(std::move(unconditioned)) {
  require(conditioned_ != nullptr, "conditioned", "expected a field, got None");
  require(unconditioned_ != nullptr, "unconditioned", "expected a field, got None");
  require(unconditioned_->dim() == conditioned_->dim(), "unconditioned",
          "expected dim " + std::to_string(conditioned_->dim()) + " (= conditioned.dim), got " +
              std::to_string(unconditioned_->dim()));
}

void ConditionSwitchField::evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s,
                                    const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                                    FieldEval& out) const {
  check_evaluate_args(*this, x, s, cond, use_condition);
  if (use_condition) {
    conditioned_->evaluate(x, s, cond, true, out);
  } else {
    unconditioned_->evaluate(x, s, RowMatrixXd(), false, out);
  }
}

GaussianEpsilonField::GaussianEpsilonField(const Eigen::Ref<const Eigen::VectorXd>& mean,
                                           const Eigen::Ref<const RowMatrixXd>& cov, DiffusionSchedule schedule)
    : EpsilonField(std::move(schedule)), mean_(mean), cov_(cov) {
  check_mean(mean, "mean");
  decompose_cov(cov, mean.size(), "cov", eigenvalues_, eigenvectors_);
}

void GaussianEpsilonField::predict_epsilon(const Eigen::Ref<const RowMatrixXd>& x_k, double level, double alpha_bar,
                                           const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                                           RowMatrixXd& eps) const {
  const double sa = std::sqrt(alpha_bar), sn = std::sqrt(1.0 - alpha_bar);
  const Eigen::MatrixXd gain =
      eigenvectors_ * (sn / (alpha_bar * eigenvalues_.array() + (1.0 - alpha_bar))).matrix().asDiagonal() *
      eigenvectors_.transpose();
  const RowMatrixXd centred = x_k.rowwise() - sa * mean_.transpose();
  eps.resize(x_k.rows(), x_k.cols());
  eps.noalias() = centred * gain;
}

}  // namespace ea::denoise
