// CoordinationEnergy: IK-based joint term, adaptive weights and the weighted sum.
#include "energy/coordination.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <vector>

#include "energy/action_codec.hpp"
#include "kinematics/chain.hpp"
#include "nn/network.hpp"

namespace ea::energy {
namespace {

constexpr int kArmJoints = 7;
constexpr double kFeatureClamp = 1e6;  // weight-network inputs are clamped before the float cast

/// Row `b` of a matrix that has B rows or a single broadcast row.
inline Eigen::Index broadcast_row(const Eigen::Ref<const RowMatrixXd>& m, Eigen::Index b) {
  return m.rows() == 1 ? 0 : b;
}

/// Target pose of one arm's external action (8 numbers) and its unit quaternion.
Eigen::Isometry3d target_pose(const double* a, Eigen::Vector4d& q_unit, double& q_norm) {
  Eigen::Vector4d q(a[3], a[4], a[5], a[6]);
  q_norm = q.norm();
  q_unit = q / q_norm;
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Quaterniond(q_unit[3], q_unit[0], q_unit[1], q_unit[2]).toRotationMatrix();
  T.translation() = Eigen::Vector3d(a[0], a[1], a[2]);
  return T;
}

/// dE/d(action of one arm) from dE/dj through the IK solution: dj = J⁺ [dp; dω], J with the
/// columns of joints resting on a limit removed (active set), ω = Ω(q) dq / |q|.
void backprop_through_ik(const kinematics::Chain& chain, const Eigen::VectorXd& j, const Eigen::VectorXd& grad_j,
                         const Eigen::Vector4d& q_unit, double q_norm, double pinv_damping, double* grad_action) {
  Eigen::Matrix<double, 6, Eigen::Dynamic> J = chain.jacobian(j);
  const Eigen::VectorXd& lo = chain.lower_limits();
  const Eigen::VectorXd& hi = chain.upper_limits();
  for (int k = 0; k < J.cols(); ++k)
    if (j[k] <= lo[k] + 1e-12 || j[k] >= hi[k] - 1e-12) J.col(k).setZero();
  // (J⁺)^T g = U diag(σ/(σ² + μ²)) V^T g
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(J), Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Eigen::VectorXd& sigma = svd.singularValues();
  const double mu2 = pinv_damping * pinv_damping;
  const Eigen::VectorXd gain = (sigma.array() / (sigma.array().square() + mu2)).matrix();
  const Eigen::Matrix<double, 6, 1> g_pose = svd.matrixU() * (gain.asDiagonal() * (svd.matrixV().transpose() * grad_j));
  for (int k = 0; k < 3; ++k) grad_action[k] += g_pose[k];
  // Chain rule through q / |q| adds 1/|q|.
  const Eigen::Vector4d g_q = quaternion_rate_jacobian(q_unit).transpose() * g_pose.tail<3>() / q_norm;
  for (int k = 0; k < 4; ++k) grad_action[3 + k] += g_q[k];
}

void check_chain(const std::shared_ptr<const kinematics::Chain>& chain, const char* name) {
  if (!chain) throw std::invalid_argument(std::string(name) + ": expected a kinematic chain, got None");
  if (chain->num_joints() != kArmJoints)
    throw std::invalid_argument(std::string(name) + ": expected a 7-joint arm chain, got " +
                                std::to_string(chain->num_joints()) + " joints");
}

}  // namespace

CoordinationEnergy::CoordinationEnergy(const CoordinationParams& params,
                                       std::shared_ptr<const kinematics::Chain> left_chain,
                                       std::shared_ptr<const kinematics::Chain> right_chain,
                                       std::shared_ptr<const nn::Network> weight_network)
    : params_(params), left_(std::move(left_chain)), right_(std::move(right_chain)), net_(std::move(weight_network)) {
  params_.validate();
  check_chain(left_, "left_chain");
  check_chain(right_, "right_chain");
  if (params_.joint_mode == JointTermMode::link_distance) {
    require(!left_->capsules().empty(), "left_chain", "link_distance mode needs link capsules, the chain has none");
    require(!right_->capsules().empty(), "right_chain", "link_distance mode needs link capsules, the chain has none");
  }
  if (net_) {
    require(net_->input_dim() == kWeightInputDim, "weight_network",
            "expected input_dim 22 ([a_L; a_R; v_L; v_R]), got " + std::to_string(net_->input_dim()));
    require(net_->output_dim() == kNumTerms, "weight_network",
            "expected output_dim 6 (one logit per term), got " + std::to_string(net_->output_dim()));
    require(net_->cond_dim() == 0, "weight_network",
            "expected cond_dim 0, got " + std::to_string(net_->cond_dim()));
  }
}

RowMatrixXd CoordinationEnergy::weights(const Eigen::Ref<const RowMatrixXd>& action,
                                        const Eigen::Ref<const RowMatrixXd>& history) const {
  require_shape(action, -1, kBimanualActionDim, "action");
  require(history.rows() == 1 || history.rows() == action.rows(), "history",
          "expected 1 or " + std::to_string(action.rows()) + " rows, got " + std::to_string(history.rows()));
  require_shape(history, history.rows(), kHistoryDim, "history");
  require_finite(action, "action");
  require_finite(history, "history");
  const Eigen::Index B = action.rows();
  RowMatrixXd w(B, kNumTerms);
  if (!net_) {
    w.setConstant(1.0 / kNumTerms);
    return w;
  }
  RowMatrixXf features(B, kWeightInputDim);
  for (Eigen::Index b = 0; b < B; ++b) {
    const Eigen::Index hb = broadcast_row(history, b);
    for (int k = 0; k < kBimanualActionDim; ++k) features(b, k) = static_cast<float>(std::clamp(action(b, k), -kFeatureClamp, kFeatureClamp));
    for (int arm = 0; arm < 2; ++arm)
      for (int k = 0; k < 3; ++k) {
        const double v = action(b, 8 * arm + k) - history(hb, 32 + 8 * arm + k);
        features(b, kBimanualActionDim + 3 * arm + k) = static_cast<float>(std::clamp(v, -kFeatureClamp, kFeatureClamp));
      }
  }
  RowMatrixXf logits;
  const Eigen::VectorXf t = Eigen::VectorXf::Zero(B);
  const RowMatrixXf no_cond(B, 0);
  net_->forward(features, t, no_cond, logits);
  for (Eigen::Index b = 0; b < B; ++b) {
    Eigen::Matrix<double, 1, kNumTerms> z = logits.row(b).cast<double>() / params_.temperature;
    if (!z.allFinite())
      throw std::runtime_error("weight_network: non-finite logits for row " + std::to_string(b));
    z.array() -= z.maxCoeff();
    const Eigen::Matrix<double, 1, kNumTerms> e = z.array().exp().matrix();
    w.row(b) = e / e.sum();
  }
  return w;
}

void CoordinationEnergy::evaluate(const Eigen::Ref<const RowMatrixXd>& action,
                                  const Eigen::Ref<const RowMatrixXd>& history,
                                  const Eigen::Ref<const RowMatrixXd>& joints, GradientMode gradient,
                                  CoordinationEval& out, const ForkJoin& fork_join) const {
  require_shape(action, -1, kBimanualActionDim, "action");
  const Eigen::Index B = action.rows();
  require(joints.rows() == 1 || joints.rows() == B, "joints",
          "expected 1 or " + std::to_string(B) + " rows, got " + std::to_string(joints.rows()));
  require_shape(joints, joints.rows(), kJointsDim, "joints");
  require_finite(joints, "joints");
  require_nonzero_quaternions(action, "action");
  out.weights = weights(action, history);  // checks action/history shapes and finiteness

  const bool want_grad = gradient != GradientMode::none;
  const bool per_term = gradient == GradientMode::per_term;
  out.energy.resize(B);
  out.terms.resize(B, kNumTerms);
  out.joints.resize(B, kJointsDim);
  out.ik_converged.resize(B, 2);
  out.ik_error.resize(B, 2);
  if (want_grad) out.grad.setZero(B, kBimanualActionDim); else out.grad.resize(0, 0);
  if (per_term) out.term_grads.setZero(B, kNumTerms * kBimanualActionDim); else out.term_grads.resize(0, 0);
  const bool link_mode = params_.joint_mode == JointTermMode::link_distance;
  if (link_mode) out.link_distance.resize(B); else out.link_distance.resize(0);
  const bool hand_mode = params_.ee_mode == EndEffectorTermMode::hand_capsules;
  if (hand_mode) out.hand_clearance.resize(B); else out.hand_clearance.resize(0);

  kinematics::IkOptions ik_opt;
  ik_opt.max_iterations = params_.ik_max_iterations;
  ik_opt.position_tolerance = params_.ik_position_tolerance;
  ik_opt.orientation_tolerance = params_.ik_orientation_tolerance;
  ik_opt.damping = params_.ik_damping;
  ik_opt.use_orientation = true;
  ik_opt.rest_pose.resize(0);   // no null-space pull: stay on the warm start's branch
  ik_opt.limit_margin = 0.0;
  ik_opt.num_restarts = 0;
  const kinematics::Chain* chains[2] = {left_.get(), right_.get()};

  // Joint term, first pass: IK of both arms of every row from the current joints, as 2B
  // independent (row, arm) solves; with fork_join the second half runs as its side task.
  const Eigen::Index num_solves = 2 * B;
  std::vector<Eigen::Vector4d> q_unit(static_cast<size_t>(num_solves));
  std::vector<double> q_norm(static_cast<size_t>(num_solves));
  auto solve = [&](Eigen::Index begin, Eigen::Index end) {
    for (Eigen::Index t = begin; t < end; ++t) {
      const Eigen::Index b = t / 2;
      const int arm = static_cast<int>(t % 2);
      const size_t i = static_cast<size_t>(t);
      const Eigen::Isometry3d T = target_pose(action.row(b).data() + 8 * arm, q_unit[i], q_norm[i]);
      const Eigen::VectorXd j0 = joints.row(broadcast_row(joints, b)).segment<kArmJoints>(kArmJoints * arm).transpose();
      const kinematics::IkResult r = chains[arm]->ik(T, j0, ik_opt);
      out.joints.row(b).segment<kArmJoints>(kArmJoints * arm) = r.q.transpose();
      out.ik_converged(b, arm) = r.converged ? 1 : 0;
      out.ik_error(b, arm) = r.position_error;
    }
  };
  const Eigen::Index half = num_solves / 2;
  if (fork_join && num_solves >= 2) {
    fork_join([&] { solve(0, half); }, [&] { solve(half, num_solves); });
  } else {
    solve(0, num_solves);
  }

  Eigen::Matrix<double, 2, 3> p;
  std::array<Eigen::Matrix<double, 2, 3>, 3> p_hist;
  Eigen::Matrix<double, 5, 1> pos_values;
  Eigen::Matrix<double, 5, 6> pos_grad;
  Eigen::Matrix<double, kNumTerms, kBimanualActionDim> term_grad;
  for (Eigen::Index b = 0; b < B; ++b) {
    const Eigen::Index hb = broadcast_row(history, b);
    const Eigen::Matrix<double, 1, kBimanualActionDim> a = action.row(b);
    for (int arm = 0; arm < 2; ++arm) {
      p.row(arm) = a.segment<3>(8 * arm);
      for (int step = 0; step < 3; ++step) p_hist[step].row(arm) = history.row(hb).segment<3>(16 * step + 8 * arm);
    }
    position_terms(p, p_hist, params_, pos_values, want_grad ? &pos_grad : nullptr);
    Eigen::Matrix<double, 16, 1> hand_grad;
    double hand_hinge = 0.0;
    if (hand_mode) {  // E_ee from the hands' capsules instead of the TCP distance
      const double clearance = hand_clearance(a.data(), a.data() + 8, params_, want_grad ? &hand_grad : nullptr);
      out.hand_clearance[b] = clearance;
      hand_hinge = std::max(0.0, params_.d_hand - clearance);
      pos_values[kEndEffector] = hand_hinge * hand_hinge;
    }
    for (int k = 0; k < 5; ++k) out.terms(b, k) = pos_values[k];
    if (want_grad) {
      term_grad.setZero();
      for (int k = 0; k < 5; ++k) {
        term_grad.block<1, 3>(k, 0) = pos_grad.block<1, 3>(k, 0);
        term_grad.block<1, 3>(k, 8) = pos_grad.block<1, 3>(k, 3);
      }
      if (hand_mode) term_grad.row(kEndEffector) = -2.0 * hand_hinge * hand_grad.transpose();
    }

    // Joint term, second pass: the IK solutions of the first.
    Eigen::VectorXd j[2];
    for (int arm = 0; arm < 2; ++arm) j[arm] = out.joints.row(b).segment<kArmJoints>(kArmJoints * arm).transpose();
    Eigen::VectorXd grad_j[2];
    double hinge = 0.0;
    if (!link_mode) {
      const Eigen::VectorXd D = j[0] - j[1];
      const double d = std::sqrt(D.squaredNorm() + params_.distance_eps * params_.distance_eps);
      hinge = std::max(0.0, params_.d_joint - d);
      if (want_grad && hinge > 0.0) {
        grad_j[0] = -2.0 * hinge * D / d;
        grad_j[1] = -grad_j[0];
      }
    } else {
      const kinematics::LinkDistance ld = kinematics::min_link_distance(*left_, j[0], *right_, j[1], want_grad);
      out.link_distance[b] = ld.distance;
      hinge = std::max(0.0, params_.d_link - ld.distance);
      if (want_grad && hinge > 0.0) {
        grad_j[0] = -2.0 * hinge * ld.gradient_a;
        grad_j[1] = -2.0 * hinge * ld.gradient_b;
      }
    }
    out.terms(b, kJoint) = hinge * hinge;
    if (want_grad && hinge > 0.0)
      for (int arm = 0; arm < 2; ++arm) {
        Eigen::Matrix<double, 8, 1> g_arm = Eigen::Matrix<double, 8, 1>::Zero();
        const size_t i = static_cast<size_t>(2 * b + arm);
        backprop_through_ik(*chains[arm], j[arm], grad_j[arm], q_unit[i], q_norm[i], params_.pinv_damping,
                            g_arm.data());
        term_grad.block<1, 8>(kJoint, 8 * arm) = g_arm.transpose();
      }

    const Eigen::Matrix<double, 1, kNumTerms> w = out.weights.row(b);
    out.energy[b] = params_.lam * w.dot(out.terms.row(b));
    if (want_grad) {
      out.grad.row(b) = params_.lam * (w * term_grad);
      if (per_term)
        out.term_grads.row(b) = Eigen::Map<const Eigen::Matrix<double, 1, kNumTerms * kBimanualActionDim>>(
            Eigen::Matrix<double, kNumTerms, kBimanualActionDim, Eigen::RowMajor>(term_grad).data());
    }
  }
}

}  // namespace ea::energy
