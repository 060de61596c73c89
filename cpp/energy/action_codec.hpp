#pragma once
/// Keypose action codec (docs/design.md §2): external per-arm action a = [p(3) m, q(4) xyzw, g(1)] (8)
/// ↔ internal denoising vector x = [p_n(3), r6(6), g_n(1)] (10).
///   p_n = 2 (p - lower) / (upper - lower) - 1   (affine, not clamped)
///   r6  = [R(:,0); R(:,1)]                       (first two columns of R(q/|q|), column-major)
///   g_n = 2 g - 1                                (affine, not clamped)
/// Decoding Gram–Schmidt-projects r6 to a rotation and returns the unit quaternion with w >= 0.
/// Bimanual: a = [a_L; a_R] (16) ↔ x = [x_L; x_R] (20), left first.
#include <Eigen/Core>
#include <string>

#include "common/dual_arm_layout.hpp"
#include "common/types.hpp"

namespace ea::energy {

/// Size of the external per-arm action [p, q xyzw, g].
inline constexpr int kActionDim = 8;
/// Size of the internal per-arm vector [p_n, r6, g_n].
inline constexpr int kInternalDim = 10;

/// Default workspace box relative to an arm base (base frame = world orientation), metres:
/// x ∈ [-0.1, 0.9], y ∈ [-1.0, 1.0], z ∈ [-0.1, 0.9]. It covers the Panda's useful reach over
/// the table for either arm, so base-frame-normalised left and right vectors share one scale.
inline Eigen::Vector3d default_box_lower_relative() { return {-0.1, -1.0, -0.1}; }
inline Eigen::Vector3d default_box_upper_relative() { return {0.9, 1.0, 0.9}; }

/// Per-arm codec with a world-frame workspace box [lower, upper] (metres, upper > lower).
class ArmCodec {
 public:
  /// Default box for an arm whose base is at the world origin.
  ArmCodec();
  /// Box given in the world frame; throws std::invalid_argument unless upper > lower elementwise.
  ArmCodec(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper);
  /// Default box (default_box_*_relative) translated to an arm base at `base_position` (world, m).
  static ArmCodec for_base(const Eigen::Vector3d& base_position);

  const Eigen::Vector3d& lower() const { return lower_; }
  const Eigen::Vector3d& upper() const { return upper_; }

  /// action: B×8 (quaternions need not be unit, must be non-zero) → B×10.
  RowMatrixXd encode(const Eigen::Ref<const RowMatrixXd>& action) const;
  /// x: B×10 → B×8 with unit quaternions (w >= 0). Degenerate r6 columns (norm < 1e-12) fall back
  /// to a fixed orthonormal completion (finite output, zero Jacobian there).
  RowMatrixXd decode(const Eigen::Ref<const RowMatrixXd>& x) const;
  /// Jacobian d decode / d x of one internal vector (length 10): 8×10. The quaternion rows are
  /// dq = ½ (ω, 0) ⊗ q with ω the world-frame rotation rate of the Gram–Schmidt rotation.
  Eigen::Matrix<double, kActionDim, kInternalDim> decode_jacobian_one(
      const Eigen::Ref<const Eigen::VectorXd>& x) const;
  /// Batched Jacobians: B×80, row b = row-major 8×10 Jacobian at x.row(b).
  RowMatrixXd decode_jacobian(const Eigen::Ref<const RowMatrixXd>& x) const;
  /// Vector–Jacobian product J_dec(x)^T grad_action: x B×10, grad_action B×8 → B×10.
  RowMatrixXd decode_vjp(const Eigen::Ref<const RowMatrixXd>& x,
                         const Eigen::Ref<const RowMatrixXd>& grad_action) const;

  /// Single-row kernels (no checks); x and action are contiguous length-10 / length-8 buffers.
  void encode_one(const double* action, double* x) const;
  void decode_one(const double* x, double* action) const;
  /// out(10) = J_dec(x)^T g(8).
  void decode_vjp_one(const double* x, const double* g, double* out) const;

 private:
  Eigen::Vector3d lower_, upper_, half_, centre_;
};

/// Bimanual codec: left arm slice first (action 0..7 ↔ x 0..9), right arm second.
class BimanualCodec {
 public:
  /// Default: ArmCodec::for_base((0, +0.37, 0)) left, ArmCodec::for_base((0, -0.37, 0)) right.
  BimanualCodec();
  BimanualCodec(const ArmCodec& left, const ArmCodec& right);

  const ArmCodec& left() const { return left_; }
  const ArmCodec& right() const { return right_; }

  /// action: B×16 → B×20.
  RowMatrixXd encode(const Eigen::Ref<const RowMatrixXd>& action) const;
  /// x: B×20 → B×16.
  RowMatrixXd decode(const Eigen::Ref<const RowMatrixXd>& x) const;
  /// Batched Jacobians: B×320, row b = row-major 16×20 block-diagonal Jacobian.
  RowMatrixXd decode_jacobian(const Eigen::Ref<const RowMatrixXd>& x) const;
  /// J_dec(x)^T grad_action: x B×20, grad_action B×16 → B×20.
  RowMatrixXd decode_vjp(const Eigen::Ref<const RowMatrixXd>& x,
                         const Eigen::Ref<const RowMatrixXd>& grad_action) const;

  void decode_one(const double* x, double* action) const;
  void decode_vjp_one(const double* x, const double* g, double* out) const;

 private:
  ArmCodec left_, right_;
};

/// World positions of the two arm bases (docs/design.md §6): left (0, +0.37, 0), right (0, -0.37, 0).
/// Throws std::invalid_argument ("<name>: quaternion of row b, left|right arm has zero norm") if a
/// row of a B×16 bimanual action has an all-zero quaternion.
void require_nonzero_quaternions(const Eigen::Ref<const RowMatrixXd>& action, const std::string& name);

inline Eigen::Vector3d default_left_base() { return {0.0, kDualArmBaseY, 0.0}; }
inline Eigen::Vector3d default_right_base() { return {0.0, -kDualArmBaseY, 0.0}; }

}  // namespace ea::energy
