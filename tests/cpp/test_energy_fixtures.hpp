#pragma once
// Shared fixtures of the energy tests: Panda chains, a conditional analytic arm field, a bimanual
// scene whose per-decision context (history, joints) is consistent with the arms' kinematics.
#include <Eigen/Geometry>
#include <memory>
#include <string>

#include "compose/composed_field.hpp"
#include "denoise/field.hpp"
#include "energy/action_codec.hpp"
#include "energy/compositional.hpp"
#include "energy/coordination.hpp"
#include "kinematics/chain.hpp"

namespace ea::energy::testing {

inline std::shared_ptr<const kinematics::Chain> panda(const std::string& arm) {
  return std::make_shared<const kinematics::Chain>(
      kinematics::panda_chain(std::string(EA_SOURCE_DIR) + "/scenes/robots/panda.urdf", arm));
}

/// Exact FM field of N(mean0 + A c, sigma² I) (isotropic Gaussian whose mean is affine in the
/// condition); with the condition dropped, N(mean0, sigma_u² I).
class CondGaussianField : public denoise::Field {
 public:
  CondGaussianField(Eigen::VectorXd mean0, RowMatrixXd A, double sigma, double sigma_uncond)
      : mean0_(std::move(mean0)), A_(std::move(A)), s2_(sigma * sigma), s2u_(sigma_uncond * sigma_uncond) {}
  int dim() const override { return static_cast<int>(mean0_.size()); }
  int cond_dim() const override { return static_cast<int>(A_.cols()); }
  void evaluate(const Eigen::Ref<const RowMatrixXd>& x, double s, const Eigen::Ref<const RowMatrixXd>& cond,
                bool use_condition, denoise::FieldEval& out) const override {
    denoise::check_evaluate_args(*this, x, s, cond, use_condition);
    const double s2 = use_condition ? s2_ : s2u_;
    RowMatrixXd m = mean0_.transpose().replicate(x.rows(), 1);
    if (use_condition && A_.cols() > 0) m += cond * A_.transpose();
    const double denom = s * s * s2 + (1 - s) * (1 - s);
    const RowMatrixXd centred = x - s * m;
    out.x1_hat = m + (s * s2 / denom) * centred;
    out.eps_hat = ((1 - s) / denom) * centred;
    out.v = out.x1_hat - out.eps_hat;
  }

 private:
  Eigen::VectorXd mean0_;
  RowMatrixXd A_;
  double s2_, s2u_;
};

/// Keypose with the TCP pointing down (rotation pi about x) at p, gripper g.
inline Eigen::Matrix<double, 1, 8> down_pose(const Eigen::Vector3d& p, double g = 1.0) {
  Eigen::Matrix<double, 1, 8> a;
  a << p.transpose(), 1.0, 0.0, 0.0, 0.0, g;  // q = (1, 0, 0, 0) xyzw: pi about x
  return a;
}

/// One decision: arm targets (means of the conditional fields), history and current joints.
struct Scene {
  std::shared_ptr<const kinematics::Chain> left = panda("left"), right = panda("right");
  BimanualCodec codec;
  Eigen::Matrix<double, 1, 16> target;   ///< external means of the two arm fields
  Eigen::Matrix<double, 1, 48> history;  ///< [a_{t-3}; a_{t-2}; a_{t-1}]
  Eigen::Matrix<double, 1, 14> joints;   ///< IK of a_{t-1}
  std::shared_ptr<const denoise::Field> field_left, field_right, composed;
  int cond_dim_left = 2, cond_dim_right = 2;
  Eigen::Matrix<double, 1, 4> cond;      ///< composed condition [c_L; c_R] (zeros: field means = target)

  /// Arms' targets tl/tr; history: three keyposes per arm, moving by step_l/step_r each keypose,
  /// ending `last_step` before the targets. sigma: std of the arm fields (internal units).
  Scene(const Eigen::Vector3d& tl, const Eigen::Vector3d& tr, const Eigen::Vector3d& step_l,
        const Eigen::Vector3d& step_r, double sigma = 0.05) {
    target << down_pose(tl), down_pose(tr);
    for (int k = 0; k < 3; ++k) {
      const double back = 3 - k;  // a_{t-3} is three steps back
      history.segment<16>(16 * k) << down_pose(tl - back * step_l), down_pose(tr - back * step_r);
    }
    kinematics::IkOptions opt;
    opt.rest_pose = kinematics::panda_home_q();
    const auto pose = [](const Eigen::Matrix<double, 1, 8>& a) {
      Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
      T.translation() = a.head<3>().transpose();
      T.linear() = Eigen::Quaterniond(a[6], a[3], a[4], a[5]).toRotationMatrix();
      return T;
    };
    joints.head<7>() = left->ik(pose(history.segment<8>(32)), kinematics::panda_home_q(), opt).q.transpose();
    joints.tail<7>() = right->ik(pose(history.segment<8>(40)), kinematics::panda_home_q(), opt).q.transpose();
    const RowMatrixXd x_target = codec.encode(target);
    RowMatrixXd A = RowMatrixXd::Zero(10, 2);
    A(0, 0) = 0.3;
    A(1, 1) = 0.3;
    field_left = std::make_shared<CondGaussianField>(x_target.row(0).head<10>().transpose(), A, sigma, 1.0);
    field_right = std::make_shared<CondGaussianField>(x_target.row(0).tail<10>().transpose(), A, sigma, 1.0);
    composed = std::make_shared<compose::ComposedField>(field_left, field_right);
    cond.setZero();
  }

  /// Guided / energy condition [c_L; c_R; history; joints] repeated over B rows.
  RowMatrixXd context(Eigen::Index B) const {
    Eigen::Matrix<double, 1, 4 + 62> row;
    row << cond, history, joints;
    return row.replicate(B, 1);
  }
  RowMatrixXd composed_cond(Eigen::Index B) const { return cond.replicate(B, 1); }
};

}  // namespace ea::energy::testing
