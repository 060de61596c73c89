#pragma once
/// The common-frame field interface every policy, composition and guidance implements (docs/design.md §2).
#include <functional>
#include <memory>

#include "common/types.hpp"

namespace ea::denoise {

/// Output of a field at flow-matching time s, all B×dim in the internal (normalised) frame.
struct FieldEval {
  RowMatrixXd x1_hat;   ///< one-step clean estimate, x1_hat = x_s + (1-s) v
  RowMatrixXd eps_hat;  ///< noise estimate, eps_hat = x_s - s v
  RowMatrixXd v;        ///< flow-matching velocity, v = x1_hat - eps_hat
};

/// A denoising field in the common frame: s ∈ [0,1], s=0 pure noise, s=1 data,
/// x_s = (1-s) eps + s x1. Any kind (flow matching, DDPM/DDIM epsilon models, compositions,
/// guided fields, Python objects) implements this, so every sampler works on every field.
/// Implementations must be safe to call concurrently from one thread at a time per instance
/// (samplers call evaluate() sequentially). The fields of this project that keep scratch buffers
/// (policies, EpsilonField, ComposedField) serialise concurrent callers with a per-instance mutex,
/// so Python threads may share them.
class Field {
 public:
  virtual ~Field() = default;
  /// Dimension D of x (10 per arm, 20 bimanual).
  virtual int dim() const = 0;
  /// Dimension C of the condition vector (0 if the field takes none).
  virtual int cond_dim() const = 0;
  /// Evaluate on a batch. x: B×D at FM time s ∈ [0,1]; cond: B×C (ignored when use_condition is
  /// false, i.e. condition dropped; may then have 0 rows). out is resized to B×D.
  virtual void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s,
                        const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition,
                        FieldEval& out) const = 0;
  /// Conditioned and condition-dropped evaluation at the same (x, s), as composition needs it.
  /// Default: two evaluate() calls; network policies override it with one 2B-row forward pass.
  virtual void evaluate_pair(const Eigen::Ref<const RowMatrixXd>& x, double s,
                             const Eigen::Ref<const RowMatrixXd>& cond, FieldEval& conditioned,
                             FieldEval& unconditioned) const {
    evaluate(x, s, cond, true, conditioned);
    evaluate(x, s, cond, false, unconditioned);
  }
  /// Runs main() on the calling thread and side() concurrently on a helper thread that this field
  /// owns for its own parallel evaluation, if it has one (compose::ComposedField), else main() then
  /// side() here; returns when both have finished (main()'s exception first, else side()'s). Lets a
  /// field that wraps this one (energy::GuidedField) split independent work of its own without a
  /// second helper thread competing for the other core. Callers' results must not depend on where
  /// side() runs. Not to be called from inside this field's evaluate().
  virtual void fork_join(const std::function<void()>& main, const std::function<void()>& side) const {
    main();
    side();
  }
};

using FieldPtr = std::shared_ptr<const Field>;

/// Throws std::invalid_argument naming `argument` unless s is a finite time in [0, 1].
inline void require_time(double s, const std::string& argument = "s") {
  if (!(s >= 0.0 && s <= 1.0)) {
    std::ostringstream os;
    os << "expected a finite FM time in [0, 1], got " << s;
    require(false, argument, os.str());
  }
}

/// Throws unless cond is B×cond_dim; a field with cond_dim 0 also accepts an empty (0×0) cond.
inline void check_condition(const Field& field, Eigen::Index batch, const Eigen::Ref<const RowMatrixXd>& cond,
                            const std::string& argument = "cond") {
  if (field.cond_dim() == 0 && cond.size() == 0) return;
  require_shape(cond, batch, field.cond_dim(), argument);
}

/// Shape checks every Field::evaluate performs: x B×dim, cond B×cond_dim when use_condition.
inline void check_evaluate_args(const Field& field, const Eigen::Ref<const RowMatrixXd>& x, double s,
                                const Eigen::Ref<const RowMatrixXd>& cond, bool use_condition) {
  require_shape(x, -1, field.dim(), "x");
  require_time(s);
  if (use_condition) check_condition(field, x.rows(), cond);
}

/// Fill x1_hat and eps_hat of `out` from x and out.v (velocity already set).
inline void complete_from_velocity(const Eigen::Ref<const RowMatrixXd>& x, double s, FieldEval& out) {
  out.x1_hat = x + (1.0 - s) * out.v;
  out.eps_hat = x - s * out.v;
}

}  // namespace ea::denoise
