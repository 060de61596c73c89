// Position-only coordination terms 0..4 (velocity, acceleration, jerk, sync, end-effector distance).
#include <cmath>

#include "energy/coordination.hpp"

namespace ea::energy {

const std::array<std::string, kNumTerms>& term_names() {
  static const std::array<std::string, kNumTerms> names = {"velocity", "acceleration", "jerk", "sync", "ee", "joint"};
  return names;
}

void CoordinationParams::validate() const {
  auto nonneg = [](double v, const char* name) {
    if (!(std::isfinite(v) && v >= 0.0))
      throw std::invalid_argument(std::string(name) + ": expected a finite value >= 0, got " + std::to_string(v));
  };
  auto positive = [](double v, const char* name) {
    if (!(std::isfinite(v) && v > 0.0))
      throw std::invalid_argument(std::string(name) + ": expected a finite value > 0, got " + std::to_string(v));
  };
  nonneg(d_ee, "d_ee");
  nonneg(d_joint, "d_joint");
  nonneg(d_link, "d_link");
  positive(sync_eps, "sync_eps");
  positive(distance_eps, "distance_eps");
  nonneg(lam, "lam");
  positive(temperature, "temperature");
  if (ik_max_iterations < 1)
    throw std::invalid_argument("ik_max_iterations: expected >= 1, got " + std::to_string(ik_max_iterations));
  positive(ik_position_tolerance, "ik_position_tolerance");
  positive(ik_orientation_tolerance, "ik_orientation_tolerance");
  nonneg(ik_damping, "ik_damping");
  positive(pinv_damping, "pinv_damping");
}

void position_terms(const Eigen::Matrix<double, 2, 3>& p, const std::array<Eigen::Matrix<double, 2, 3>, 3>& p_hist,
                    const CoordinationParams& params, Eigen::Matrix<double, 5, 1>& values,
                    Eigen::Matrix<double, 5, 6>* grad) {
  // p_hist[0] = p_{t-3}, p_hist[1] = p_{t-2}, p_hist[2] = p_{t-1}.
  const Eigen::Matrix<double, 2, 3>& p1 = p_hist[2];
  const Eigen::Matrix<double, 2, 3>& p2 = p_hist[1];
  const Eigen::Matrix<double, 2, 3>& p3 = p_hist[0];
  const Eigen::Matrix<double, 2, 3> d_vel = p - p1;
  const Eigen::Matrix<double, 2, 3> d_acc = p - 2.0 * p1 + p2;
  const Eigen::Matrix<double, 2, 3> d_jerk = p - 3.0 * p1 + 3.0 * p2 - p3;
  values[kVelocity] = d_vel.squaredNorm();
  values[kAcceleration] = d_acc.squaredNorm();
  values[kJerk] = d_jerk.squaredNorm();

  // Sync: smooth norms n_i = sqrt(|v_i|² + eps²), directions u_i = v_i / n_i.
  const double e2 = params.sync_eps * params.sync_eps;
  const Eigen::Vector3d vL = d_vel.row(0).transpose(), vR = d_vel.row(1).transpose();
  const double nL = std::sqrt(vL.squaredNorm() + e2), nR = std::sqrt(vR.squaredNorm() + e2);
  const Eigen::Vector3d uL = vL / nL, uR = vR / nR;
  const Eigen::Vector3d du = uL - uR;
  values[kSync] = (nL - nR) * (nL - nR) + du.squaredNorm();

  // End-effector distance hinge with smooth norm.
  const Eigen::Vector3d delta = (p.row(0) - p.row(1)).transpose();
  const double d = std::sqrt(delta.squaredNorm() + params.distance_eps * params.distance_eps);
  const double hinge = std::max(0.0, params.d_ee - d);
  values[kEndEffector] = hinge * hinge;

  if (!grad) return;
  grad->setZero();
  for (int arm = 0; arm < 2; ++arm) {
    grad->block<1, 3>(kVelocity, 3 * arm) = 2.0 * d_vel.row(arm);
    grad->block<1, 3>(kAcceleration, 3 * arm) = 2.0 * d_acc.row(arm);
    grad->block<1, 3>(kJerk, 3 * arm) = 2.0 * d_jerk.row(arm);
  }
  // d n_i / d v_i = u_i;  d u_i / d v_i = (I - u_i u_i^T) / n_i (symmetric).
  const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
  const Eigen::Vector3d gL = 2.0 * (nL - nR) * uL + 2.0 * ((I - uL * uL.transpose()) / nL) * du;
  const Eigen::Vector3d gR = -2.0 * (nL - nR) * uR - 2.0 * ((I - uR * uR.transpose()) / nR) * du;
  grad->block<1, 3>(kSync, 0) = gL.transpose();
  grad->block<1, 3>(kSync, 3) = gR.transpose();
  if (hinge > 0.0) {
    const Eigen::Vector3d g = -2.0 * hinge * delta / d;
    grad->block<1, 3>(kEndEffector, 0) = g.transpose();
    grad->block<1, 3>(kEndEffector, 3) = -g.transpose();
  }
}

}  // namespace ea::energy
