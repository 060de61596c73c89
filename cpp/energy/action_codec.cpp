#include "energy/action_codec.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <sstream>

namespace ea::energy {
namespace {

constexpr double kDegenerate = 1e-12;

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d s;
  s << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return s;
}

/// Gram–Schmidt rotation of r6 and, optionally, dR/dr6 (9×6, R stacked column-wise).
Eigen::Matrix3d gram_schmidt(const double* r6, Eigen::Matrix<double, 9, 6>* dR) {
  const Eigen::Vector3d a1(r6[0], r6[1], r6[2]);
  const Eigen::Vector3d a2(r6[3], r6[4], r6[5]);
  const double n1 = a1.norm();
  const bool deg1 = !(n1 > kDegenerate);
  const Eigen::Vector3d b1 = deg1 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d(a1 / n1);
  const double c = b1.dot(a2);
  const Eigen::Vector3d u = a2 - c * b1;
  const double nu = u.norm();
  const bool deg2 = !(nu > kDegenerate);
  const Eigen::Vector3d b2 = deg2 ? Eigen::Vector3d(b1.unitOrthogonal()) : Eigen::Vector3d(u / nu);
  const Eigen::Vector3d b3 = b1.cross(b2);
  Eigen::Matrix3d R;
  R.col(0) = b1;
  R.col(1) = b2;
  R.col(2) = b3;
  if (dR) {
    dR->setZero();
    if (!deg1 && !deg2) {
      const Eigen::Matrix3d I = Eigen::Matrix3d::Identity();
      // db1 = (I - b1 b1^T)/n1 da1
      const Eigen::Matrix3d db1_da1 = (I - b1 * b1.transpose()) / n1;
      // du = (I - b1 b1^T) da2 - (b1 a2^T + c I) db1
      const Eigen::Matrix3d du_da2 = I - b1 * b1.transpose();
      const Eigen::Matrix3d du_da1 = -(b1 * a2.transpose() + c * I) * db1_da1;
      const Eigen::Matrix3d P2 = (I - b2 * b2.transpose()) / nu;
      const Eigen::Matrix3d db2_da1 = P2 * du_da1;
      const Eigen::Matrix3d db2_da2 = P2 * du_da2;
      // db3 = db1 × b2 + b1 × db2
      const Eigen::Matrix3d db3_da1 = -skew(b2) * db1_da1 + skew(b1) * db2_da1;
      const Eigen::Matrix3d db3_da2 = skew(b1) * db2_da2;
      dR->block<3, 3>(0, 0) = db1_da1;
      dR->block<3, 3>(3, 0) = db2_da1;
      dR->block<3, 3>(3, 3) = db2_da2;
      dR->block<3, 3>(6, 0) = db3_da1;
      dR->block<3, 3>(6, 3) = db3_da2;
    }
  }
  return R;
}

/// Unit quaternion (x, y, z, w) with w >= 0 of a rotation matrix.
Eigen::Vector4d quaternion_xyzw(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  Eigen::Vector4d out(q.x(), q.y(), q.z(), q.w());
  if (out[3] < 0) out = -out;
  return out;
}

/// dq/dr6 (4×6) at the rotation R with quaternion q (xyzw), from dR/dr6.
Eigen::Matrix<double, 4, 6> quaternion_jacobian(const Eigen::Matrix3d& R, const Eigen::Vector4d& q,
                                                const Eigen::Matrix<double, 9, 6>& dR) {
  // ω = ½ Σ_i r_i × dr_i  (world-frame rotation rate of R)
  Eigen::Matrix<double, 3, 9> W;
  for (int i = 0; i < 3; ++i) W.block<3, 3>(0, 3 * i) = 0.5 * skew(R.col(i));
  // dq = ½ (ω, 0) ⊗ q : dq_vec = ½ (w I - [v]×) ω, dq_w = -½ v^T ω
  const Eigen::Vector3d v = q.head<3>();
  const double w = q[3];
  Eigen::Matrix<double, 4, 3> Q;
  Q.topRows<3>() = 0.5 * (w * Eigen::Matrix3d::Identity() - skew(v));
  Q.row(3) = -0.5 * v.transpose();
  return Q * W * dR;
}

}  // namespace

ArmCodec::ArmCodec() : ArmCodec(default_box_lower_relative(), default_box_upper_relative()) {}

ArmCodec::ArmCodec(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper) : lower_(lower), upper_(upper) {
  require(lower.allFinite(), "lower", "expected finite values (found NaN or Inf)");
  require(upper.allFinite(), "upper", "expected finite values (found NaN or Inf)");
  if (!((upper - lower).array() > 0.0).all()) {
    std::ostringstream os;
    os << "expected upper > lower elementwise, got lower = (" << lower.transpose() << "), upper = ("
       << upper.transpose() << ")";
    throw std::invalid_argument("upper: " + os.str());
  }
  half_ = 0.5 * (upper - lower);
  centre_ = 0.5 * (upper + lower);
}

ArmCodec ArmCodec::for_base(const Eigen::Vector3d& base_position) {
  require(base_position.allFinite(), "base_position", "expected finite values (found NaN or Inf)");
  return ArmCodec(base_position + default_box_lower_relative(), base_position + default_box_upper_relative());
}

void ArmCodec::encode_one(const double* a, double* x) const {
  for (int k = 0; k < 3; ++k) x[k] = (a[k] - centre_[k]) / half_[k];
  Eigen::Quaterniond q(a[6], a[3], a[4], a[5]);
  q.normalize();
  const Eigen::Matrix3d R = q.toRotationMatrix();
  for (int k = 0; k < 3; ++k) {
    x[3 + k] = R(k, 0);
    x[6 + k] = R(k, 1);
  }
  x[9] = 2.0 * a[7] - 1.0;
}

void ArmCodec::decode_one(const double* x, double* a) const {
  for (int k = 0; k < 3; ++k) a[k] = centre_[k] + half_[k] * x[k];
  const Eigen::Vector4d q = quaternion_xyzw(gram_schmidt(x + 3, nullptr));
  for (int k = 0; k < 4; ++k) a[3 + k] = q[k];
  a[7] = 0.5 * (x[9] + 1.0);
}

Eigen::Matrix<double, kActionDim, kInternalDim> ArmCodec::decode_jacobian_one(
    const Eigen::Ref<const Eigen::VectorXd>& x) const {
  require(x.size() == kInternalDim, "x", "expected length 10, got " + std::to_string(x.size()));
  Eigen::Matrix<double, kActionDim, kInternalDim> J = Eigen::Matrix<double, kActionDim, kInternalDim>::Zero();
  for (int k = 0; k < 3; ++k) J(k, k) = half_[k];
  Eigen::Matrix<double, 9, 6> dR;
  const Eigen::Matrix3d R = gram_schmidt(x.data() + 3, &dR);
  J.block<4, 6>(3, 3) = quaternion_jacobian(R, quaternion_xyzw(R), dR);
  J(7, 9) = 0.5;
  return J;
}

void ArmCodec::decode_vjp_one(const double* x, const double* g, double* out) const {
  for (int k = 0; k < 3; ++k) out[k] = half_[k] * g[k];
  const Eigen::Map<const Eigen::Vector4d> gq(g + 3);
  if (gq.squaredNorm() > 0.0) {
    Eigen::Matrix<double, 9, 6> dR;
    const Eigen::Matrix3d R = gram_schmidt(x + 3, &dR);
    const Eigen::Matrix<double, 6, 1> gr = quaternion_jacobian(R, quaternion_xyzw(R), dR).transpose() * gq;
    for (int k = 0; k < 6; ++k) out[3 + k] = gr[k];
  } else {
    for (int k = 0; k < 6; ++k) out[3 + k] = 0.0;
  }
  out[9] = 0.5 * g[7];
}

RowMatrixXd ArmCodec::encode(const Eigen::Ref<const RowMatrixXd>& action) const {
  require_shape(action, -1, kActionDim, "action");
  require_finite(action, "action");
  RowMatrixXd x(action.rows(), kInternalDim);
  for (Eigen::Index b = 0; b < action.rows(); ++b) {
    if (!(action.row(b).segment<4>(3).squaredNorm() > 0.0))
      throw std::invalid_argument("action: quaternion of row " + std::to_string(b) + " has zero norm");
    Eigen::Matrix<double, 1, kActionDim> a = action.row(b);
    encode_one(a.data(), x.row(b).data());
  }
  return x;
}

RowMatrixXd ArmCodec::decode(const Eigen::Ref<const RowMatrixXd>& x) const {
  require_shape(x, -1, kInternalDim, "x");
  require_finite(x, "x");
  RowMatrixXd a(x.rows(), kActionDim);
  for (Eigen::Index b = 0; b < x.rows(); ++b) {
    Eigen::Matrix<double, 1, kInternalDim> xb = x.row(b);
    decode_one(xb.data(), a.row(b).data());
  }
  return a;
}

RowMatrixXd ArmCodec::decode_jacobian(const Eigen::Ref<const RowMatrixXd>& x) const {
  require_shape(x, -1, kInternalDim, "x");
  require_finite(x, "x");
  RowMatrixXd out(x.rows(), kActionDim * kInternalDim);
  for (Eigen::Index b = 0; b < x.rows(); ++b) {
    const Eigen::VectorXd xb = x.row(b).transpose();
    const Eigen::Matrix<double, kActionDim, kInternalDim, Eigen::RowMajor> J = decode_jacobian_one(xb);
    out.row(b) = Eigen::Map<const Eigen::Matrix<double, 1, kActionDim * kInternalDim>>(J.data());
  }
  return out;
}

RowMatrixXd ArmCodec::decode_vjp(const Eigen::Ref<const RowMatrixXd>& x,
                                 const Eigen::Ref<const RowMatrixXd>& grad_action) const {
  require_shape(x, -1, kInternalDim, "x");
  require_shape(grad_action, x.rows(), kActionDim, "grad_action");
  require_finite(x, "x");
  require_finite(grad_action, "grad_action");
  RowMatrixXd out(x.rows(), kInternalDim);
  for (Eigen::Index b = 0; b < x.rows(); ++b) {
    Eigen::Matrix<double, 1, kInternalDim> xb = x.row(b);
    Eigen::Matrix<double, 1, kActionDim> gb = grad_action.row(b);
    decode_vjp_one(xb.data(), gb.data(), out.row(b).data());
  }
  return out;
}

// ------------------------------------------------------------------ bimanual

BimanualCodec::BimanualCodec()
    : left_(ArmCodec::for_base(default_left_base())), right_(ArmCodec::for_base(default_right_base())) {}

BimanualCodec::BimanualCodec(const ArmCodec& left, const ArmCodec& right) : left_(left), right_(right) {}

void require_nonzero_quaternions(const Eigen::Ref<const RowMatrixXd>& action, const std::string& name) {
  for (Eigen::Index b = 0; b < action.rows(); ++b)
    for (int arm = 0; arm < 2; ++arm)
      if (!(action.row(b).segment<4>(arm * kActionDim + 3).squaredNorm() > 0.0))
        throw std::invalid_argument(name + ": quaternion of row " + std::to_string(b) + ", " +
                                    (arm == 0 ? "left" : "right") + " arm has zero norm");
}

RowMatrixXd BimanualCodec::encode(const Eigen::Ref<const RowMatrixXd>& action) const {
  require_shape(action, -1, 2 * kActionDim, "action");
  require_finite(action, "action");
  require_nonzero_quaternions(action, "action");
  RowMatrixXd x(action.rows(), 2 * kInternalDim);
  for (Eigen::Index b = 0; b < action.rows(); ++b) {
    Eigen::Matrix<double, 1, 2 * kActionDim> a = action.row(b);
    left_.encode_one(a.data(), x.row(b).data());
    right_.encode_one(a.data() + kActionDim, x.row(b).data() + kInternalDim);
  }
  return x;
}

void BimanualCodec::decode_one(const double* x, double* a) const {
  left_.decode_one(x, a);
  right_.decode_one(x + kInternalDim, a + kActionDim);
}

void BimanualCodec::decode_vjp_one(const double* x, const double* g, double* out) const {
  left_.decode_vjp_one(x, g, out);
  right_.decode_vjp_one(x + kInternalDim, g + kActionDim, out + kInternalDim);
}

RowMatrixXd BimanualCodec::decode(const Eigen::Ref<const RowMatrixXd>& x) const {
  require_shape(x, -1, 2 * kInternalDim, "x");
  require_finite(x, "x");
  RowMatrixXd a(x.rows(), 2 * kActionDim);
  for (Eigen::Index b = 0; b < x.rows(); ++b) {
    Eigen::Matrix<double, 1, 2 * kInternalDim> xb = x.row(b);
    decode_one(xb.data(), a.row(b).data());
  }
  return a;
}

RowMatrixXd BimanualCodec::decode_jacobian(const Eigen::Ref<const RowMatrixXd>& x) const {
  require_shape(x, -1, 2 * kInternalDim, "x");
  require_finite(x, "x");
  constexpr int A = 2 * kActionDim, X = 2 * kInternalDim;
  RowMatrixXd out(x.rows(), A * X);
  for (Eigen::Index b = 0; b < x.rows(); ++b) {
    Eigen::Matrix<double, A, X, Eigen::RowMajor> J = Eigen::Matrix<double, A, X, Eigen::RowMajor>::Zero();
    const Eigen::VectorXd xl = x.row(b).head<kInternalDim>().transpose();
    const Eigen::VectorXd xr = x.row(b).tail<kInternalDim>().transpose();
    J.topLeftCorner<kActionDim, kInternalDim>() = left_.decode_jacobian_one(xl);
    J.bottomRightCorner<kActionDim, kInternalDim>() = right_.decode_jacobian_one(xr);
    out.row(b) = Eigen::Map<const Eigen::Matrix<double, 1, A * X>>(J.data());
  }
  return out;
}

RowMatrixXd BimanualCodec::decode_vjp(const Eigen::Ref<const RowMatrixXd>& x,
                                      const Eigen::Ref<const RowMatrixXd>& grad_action) const {
  require_shape(x, -1, 2 * kInternalDim, "x");
  require_shape(grad_action, x.rows(), 2 * kActionDim, "grad_action");
  require_finite(x, "x");
  require_finite(grad_action, "grad_action");
  RowMatrixXd out(x.rows(), 2 * kInternalDim);
  for (Eigen::Index b = 0; b < x.rows(); ++b) {
    Eigen::Matrix<double, 1, 2 * kInternalDim> xb = x.row(b);
    Eigen::Matrix<double, 1, 2 * kActionDim> gb = grad_action.row(b);
    decode_vjp_one(xb.data(), gb.data(), out.row(b).data());
  }
  return out;
}

}  // namespace ea::energy
