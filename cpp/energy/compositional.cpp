#include "energy/compositional.hpp"

#include <cmath>
#include <random>

namespace ea::energy {
namespace {

/// cond rows for B candidates from a B-row or broadcast 1-row matrix (copy only when broadcasting).
RowMatrixXd broadcast_rows(const Eigen::Ref<const RowMatrixXd>& m, Eigen::Index B) {
  if (m.rows() == B) return m;
  return m.row(0).replicate(B, 1);
}

}  // namespace

CompositionalEnergy::CompositionalEnergy(denoise::FieldPtr left, denoise::FieldPtr right,
                                         std::vector<double> probe_times, std::uint64_t seed)
    : left_(std::move(left)), right_(std::move(right)), probe_times_(std::move(probe_times)) {
  require(left_ != nullptr, "left", "expected a field, got None");
  require(right_ != nullptr, "right", "expected a field, got None");
  require(left_->dim() == kInternalDim, "left", "expected a 10-D arm field, got dim " + std::to_string(left_->dim()));
  require(right_->dim() == kInternalDim, "right", "expected a 10-D arm field, got dim " + std::to_string(right_->dim()));
  require(!probe_times_.empty(), "probe_times", "expected at least one probe time");
  for (double s : probe_times_)
    require(s > 0.0 && s < 1.0, "probe_times", "expected times in (0, 1), got " + std::to_string(s));
  left_cond_dim_ = left_->cond_dim();
  right_cond_dim_ = right_->cond_dim();
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  probe_noise_.resize(static_cast<Eigen::Index>(probe_times_.size()), 2 * kInternalDim);
  for (Eigen::Index m = 0; m < probe_noise_.rows(); ++m)
    for (Eigen::Index k = 0; k < probe_noise_.cols(); ++k) probe_noise_(m, k) = normal(rng);
}

RowMatrixXd CompositionalEnergy::evaluate_per_arm(const Eigen::Ref<const RowMatrixXd>& x1,
                                                  const Eigen::Ref<const RowMatrixXd>& cond) const {
  require_shape(x1, -1, 2 * kInternalDim, "x1");
  require_shape(cond, x1.rows(), cond_dim(), "cond");
  require_finite(x1, "x1");
  require_finite(cond, "cond");
  const Eigen::Index B = x1.rows();
  RowMatrixXd out = RowMatrixXd::Zero(B, 2);
  const double inv_m = 1.0 / static_cast<double>(probe_times_.size());
  RowMatrixXd x_m(B, kInternalDim), target(B, kInternalDim);
  denoise::FieldEval ev;
  for (int arm = 0; arm < 2; ++arm) {
    const denoise::Field& field = arm == 0 ? *left_ : *right_;
    const Eigen::Index c0 = arm == 0 ? 0 : left_cond_dim_;
    const Eigen::Index cw = arm == 0 ? left_cond_dim_ : right_cond_dim_;
    const auto x1_arm = x1.middleCols(kInternalDim * arm, kInternalDim);
    const RowMatrixXd c_arm = cond.middleCols(c0, cw);
    for (std::size_t m = 0; m < probe_times_.size(); ++m) {
      const double s = probe_times_[m];
      const auto eps = probe_noise_.row(static_cast<Eigen::Index>(m)).segment(kInternalDim * arm, kInternalDim);
      x_m = s * x1_arm;
      x_m.rowwise() += (1.0 - s) * eps;
      target = x1_arm;
      target.rowwise() -= eps;
      field.evaluate(x_m, s, c_arm, true, ev);
      out.col(arm) += inv_m * (ev.v - target).rowwise().squaredNorm();
    }
  }
  return out;
}

Eigen::VectorXd CompositionalEnergy::evaluate(const Eigen::Ref<const RowMatrixXd>& x1,
                                              const Eigen::Ref<const RowMatrixXd>& cond) const {
  return evaluate_per_arm(x1, cond).rowwise().sum();
}

TotalEnergy::TotalEnergy(std::shared_ptr<const CompositionalEnergy> comp, std::shared_ptr<const CoordinationEnergy> coord,
                         const BimanualCodec& codec, int composed_cond_dim)
    : comp_(std::move(comp)), coord_(std::move(coord)), codec_(codec), composed_cond_dim_(composed_cond_dim) {
  require(composed_cond_dim >= 0, "composed_cond_dim", "expected >= 0, got " + std::to_string(composed_cond_dim));
  if (comp_)
    require(comp_->cond_dim() == composed_cond_dim, "composed_cond_dim",
            "expected the compositional energy's cond_dim " + std::to_string(comp_->cond_dim()) + ", got " +
                std::to_string(composed_cond_dim));
}

void TotalEnergy::evaluate(const Eigen::Ref<const RowMatrixXd>& x1, const Eigen::Ref<const RowMatrixXd>& cond,
                           TotalEval& out) const {
  require_shape(x1, -1, 2 * kInternalDim, "x1");
  const Eigen::Index B = x1.rows();
  require(cond.rows() == 1 || cond.rows() == B, "cond",
          "expected 1 or " + std::to_string(B) + " rows, got " + std::to_string(cond.rows()));
  require_shape(cond, cond.rows(), cond_dim(), "cond");
  require_finite(cond, "cond");
  out.action = codec_.decode(x1);  // checks x1 finiteness
  if (comp_) {
    const RowMatrixXd c = broadcast_rows(cond.leftCols(composed_cond_dim_), B);
    out.comp = comp_->evaluate(x1, c);
  } else {
    out.comp = Eigen::VectorXd::Zero(B);
  }
  if (coord_) {
    CoordinationEval ev;
    coord_->evaluate(out.action, cond.middleCols(composed_cond_dim_, kHistoryDim),
                     cond.middleCols(composed_cond_dim_ + kHistoryDim, kJointsDim), GradientMode::none, ev);
    out.coord = ev.energy;
    out.terms = ev.terms;
    out.weights = ev.weights;
  } else {
    out.coord = Eigen::VectorXd::Zero(B);
    out.terms = RowMatrixXd::Zero(B, kNumTerms);
    out.weights = RowMatrixXd::Constant(B, kNumTerms, 1.0 / kNumTerms);
  }
  out.total = out.comp + out.coord;
}

}  // namespace ea::energy
