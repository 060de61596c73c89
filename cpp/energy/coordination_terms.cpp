// Position-only coordination terms 0..4 (velocity, acceleration, jerk, sync, end-effector distance).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "energy/action_codec.hpp"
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
  nonneg(d_hand, "d_hand");
  nonneg(hand_half_width, "hand_half_width");
  nonneg(hand_radius, "hand_radius");
  if (!std::isfinite(hand_offset))
    throw std::invalid_argument("hand_offset: expected a finite value, got " + std::to_string(hand_offset));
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

namespace {

/// Hand capsule of one arm's external pose (8 numbers): segment end points and the pose.
struct HandSegment {
  Eigen::Vector3d p0, p1, origin;
  Eigen::Vector4d q_unit;
  double q_norm = 1.0;
};

HandSegment hand_segment(const double* a, const CoordinationParams& params) {
  HandSegment h;
  const Eigen::Vector4d q(a[3], a[4], a[5], a[6]);
  h.q_norm = q.norm();
  h.q_unit = q / h.q_norm;
  const Eigen::Matrix3d R = Eigen::Quaterniond(h.q_unit[3], h.q_unit[0], h.q_unit[1], h.q_unit[2]).toRotationMatrix();
  h.origin = Eigen::Vector3d(a[0], a[1], a[2]);
  const Eigen::Vector3d centre = h.origin - params.hand_offset * R.col(2);
  h.p0 = centre - params.hand_half_width * R.col(1);
  h.p1 = centre + params.hand_half_width * R.col(1);
  return h;
}

/// d(n · point)/d(position, quaternion) of a point rigidly attached to hand h (offset w = point - origin,
/// world frame): position n; quaternion Ω(q)^T (w × n) / |q| (quaternion_rate_jacobian).
void rigid_point_gradient(const HandSegment& h, const Eigen::Vector3d& point, const Eigen::Vector3d& n, double* g) {
  const Eigen::Vector3d torque = (point - h.origin).cross(n);
  const Eigen::Vector4d gq = quaternion_rate_jacobian(h.q_unit).transpose() * torque / h.q_norm;
  for (int k = 0; k < 3; ++k) g[k] = n[k];
  for (int k = 0; k < 4; ++k) g[3 + k] = gq[k];
  g[7] = 0.0;
}

/// Closest points of segments [p0, p1] and [r0, r1]: parameters (s, t) in [0, 1]².
void closest_segment_parameters(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& r0,
                                const Eigen::Vector3d& r1, double& s, double& t) {
  const Eigen::Vector3d d1 = p1 - p0, d2 = r1 - r0, r = p0 - r0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double tiny = 1e-15;
  if (a <= tiny && e <= tiny) { s = t = 0.0; return; }
  if (a <= tiny) { s = 0.0; t = std::clamp(f / e, 0.0, 1.0); return; }
  const double c = d1.dot(r);
  if (e <= tiny) { t = 0.0; s = std::clamp(-c / a, 0.0, 1.0); return; }
  const double b = d1.dot(d2), denom = a * e - b * b;
  s = denom > tiny ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  t = (b * s + f) / e;
  if (t < 0.0) { t = 0.0; s = std::clamp(-c / a, 0.0, 1.0); }
  else if (t > 1.0) { t = 1.0; s = std::clamp((b - c) / a, 0.0, 1.0); }
}

}  // namespace

Eigen::Matrix<double, 3, 4> quaternion_rate_jacobian(const Eigen::Vector4d& q_unit) {
  const Eigen::Vector3d v = q_unit.head<3>();
  const double w = q_unit[3];
  Eigen::Matrix3d skew_v;
  skew_v << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  Eigen::Matrix<double, 3, 4> Omega;
  Omega.leftCols<3>() = 2.0 * (w * Eigen::Matrix3d::Identity() + skew_v);
  Omega.col(3) = -2.0 * v;
  return Omega;
}

Eigen::VectorXd hand_clearance(const Eigen::Ref<const RowMatrixXd>& action, const CoordinationParams& params) {
  require_shape(action, -1, kBimanualActionDim, "action");
  require_finite(action, "action");
  require_nonzero_quaternions(action, "action");
  Eigen::VectorXd out(action.rows());
  for (Eigen::Index b = 0; b < action.rows(); ++b) {
    const Eigen::Matrix<double, 1, kBimanualActionDim> a = action.row(b);
    out[b] = hand_clearance(a.data(), a.data() + 8, params, nullptr);
  }
  return out;
}

double hand_clearance(const double* a_left, const double* a_right, const CoordinationParams& params,
                      Eigen::Matrix<double, 16, 1>* grad) {
  const HandSegment L = hand_segment(a_left, params), R = hand_segment(a_right, params);
  double s = 0.0, t = 0.0;
  closest_segment_parameters(L.p0, L.p1, R.p0, R.p1, s, t);
  const Eigen::Vector3d cl = L.p0 + s * (L.p1 - L.p0), cr = R.p0 + t * (R.p1 - R.p0);
  const Eigen::Vector3d delta = cl - cr;
  const double d = std::sqrt(delta.squaredNorm() + params.distance_eps * params.distance_eps);
  if (grad) {
    // Envelope theorem: with (s, t) optimal, d(distance) = n · (d cl - d cr), each closest point moving
    // rigidly with its hand.
    const Eigen::Vector3d n = delta / d;
    rigid_point_gradient(L, cl, n, grad->data());
    rigid_point_gradient(R, cr, -n, grad->data() + 8);
  }
  return d - 2.0 * params.hand_radius;
}

}  // namespace ea::energy
