#pragma once
/// Coordination energy E_coord (docs/design.md §4, paper §3.3–3.4) on external bimanual actions.
///
/// Candidate a_t = [a_L; a_R] (16, docs/design.md §2), history = [a_{t-3}; a_{t-2}; a_{t-1}] (48, oldest
/// first, each 16 = [a_L; a_R]), current joints = [j_L(7); j_R(7)] (14, rad). Positions p are the
/// first three entries of each arm's 8-vector. Terms, k = 0..5:
///   0 E_vel  = Σ_i |p_t - p_{t-1}|²
///   1 E_acc  = Σ_i |p_t - 2 p_{t-1} + p_{t-2}|²
///   2 E_jerk = Σ_i |p_t - 3 p_{t-1} + 3 p_{t-2} - p_{t-3}|²
///   3 E_sync = (n_L - n_R)² + |v_L/n_L - v_R/n_R|²,  v_i = p_t - p_{t-1}, n_i = sqrt(|v_i|² + sync_eps²)
///   4 E_ee, tcp_distance mode (paper): max(0, d_ee - |p_L - p_R|_δ)²,  |x|_δ = sqrt(|x|² + distance_eps²)
///           hand_capsules mode:       max(0, d_hand - clearance(hand_L, hand_R))², each hand a capsule
///           rigidly attached to its TCP pose (segment along the hand's y axis, the finger-opening axis,
///           half-length hand_half_width, at hand_offset behind the TCP along the approach axis z,
///           radius hand_radius); clearance = segment distance_δ - 2 hand_radius (m). Orientation-aware,
///           no IK; gradient with respect to positions and quaternions (closest-point parameters held,
///           exact where the closest points are unique).
///   5 E_joint, joint_space mode:    max(0, d_joint - |j_L - j_R|_δ)²
///              link_distance mode:  max(0, d_link - min_{pairs} capsule_distance(FK(j_L), FK(j_R)))²
///     with j_i = IK_i(a_i, warm start j_i,current): full 6-D pose (position and orientation), damped
///     least squares, joint limits, no null-space pull. Gradient through the IK solution by the
///     implicit function theorem, dj = J⁺ [dp; dω] (J: 6×7 world Jacobian at j, damped SVD
///     pseudo-inverse σ/(σ² + pinv_damping²)), ω = 2 (w dv - dw v + v × dv) for q = (v, w) unit;
///     exact when the IK solution is the warm start's own branch (its first-order displacement is
///     the minimum-norm one), the usual guidance approximation otherwise. Not finite differences.
///     The link minimum is a hard min over capsule pairs (subgradient at ties).
/// Weights w = softmax(MLP(f) / temperature), f = [a_L(8); a_R(8); v_L(3); v_R(3)] (22, external,
/// world frame, metres), MLP output 6 logits in term order; uniform 1/6 without a network.
/// E_coord = lam Σ_k w_k E_k with w held constant (stop-gradient) for the gradient.
#include <Eigen/Core>
#include <array>
#include <functional>
#include <memory>
#include <string>

#include "common/types.hpp"

namespace ea::kinematics {
class Chain;
}
namespace ea::nn {
class Network;
}

namespace ea::energy {

/// Number of coordination terms and their order.
inline constexpr int kNumTerms = 6;
enum Term : int { kVelocity = 0, kAcceleration = 1, kJerk = 2, kSync = 3, kEndEffector = 4, kJoint = 5 };
/// "velocity", "acceleration", "jerk", "sync", "ee", "joint".
const std::array<std::string, kNumTerms>& term_names();

/// Sizes of the per-decision context.
inline constexpr int kBimanualActionDim = 16;
inline constexpr int kHistoryDim = 48;  ///< 3 × 16, oldest first
inline constexpr int kJointsDim = 14;   ///< [j_L(7); j_R(7)]
inline constexpr int kContextDim = kHistoryDim + kJointsDim;
inline constexpr int kWeightInputDim = 22;  ///< [a_L; a_R; v_L; v_R]

enum class JointTermMode { joint_space, link_distance };
enum class EndEffectorTermMode { tcp_distance, hand_capsules };

/// Parameters of E_coord. Safety distances default to the authors' released code (0.15 m / 0.12);
/// the paper states 0.001 m for both. Measured ablation (energyaction eval --d-ee/--d-joint, full
/// method, 3 bimanual tasks x 20 episodes, gamma_max 0.03): 0.001/0.001 .. 0.20/0.20 all within
/// 15.0-18.3% success and 30.0-31.7% arm-arm collisions, i.e. no measurable difference, so the
/// authors' values stay the default (see energyaction.energy's module docstring for the table).
struct CoordinationParams {
  double d_ee = 0.15;             ///< m, end-effector safety distance
  double d_joint = 0.12;          ///< rad (|j_L - j_R| in joint space), joint_space mode
  double d_link = 0.05;           ///< m, capsule surface clearance, link_distance mode
  JointTermMode joint_mode = JointTermMode::joint_space;
  EndEffectorTermMode ee_mode = EndEffectorTermMode::tcp_distance;
  /// m, hand-capsule surface clearance below which E_ee fires (hand_capsules mode). 0.03: the experts'
  /// keyposes keep >= 0.040 m on all 13 bimanual tasks, while two parallel Panda hands touch at 0.
  double d_hand = 0.03;
  /// Hand capsule of the Panda hand (panda.urdf collision box 0.06 × 0.2 × 0.058 m centred 0.029 m
  /// above the flange, TCP 0.105 m above it): segment half-length (m) along hand y, radius (m), and
  /// distance (m) of the segment's centre behind the TCP along hand z.
  double hand_half_width = 0.07;
  double hand_radius = 0.03;
  double hand_offset = 0.076;
  double sync_eps = 0.01;         ///< m, smooth-norm epsilon of the sync term
  double distance_eps = 1e-9;     ///< m (or rad), smooth-norm epsilon of the distance terms
  double lam = 1.0;               ///< global scale of E_coord
  double temperature = 1.0;       ///< softmax temperature of the weights
  int ik_max_iterations = 50;     ///< warm-started solves converge in <= ~17 iterations; unreachable ones stall by ~30
  double ik_position_tolerance = 1e-10;     ///< m
  double ik_orientation_tolerance = 1e-10;  ///< rad
  double ik_damping = 1e-4;                 ///< LM damping mu_0 of the IK iterations (m²)
  double pinv_damping = 1e-4;               ///< damping of J⁺ in the IK gradient
  /// Throws std::invalid_argument naming the offending field.
  void validate() const;
};

/// Which gradients evaluate() computes.
enum class GradientMode { none, total, per_term };

/// Output of CoordinationEnergy::evaluate, B rows.
struct CoordinationEval {
  Eigen::VectorXd energy;     ///< B, E_coord = lam Σ w_k E_k
  RowMatrixXd terms;          ///< B×6, raw E_k
  RowMatrixXd weights;        ///< B×6, softmax weights (rows sum to 1)
  RowMatrixXd grad;           ///< B×16, dE_coord/da (GradientMode::total or per_term; else empty)
  RowMatrixXd term_grads;     ///< B×96, dE_k/da at [k*16 + j] (GradientMode::per_term; else empty)
  RowMatrixXd joints;         ///< B×14, IK solutions [j_L; j_R]
  Eigen::ArrayXXi ik_converged;  ///< B×2, 1 when the arm's IK met both tolerances
  RowMatrixXd ik_error;       ///< B×2, final IK position error (m)
  Eigen::VectorXd link_distance;  ///< B, min capsule distance (m), link_distance mode; else empty
  Eigen::VectorXd hand_clearance;  ///< B, hand-capsule clearance (m), hand_capsules mode; else empty
};

/// Ω(q) (3×4) of a unit quaternion q = (v, w) (x, y, z, w): the world-frame rotation vector of a
/// quaternion change, ω = Ω dq = 2 [(w I + [v]×) dv - v dw].
Eigen::Matrix<double, 3, 4> quaternion_rate_jacobian(const Eigen::Vector4d& q_unit);

/// Hand-capsule clearance (m) between two arms' hands at external poses a_L, a_R (8 each: position,
/// quaternion (x, y, z, w) of any nonzero norm, gripper) and, if grad is given, its gradient with respect
/// to [a_L; a_R] (16; gripper entries 0). Uses params' hand_* geometry and distance_eps.
double hand_clearance(const double* a_left, const double* a_right, const CoordinationParams& params,
                      Eigen::Matrix<double, 16, 1>* grad);
/// B hand clearances (m) of a B×16 action (checked: shape, finiteness, nonzero quaternions).
Eigen::VectorXd hand_clearance(const Eigen::Ref<const RowMatrixXd>& action, const CoordinationParams& params);

/// Position-only terms 0..4 for one candidate: p (2×3 rows L, R) and p_hist (3 steps × 2 arms × 3,
/// oldest first). values[k] = E_k; grad (5×6, optional) = dE_k/d[p_L; p_R].
void position_terms(const Eigen::Matrix<double, 2, 3>& p, const std::array<Eigen::Matrix<double, 2, 3>, 3>& p_hist,
                    const CoordinationParams& params, Eigen::Matrix<double, 5, 1>& values,
                    Eigen::Matrix<double, 5, 6>* grad);

/// E_coord with both arms' kinematic chains (world base poses already set) and an optional
/// weight network (input 22, output 6; float32 nn runtime). Immutable and safe to share.
class CoordinationEnergy {
 public:
  CoordinationEnergy(const CoordinationParams& params, std::shared_ptr<const kinematics::Chain> left_chain,
                     std::shared_ptr<const kinematics::Chain> right_chain,
                     std::shared_ptr<const nn::Network> weight_network = nullptr);

  const CoordinationParams& params() const { return params_; }
  const std::shared_ptr<const kinematics::Chain>& left_chain() const { return left_; }
  const std::shared_ptr<const kinematics::Chain>& right_chain() const { return right_; }
  const std::shared_ptr<const nn::Network>& weight_network() const { return net_; }

  /// Runs main() here and side() possibly concurrently, returning when both have finished
  /// (denoise::Field::fork_join). Empty: main() then side().
  using ForkJoin = std::function<void(const std::function<void()>& main, const std::function<void()>& side)>;

  /// action: B×16; history: B×48 or 1×48 (broadcast); joints: B×14 or 1×14 (broadcast).
  /// fork_join: the joint term's 2B IK solves ((row, arm) pairs in that order) are split in two
  /// halves, the second run as side() (e.g. on a composed field's helper thread, as GuidedField
  /// does). Every solve is independent, so the result is bit-identical with or without it.
  void evaluate(const Eigen::Ref<const RowMatrixXd>& action, const Eigen::Ref<const RowMatrixXd>& history,
                const Eigen::Ref<const RowMatrixXd>& joints, GradientMode gradient, CoordinationEval& out,
                const ForkJoin& fork_join = ForkJoin()) const;

  /// Adaptive weights only: B×6 (history as in evaluate).
  RowMatrixXd weights(const Eigen::Ref<const RowMatrixXd>& action, const Eigen::Ref<const RowMatrixXd>& history) const;

 private:
  CoordinationParams params_;
  std::shared_ptr<const kinematics::Chain> left_, right_;
  std::shared_ptr<const nn::Network> net_;
};

}  // namespace ea::energy
