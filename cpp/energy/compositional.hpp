#pragma once
/// Compositional energy E_comp (docs/design.md §5) and the total energy E_total = E_comp + E_coord.
///
/// E_comp(x1) = Σ_{i∈{L,R}} (1/M) Σ_m |v_i(x_m, s_m | c_i) - (x1_i - eps_m,i)|²,
/// x_m = (1 - s_m) eps_m,i + s_m x1_i: the flow-matching loss of the candidate under each arm's
/// conditional field over M fixed probes (s_m, eps_m) drawn once from a seed (deterministic).
/// |.|² is the squared L2 norm over the arm's 10 internal coordinates.
///
/// Energy condition layout (also the GuidedField condition, see guidance.hpp), per row:
///   [c_L (C_L) ; c_R (C_R) ; history (48) ; joints (14)]
/// with history = [a_{t-3}; a_{t-2}; a_{t-1}] (each [a_L; a_R], external 16) and joints [j_L; j_R].
#include <cstdint>
#include <memory>
#include <vector>

#include "denoise/field.hpp"
#include "energy/action_codec.hpp"
#include "energy/coordination.hpp"

namespace ea::energy {

class CompositionalEnergy {
 public:
  /// left, right: per-arm fields of dim 10. probe_times: s_m ∈ (0, 1), M >= 1 (default {0.3, 0.7}).
  /// eps_m: standard normal, std::mt19937_64(seed), drawn as M rows of 20 ([eps_L; eps_R]).
  CompositionalEnergy(denoise::FieldPtr left, denoise::FieldPtr right,
                      std::vector<double> probe_times = {0.3, 0.7}, std::uint64_t seed = 0);

  int cond_dim() const { return left_cond_dim_ + right_cond_dim_; }
  int left_cond_dim() const { return left_cond_dim_; }
  int right_cond_dim() const { return right_cond_dim_; }
  const std::vector<double>& probe_times() const { return probe_times_; }
  /// M×20 probe noises [eps_L; eps_R].
  const RowMatrixXd& probe_noise() const { return probe_noise_; }
  const denoise::FieldPtr& left_field() const { return left_; }
  const denoise::FieldPtr& right_field() const { return right_; }

  /// x1: B×20 internal candidates; cond: B×(C_L + C_R) = [c_L; c_R]. Returns B×2 [E_L, E_R].
  RowMatrixXd evaluate_per_arm(const Eigen::Ref<const RowMatrixXd>& x1, const Eigen::Ref<const RowMatrixXd>& cond) const;
  /// Row sums of evaluate_per_arm: B.
  Eigen::VectorXd evaluate(const Eigen::Ref<const RowMatrixXd>& x1, const Eigen::Ref<const RowMatrixXd>& cond) const;

 private:
  denoise::FieldPtr left_, right_;
  int left_cond_dim_ = 0, right_cond_dim_ = 0;
  std::vector<double> probe_times_;
  RowMatrixXd probe_noise_;
};

/// Output of TotalEnergy::evaluate, B rows.
struct TotalEval {
  Eigen::VectorXd total;  ///< E_comp + E_coord
  Eigen::VectorXd comp;   ///< E_comp (0 without a compositional energy)
  Eigen::VectorXd coord;  ///< E_coord (0 without a coordination energy)
  RowMatrixXd terms;      ///< B×6 raw coordination terms (0 without a coordination energy)
  RowMatrixXd weights;    ///< B×6 weights (uniform without a coordination energy)
  RowMatrixXd action;     ///< B×16 decoded candidates
};

/// E_total on internal candidates. Either part may be null (it then contributes 0).
class TotalEnergy {
 public:
  /// composed_cond_dim: C = C_L + C_R at the front of the condition (must equal comp->cond_dim()
  /// when comp is given).
  TotalEnergy(std::shared_ptr<const CompositionalEnergy> comp, std::shared_ptr<const CoordinationEnergy> coord,
              const BimanualCodec& codec, int composed_cond_dim);

  /// C + 48 + 14.
  int cond_dim() const { return composed_cond_dim_ + kContextDim; }
  int composed_cond_dim() const { return composed_cond_dim_; }
  const BimanualCodec& codec() const { return codec_; }
  const std::shared_ptr<const CompositionalEnergy>& compositional() const { return comp_; }
  const std::shared_ptr<const CoordinationEnergy>& coordination() const { return coord_; }

  /// x1: B×20; cond: B×cond_dim() or 1×cond_dim() (broadcast).
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x1, const Eigen::Ref<const RowMatrixXd>& cond, TotalEval& out) const;

 private:
  std::shared_ptr<const CompositionalEnergy> comp_;
  std::shared_ptr<const CoordinationEnergy> coord_;
  BimanualCodec codec_;
  int composed_cond_dim_;
};

}  // namespace ea::energy
