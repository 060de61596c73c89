#pragma once
/// Coordination guidance as a field (docs/design.md §4):
///   v_total(x, s) = v_comp(x, s) - clip(gamma(s) * J_dec(x1_hat)^T ∇_a E_coord(decode(x1_hat)), max_norm),
/// x1_hat the composed field's one-step estimate (its dependence on x treated as identity, the usual
/// guidance approximation); x1_hat and eps_hat of the output are recomputed from v_total.
///
/// Condition layout (cond_dim = C + 62), per row:
///   [0, C)          composed-field condition [c_L; c_R]
///   [C, C+48)       keypose history a_{t-3}, a_{t-2}, a_{t-1} (oldest first), each [a_L(8); a_R(8)]
///   [C+48, C+62)    current joints [j_L(7); j_R(7)], rad (IK warm start)
/// With use_condition = false the context is unavailable: the composed field's unconditional
/// output is returned unchanged. Where gamma(s) == 0 the composed output is returned unchanged
/// (bit for bit).
#include <array>
#include <memory>

#include "denoise/field.hpp"
#include "energy/action_codec.hpp"
#include "energy/coordination.hpp"

namespace ea::energy {

/// gamma(s) = gamma_max * ((s - s_start) / (s_end - s_start))^power for s ∈ [s_start, s_end], else 0
/// (power 0: constant gamma_max inside the window). Default gamma_max = 1, power = 2, window [0, 1]:
/// no guidance at s = 0, where x1_hat is pure noise, growing quadratically as x1_hat becomes
/// informative. The guidance velocity g = gamma(s) J_dec^T ∇_a E_coord is clipped per row to
/// |g| <= max_norm (internal units per unit s; default 1: at most 0.2 internal units ≈ 0.1 m per
/// step of a 5-step sampler), which keeps explicit Euler stable where E_coord is stiff (the sync
/// term's curvature grows like 1/|v|² at small velocities). fixed_weights β (6, term order) add a
/// fixed, non-learned weight to each term in the guidance gradient, g = gamma(s) J_dec^T Σ_k (lam w_k
/// + β_k) ∇_a E_k: the learned softmax weights give a rarely active safety term (zero on nearly every
/// training candidate) almost no weight, so a hinge term needs its own. The energy itself (E_coord,
/// Alg. 1/2, landscapes) is unchanged. All β 0 (the default) is the paper's guidance, bit for bit. These are the
/// library's neutral defaults; the evaluated methods' values (eval.models, measured ablation in
/// docs/results/README.md) are set there. Constructed cases: tests/cpp/test_energy_guidance.cpp.
struct GammaSchedule {
  double gamma_max = 1.0;
  double power = 2.0;
  double s_start = 0.0;
  double s_end = 1.0;
  double max_norm = 1.0;  ///< clip of the guidance velocity norm per row; +inf disables
  std::array<double, kNumTerms> fixed_weights = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};  ///< β_k >= 0, term order
  bool learned_only() const;  ///< all fixed_weights == 0 (the total gradient is used directly)
  double operator()(double s) const;
  /// Throws std::invalid_argument naming the offending field.
  void validate() const;
};

class GuidedField : public denoise::Field {
 public:
  /// composed: dim 20 (e.g. ea::compose::ComposedField); energy: E_coord; codec: maps x ↔ a.
  /// split_ik: the energy's IK solves are split over composed->fork_join() (the composed field's
  /// helper thread, if it has one; bit-identical either way); false: all on the calling thread.
  GuidedField(denoise::FieldPtr composed, std::shared_ptr<const CoordinationEnergy> energy,
              const BimanualCodec& codec, const GammaSchedule& gamma, bool split_ik = true);

  int dim() const override { return 20; }
  int cond_dim() const override { return composed_cond_dim_ + kContextDim; }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, denoise::FieldEval& out) const override;

  /// Forwards to the composed field (its helper thread, if it has one).
  void fork_join(const std::function<void()>& main, const std::function<void()>& side) const override {
    composed_->fork_join(main, side);
  }
  int composed_cond_dim() const { return composed_cond_dim_; }
  bool split_ik() const { return split_ik_; }
  const GammaSchedule& gamma() const { return gamma_; }
  const denoise::FieldPtr& composed() const { return composed_; }
  const std::shared_ptr<const CoordinationEnergy>& energy() const { return energy_; }
  const BimanualCodec& codec() const { return codec_; }

 private:
  denoise::FieldPtr composed_;
  std::shared_ptr<const CoordinationEnergy> energy_;
  BimanualCodec codec_;
  GammaSchedule gamma_;
  int composed_cond_dim_;
  bool split_ik_ = true;
};

}  // namespace ea::energy
