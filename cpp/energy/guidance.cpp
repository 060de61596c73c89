#include "energy/guidance.hpp"

#include <algorithm>
#include <cmath>

namespace ea::energy {

double GammaSchedule::operator()(double s) const {
  if (!(s >= s_start && s <= s_end)) return 0.0;
  const double u = (s - s_start) / (s_end - s_start);
  return power == 0.0 ? gamma_max : gamma_max * std::pow(u, power);
}

void GammaSchedule::validate() const {
  require(std::isfinite(gamma_max) && gamma_max >= 0.0, "gamma_max",
          "expected a finite value >= 0, got " + std::to_string(gamma_max));
  require(std::isfinite(power) && power >= 0.0, "power", "expected a finite value >= 0, got " + std::to_string(power));
  require(std::isfinite(s_start) && s_start >= 0.0 && s_start < 1.0, "s_start",
          "expected a value in [0, 1), got " + std::to_string(s_start));
  require(std::isfinite(s_end) && s_end > s_start && s_end <= 1.0, "s_end",
          "expected a value in (s_start, 1], got " + std::to_string(s_end));
  require(max_norm > 0.0, "max_norm", "expected a value > 0 (inf disables clipping), got " + std::to_string(max_norm));
  for (int k = 0; k < kNumTerms; ++k)
    require(std::isfinite(fixed_weights[k]) && fixed_weights[k] >= 0.0, "fixed_weights",
            "expected finite values >= 0, got " + std::to_string(fixed_weights[k]) + " for term '" +
                term_names()[k] + "'");
}

bool GammaSchedule::learned_only() const {
  return std::all_of(fixed_weights.begin(), fixed_weights.end(), [](double w) { return w == 0.0; });
}

GuidedField::GuidedField(denoise::FieldPtr composed, std::shared_ptr<const CoordinationEnergy> energy,
                         const BimanualCodec& codec, const GammaSchedule& gamma, bool split_ik)
    : composed_(std::move(composed)), energy_(std::move(energy)), codec_(codec), gamma_(gamma), split_ik_(split_ik) {
  require(composed_ != nullptr, "composed", "expected a field, got None");
  require(energy_ != nullptr, "energy", "expected a coordination energy, got None");
  require(composed_->dim() == 2 * kInternalDim, "composed",
          "expected a 20-D bimanual field, got dim " + std::to_string(composed_->dim()));
  gamma_.validate();
  composed_cond_dim_ = composed_->cond_dim();
}

void GuidedField::evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                           bool use_condition, denoise::FieldEval& out) const {
  denoise::check_evaluate_args(*this, x, s, cond, use_condition);
  if (!use_condition) {
    composed_->evaluate(x, s, cond, false, out);
    return;
  }
  composed_->evaluate(x, s, cond.leftCols(composed_cond_dim_), true, out);
  const double g = gamma_(s);
  if (g == 0.0) return;
  require_finite(out.x1_hat, "composed");
  const RowMatrixXd action = codec_.decode(out.x1_hat);
  CoordinationEval ev;
  const bool unit = gamma_.learned_only();
  // The IK solves of the joint term split over the composed field's helper thread, if it has one.
  const CoordinationEnergy::ForkJoin on_composed = [this](const std::function<void()>& main,
                                                          const std::function<void()>& side) {
    composed_->fork_join(main, side);
  };
  energy_->evaluate(action, cond.middleCols(composed_cond_dim_, kHistoryDim),
                    cond.middleCols(composed_cond_dim_ + kHistoryDim, kJointsDim),
                    unit ? GradientMode::total : GradientMode::per_term, ev,
                    split_ik_ ? on_composed : CoordinationEnergy::ForkJoin());
  if (!unit) {  // Σ_k (lam w_k + β_k) ∇E_k
    const double lam = energy_->params().lam;
    for (Eigen::Index b = 0; b < ev.grad.rows(); ++b) {
      ev.grad.row(b).setZero();
      for (int k = 0; k < kNumTerms; ++k)
        ev.grad.row(b) += (lam * ev.weights(b, k) + gamma_.fixed_weights[k]) *
                          ev.term_grads.block(b, k * kBimanualActionDim, 1, kBimanualActionDim);
    }
  }
  RowMatrixXd guide = g * codec_.decode_vjp(out.x1_hat, ev.grad);
  for (Eigen::Index b = 0; b < guide.rows(); ++b) {
    const double n = guide.row(b).norm();
    if (n > gamma_.max_norm) guide.row(b) *= gamma_.max_norm / n;
  }
  out.v -= guide;
  denoise::complete_from_velocity(x, s, out);
}

}  // namespace ea::energy
