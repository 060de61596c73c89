#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "energy/action_codec.hpp"

using ea::RowMatrixXd;
using ea::energy::ArmCodec;
using ea::energy::BimanualCodec;

namespace {

RowMatrixXd random_actions(int n, std::mt19937_64& rng, int arms = 1) {
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  RowMatrixXd a(n, 8 * arms);
  for (int b = 0; b < n; ++b)
    for (int arm = 0; arm < arms; ++arm) {
      const int o = 8 * arm;
      a(b, o + 0) = 0.25 + 0.5 * U(rng);
      a(b, o + 1) = -0.6 + 1.2 * U(rng);
      a(b, o + 2) = 0.6 * U(rng);
      Eigen::Vector4d q(N(rng), N(rng), N(rng), N(rng));
      q.normalize();
      a.row(b).segment<4>(o + 3) = q.transpose();
      a(b, o + 7) = U(rng);
    }
  return a;
}

Eigen::Matrix3d rot(const Eigen::Vector4d& xyzw) {
  return Eigen::Quaterniond(xyzw[3], xyzw[0], xyzw[1], xyzw[2]).normalized().toRotationMatrix();
}

}  // namespace

TEST(EnergyCodec, DefaultBoxIsBaseRelative) {
  const ArmCodec c = ArmCodec::for_base({0.0, 0.37, 0.0});
  EXPECT_TRUE(c.lower().isApprox(Eigen::Vector3d(-0.1, -0.63, -0.1)));
  EXPECT_TRUE(c.upper().isApprox(Eigen::Vector3d(0.9, 1.37, 0.9)));
  const BimanualCodec bc;
  EXPECT_TRUE(bc.right().lower().isApprox(Eigen::Vector3d(-0.1, -1.37, -0.1)));
  // The same base-relative point maps to the same internal position for either arm.
  RowMatrixXd a = RowMatrixXd::Zero(1, 16);
  a.row(0).segment<3>(0) << 0.5, 0.37 + 0.2, 0.3;
  a.row(0).segment<3>(8) << 0.5, -0.37 + 0.2, 0.3;
  a(0, 6) = a(0, 14) = 1.0;
  const RowMatrixXd x = bc.encode(a);
  EXPECT_NEAR((x.row(0).head<3>() - x.row(0).segment<3>(10)).norm(), 0.0, 1e-15);
  EXPECT_NEAR(x(0, 0), 0.2, 1e-12);  // (0.5 - 0.4) / 0.5
  EXPECT_NEAR(x(0, 1), 0.2, 1e-12);
  EXPECT_NEAR(x(0, 2), -0.2, 1e-12);
}

TEST(EnergyCodec, RoundTripActionInternalAction) {
  std::mt19937_64 rng(7);
  const ArmCodec c = ArmCodec::for_base({0.0, -0.37, 0.0});
  const RowMatrixXd a = random_actions(500, rng);
  const RowMatrixXd x = c.encode(a);
  ASSERT_EQ(x.cols(), 10);
  const RowMatrixXd a2 = c.decode(x);
  for (int b = 0; b < a.rows(); ++b) {
    EXPECT_NEAR((a.row(b).head<3>() - a2.row(b).head<3>()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(a(b, 7), a2(b, 7), 1e-14);
    EXPECT_NEAR(a2.row(b).segment<4>(3).norm(), 1.0, 1e-12);
    EXPECT_GE(a2(b, 6), 0.0);
    // Same rotation (q and -q).
    EXPECT_NEAR(std::abs(a.row(b).segment<4>(3).dot(a2.row(b).segment<4>(3))), 1.0, 1e-12);
  }
  // r6 holds the first two columns of R.
  const Eigen::Matrix3d R = rot(a.row(0).segment<4>(3).transpose());
  EXPECT_NEAR((x.row(0).segment<3>(3).transpose() - R.col(0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR((x.row(0).segment<3>(6).transpose() - R.col(1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(x(0, 9), 2 * a(0, 7) - 1, 1e-14);
}

TEST(EnergyCodec, DecodeProjectsArbitraryR6) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> N(0.0, 1.0);
  const ArmCodec c;
  RowMatrixXd x(200, 10);
  for (int b = 0; b < 200; ++b)
    for (int k = 0; k < 10; ++k) x(b, k) = 2 * N(rng);
  const RowMatrixXd a = c.decode(x);
  const RowMatrixXd x2 = c.encode(a);
  for (int b = 0; b < 200; ++b) {
    // Gram–Schmidt: first column is the normalised first r6 column, second lies in their span.
    const Eigen::Vector3d a1 = x.row(b).segment<3>(3).transpose();
    EXPECT_NEAR((x2.row(b).segment<3>(3).transpose() - a1.normalized()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(x2.row(b).segment<3>(6).dot(a1), 0.0, 1e-12);
    EXPECT_GT(x2.row(b).segment<3>(6).dot(x.row(b).segment<3>(6)), 0.0);
  }
  // Idempotent on decoded actions.
  const RowMatrixXd a3 = c.decode(x2);
  EXPECT_LT((a3 - a).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(EnergyCodec, DecodeJacobianMatchesCentralDifferences) {
  std::mt19937_64 rng(11);
  std::normal_distribution<double> N(0.0, 1.0);
  const ArmCodec c = ArmCodec::for_base({0.0, 0.37, 0.0});
  const double h = 1e-6;
  for (int trial = 0; trial < 100; ++trial) {
    Eigen::VectorXd x(10);
    for (int k = 0; k < 10; ++k) x[k] = N(rng);
    const Eigen::Matrix<double, 8, 10> J = c.decode_jacobian_one(x);
    // Keep the quaternion sign branch fixed: skip points with w ≈ 0.
    RowMatrixXd a0 = c.decode(x.transpose());
    if (a0(0, 6) < 1e-3) continue;
    for (int k = 0; k < 10; ++k) {
      RowMatrixXd xp = x.transpose(), xm = x.transpose();
      xp(0, k) += h;
      xm(0, k) -= h;
      const Eigen::VectorXd fd = (c.decode(xp) - c.decode(xm)).row(0).transpose() / (2 * h);
      EXPECT_LT((fd - J.col(k)).norm(), 1e-7 * (1.0 + fd.norm())) << "trial " << trial << " coord " << k;
    }
  }
}

TEST(EnergyCodec, VjpEqualsJacobianTranspose) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> N(0.0, 1.0);
  const BimanualCodec c;
  RowMatrixXd x(20, 20), g(20, 16);
  for (int b = 0; b < 20; ++b) {
    for (int k = 0; k < 20; ++k) x(b, k) = N(rng);
    for (int k = 0; k < 16; ++k) g(b, k) = N(rng);
  }
  const RowMatrixXd vjp = c.decode_vjp(x, g);
  const RowMatrixXd J = c.decode_jacobian(x);
  ASSERT_EQ(J.cols(), 320);
  for (int b = 0; b < 20; ++b) {
    const Eigen::Map<const Eigen::Matrix<double, 16, 20, Eigen::RowMajor>> Jb(J.row(b).data());
    EXPECT_LT((Jb.transpose() * g.row(b).transpose() - vjp.row(b).transpose()).norm(), 1e-12);
    // Block diagonal: the left action does not depend on the right internal vector.
    EXPECT_EQ((Jb.topRightCorner<8, 10>().norm()), 0.0);
    EXPECT_EQ((Jb.bottomLeftCorner<8, 10>().norm()), 0.0);
  }
}

TEST(EnergyCodec, BimanualRoundTrip) {
  std::mt19937_64 rng(2);
  const BimanualCodec c;
  const RowMatrixXd a = random_actions(50, rng, 2);
  const RowMatrixXd a2 = c.decode(c.encode(a));
  for (int b = 0; b < 50; ++b)
    for (int arm = 0; arm < 2; ++arm) {
      const int o = 8 * arm;
      EXPECT_NEAR((a.row(b).segment<3>(o) - a2.row(b).segment<3>(o)).norm(), 0.0, 1e-12);
      EXPECT_NEAR(std::abs(a.row(b).segment<4>(o + 3).dot(a2.row(b).segment<4>(o + 3))), 1.0, 1e-12);
    }
}

TEST(EnergyCodec, DegenerateR6IsFinite) {
  const ArmCodec c;
  RowMatrixXd x = RowMatrixXd::Zero(3, 10);
  x.row(1).segment<3>(3) << 1, 0, 0;
  x.row(1).segment<3>(6) << 2, 0, 0;  // parallel columns
  x.row(2).segment<3>(6) << 0, 1, 0;  // zero first column
  const RowMatrixXd a = c.decode(x);
  EXPECT_TRUE(a.allFinite());
  for (int b = 0; b < 3; ++b) EXPECT_NEAR(a.row(b).segment<4>(3).norm(), 1.0, 1e-12);
  EXPECT_TRUE(c.decode_jacobian(x).allFinite());
}

TEST(EnergyCodec, BadInputNamesArgument) {
  const ArmCodec c;
  try {
    c.encode(RowMatrixXd::Zero(2, 7));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("action: expected shape (B, 8), got (2, 7)", 0), 0u);
  }
  RowMatrixXd a = RowMatrixXd::Zero(1, 8);  // zero quaternion
  EXPECT_THROW(c.encode(a), std::invalid_argument);
  try {
    ArmCodec(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1, 0, 1));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("upper:", 0), 0u);
  }
  RowMatrixXd x = RowMatrixXd::Zero(1, 10);
  x(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_THROW(c.decode(x), std::invalid_argument);
}
