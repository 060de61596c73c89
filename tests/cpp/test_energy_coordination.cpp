// CoordinationEnergy: gradients (including through IK and the link-distance mode) vs central
// differences, adaptive weights, finiteness on adversarial inputs, argument errors.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

#include "energy/coordination.hpp"
#include "kinematics/chain.hpp"
#include "nn/network.hpp"

using ea::RowMatrixXd;
using ea::energy::CoordinationEnergy;
using ea::energy::CoordinationEval;
using ea::energy::CoordinationParams;
using ea::energy::GradientMode;
using ea::energy::JointTermMode;
namespace kin = ea::kinematics;

namespace {

const std::string kUrdf = std::string(EA_SOURCE_DIR) + "/scenes/robots/panda.urdf";

std::shared_ptr<const kin::Chain> arm(const std::string& name) {
  return std::make_shared<const kin::Chain>(kin::panda_chain(kUrdf, name));
}

/// q clamped to at least `margin` inside the joint limits (the IK derivative has a kink at a limit).
Eigen::VectorXd inside_limits(const kin::Chain& c, const Eigen::VectorXd& q, double margin = 0.05) {
  const Eigen::VectorXd lo = c.lower_limits().array() + margin, hi = c.upper_limits().array() - margin;
  return q.cwiseMax(lo).cwiseMin(hi);
}

/// External 8-vector of a pose with gripper g.
Eigen::Matrix<double, 1, 8> pose_action(const Eigen::Isometry3d& T, double g) {
  Eigen::Matrix<double, 1, 8> a;
  const Eigen::Quaterniond q(T.linear());
  a << T.translation().transpose(), q.x(), q.y(), q.z(), q.w(), g;
  return a;
}

struct Case {
  RowMatrixXd action, history, joints;
};

/// Candidate = FK of joint configurations (so the current joints are the IK solution's branch).
Case case_from_joints(const kin::Chain& left, const kin::Chain& right, const Eigen::VectorXd& jl,
                      const Eigen::VectorXd& jr, std::mt19937_64& rng) {
  std::normal_distribution<double> N(0.0, 0.03);
  Case c;
  c.action.resize(1, 16);
  c.action.row(0).head<8>() = pose_action(left.forward(jl), 0.3);
  c.action.row(0).tail<8>() = pose_action(right.forward(jr), 0.7);
  c.history.resize(1, 48);
  for (int step = 0; step < 3; ++step) {
    c.history.row(0).segment<16>(16 * step) = c.action.row(0);
    for (int arm_i = 0; arm_i < 2; ++arm_i)
      for (int k = 0; k < 3; ++k) c.history(0, 16 * step + 8 * arm_i + k) += N(rng) * (3 - step);
  }
  c.joints.resize(1, 14);
  c.joints.row(0).head<7>() = jl.transpose();
  c.joints.row(0).tail<7>() = jr.transpose();
  return c;
}

/// Downward left hand at (0.5, gap/2, 0.3); right hand rotated by `right_turn` (applied to the left
/// hand's orientation) at (0.53, -gap/2, 0.3 + right_lift); candidate = FK of both IK solutions.
Case facing_hands_case(const kin::Chain& left, const kin::Chain& right, double gap, const Eigen::Matrix3d& right_turn,
                       double right_lift, std::mt19937_64& rng) {
  kin::IkOptions opt;
  opt.rest_pose = kin::panda_home_q();
  opt.position_tolerance = 1e-12;
  opt.orientation_tolerance = 1e-12;
  Eigen::Isometry3d Tl = Eigen::Isometry3d::Identity(), Tr = Eigen::Isometry3d::Identity();
  Tl.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()).toRotationMatrix();
  Tr.linear() = right_turn * Tl.linear();
  Tl.translation() << 0.5, gap / 2, 0.3;
  Tr.translation() << 0.53, -gap / 2, 0.3 + right_lift;
  const kin::IkResult rl = left.ik(Tl, kin::panda_home_q(), opt), rr = right.ik(Tr, kin::panda_home_q(), opt);
  EXPECT_TRUE(rl.converged && rr.converged) << "gap " << gap;
  return case_from_joints(left, right, rl.q, rr.q, rng);
}

/// Central differences of all six terms and E_coord w.r.t. the 16 action entries.
void check_gradients(const CoordinationEnergy& E, const Case& c, double step, double tol, bool expect_joint_active) {
  CoordinationEval ev;
  E.evaluate(c.action, c.history, c.joints, GradientMode::per_term, ev);
  ASSERT_TRUE(ev.ik_converged.all());
  if (expect_joint_active) ASSERT_GT(ev.terms(0, 5), 0.0);
  for (int j = 0; j < 16; ++j) {
    if (j == 7 || j == 15) continue;  // gripper: no term depends on it (checked below)
    RowMatrixXd ap = c.action, am = c.action;
    ap(0, j) += step;
    am(0, j) -= step;
    CoordinationEval ep, em;
    E.evaluate(ap, c.history, c.joints, GradientMode::none, ep);
    E.evaluate(am, c.history, c.joints, GradientMode::none, em);
    for (int k = 0; k < 6; ++k) {
      const double fd = (ep.terms(0, k) - em.terms(0, k)) / (2 * step);
      const double an = ev.term_grads(0, 16 * k + j);
      EXPECT_NEAR(an, fd, tol * (1.0 + std::abs(fd))) << "term " << k << " coordinate " << j;
    }
    const double fd = (ep.energy[0] - em.energy[0]) / (2 * step);
    EXPECT_NEAR(ev.grad(0, j), fd, tol * (1.0 + std::abs(fd))) << "E_coord coordinate " << j;
  }
  EXPECT_EQ(ev.grad(0, 7), 0.0);
  EXPECT_EQ(ev.grad(0, 15), 0.0);
}

}  // namespace

TEST(EnergyCoordination, JointSpaceGradientThroughIkMatchesCentralDifferences) {
  const auto L = arm("left"), R = arm("right");
  CoordinationParams prm;
  prm.d_joint = 0.3;
  const CoordinationEnergy E(prm, L, R);
  std::mt19937_64 rng(4);
  std::normal_distribution<double> N(0.0, 1.0);
  int active = 0;
  for (int trial = 0; trial < 12; ++trial) {
    Eigen::VectorXd jl = kin::panda_home_q();
    for (int k = 0; k < 7; ++k) jl[k] += 0.3 * N(rng);
    jl = inside_limits(*L, jl);
    Eigen::VectorXd jr = jl;
    for (int k = 0; k < 7; ++k) jr[k] += 0.06 * N(rng);  // |j_L - j_R| ~ 0.16 < d_joint
    jr = inside_limits(*R, jr);
    const Case c = case_from_joints(*L, *R, jl, jr, rng);
    SCOPED_TRACE("trial " + std::to_string(trial));
    check_gradients(E, c, 1e-5, 2e-5, true);
    ++active;
  }
  EXPECT_EQ(active, 12);
}

TEST(EnergyCoordination, LinkDistanceGradientThroughIkMatchesCentralDifferences) {
  const auto L = arm("left"), R = arm("right");
  CoordinationParams prm;
  prm.joint_mode = JointTermMode::link_distance;
  prm.d_link = 0.25;
  const CoordinationEnergy E(prm, L, R);
  std::mt19937_64 rng(8);
  // Hands reaching toward each other near the middle of the table. Asymmetric poses: where two
  // capsule segments intersect exactly the distance has a kink (|.|) and no derivative.
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double gaps[] = {0.12, 0.2, 0.3};
  for (double gap : gaps) {
    const Case c = facing_hands_case(*L, *R, gap, turn, 0.04, rng);
    CoordinationEval ev;
    E.evaluate(c.action, c.history, c.joints, GradientMode::none, ev);
    ASSERT_EQ(ev.link_distance.size(), 1);
    SCOPED_TRACE("gap " + std::to_string(gap) + " link distance " + std::to_string(ev.link_distance[0]));
    check_gradients(E, c, 1e-5, 2e-5, true);
  }
}

TEST(EnergyCoordination, UniformWeightsWithoutNetwork) {
  const auto L = arm("left"), R = arm("right");
  CoordinationParams prm;
  prm.lam = 2.5;
  const CoordinationEnergy E(prm, L, R);
  std::mt19937_64 rng(1);
  const Case c = case_from_joints(*L, *R, kin::panda_home_q(), kin::panda_home_q(), rng);
  CoordinationEval ev;
  E.evaluate(c.action, c.history, c.joints, GradientMode::per_term, ev);
  EXPECT_TRUE(ev.weights.isApprox(RowMatrixXd::Constant(1, 6, 1.0 / 6)));
  EXPECT_NEAR(ev.energy[0], 2.5 / 6 * ev.terms.row(0).sum(), 1e-12);
  // Same joints for both arms: |j_L - j_R| = 0 -> joint term at its maximum d_joint².
  EXPECT_NEAR(ev.terms(0, 5), prm.d_joint * prm.d_joint, 1e-8);
  EXPECT_TRUE(ev.grad.allFinite());
  for (int j = 0; j < 16; ++j) {
    double sum = 0;
    for (int k = 0; k < 6; ++k) sum += ev.term_grads(0, 16 * k + j) / 6;
    EXPECT_NEAR(ev.grad(0, j), 2.5 * sum, 1e-12);
  }
}

TEST(EnergyCoordination, AdaptiveWeightsFromNetwork) {
  const auto L = arm("left"), R = arm("right");
  ea::nn::DenoiserOptions o;
  o.input_dim = 22;
  o.output_dim = 6;
  o.hidden = 32;
  o.depth = 3;
  o.time_embed_dim = 0;
  o.activation = "relu";
  const auto spec = ea::nn::denoiser_spec(o);
  auto net = std::make_shared<const ea::nn::Network>(spec, ea::nn::init_weights(spec, 3));
  CoordinationParams prm;
  prm.temperature = 0.5;
  const CoordinationEnergy E(prm, L, R, net);
  std::mt19937_64 rng(2);
  const Case c = case_from_joints(*L, *R, kin::panda_home_q(), kin::panda_home_q(), rng);
  CoordinationEval ev;
  E.evaluate(c.action, c.history, c.joints, GradientMode::per_term, ev);
  // Reference: softmax(MLP(features) / T) with the features built here.
  ea::RowMatrixXf f(1, 22);
  for (int k = 0; k < 16; ++k) f(0, k) = static_cast<float>(c.action(0, k));
  for (int a = 0; a < 2; ++a)
    for (int k = 0; k < 3; ++k) f(0, 16 + 3 * a + k) = static_cast<float>(c.action(0, 8 * a + k) - c.history(0, 32 + 8 * a + k));
  ea::RowMatrixXf logits;
  net->forward(f, Eigen::VectorXf::Zero(1), ea::RowMatrixXf(1, 0), logits);
  Eigen::VectorXd z = logits.row(0).cast<double>().transpose() / 0.5;
  z = (z.array() - z.maxCoeff()).exp().matrix();
  z /= z.sum();
  EXPECT_LT((ev.weights.row(0).transpose() - z).norm(), 1e-6);
  EXPECT_NEAR(ev.weights.row(0).sum(), 1.0, 1e-12);
  EXPECT_GT(ev.weights.row(0).maxCoeff() - ev.weights.row(0).minCoeff(), 1e-4);  // not uniform
  // Stop-gradient: grad = lam Σ w_k ∇E_k.
  for (int j = 0; j < 16; ++j) {
    double sum = 0;
    for (int k = 0; k < 6; ++k) sum += ev.weights(0, k) * ev.term_grads(0, 16 * k + j);
    EXPECT_NEAR(ev.grad(0, j), sum, 1e-12);
  }
  // Wrong network sizes are rejected, naming the argument.
  ea::nn::DenoiserOptions bad = o;
  bad.output_dim = 5;
  const auto spec_bad = ea::nn::denoiser_spec(bad);
  auto net_bad = std::make_shared<const ea::nn::Network>(spec_bad, ea::nn::init_weights(spec_bad, 3));
  try {
    CoordinationEnergy(prm, L, R, net_bad);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("weight_network:", 0), 0u);
  }
}

TEST(EnergyCoordination, FiniteForAdversarialInputs) {
  const auto L = arm("left"), R = arm("right");
  std::mt19937_64 rng(9);
  std::normal_distribution<double> N(0.0, 1.0);
  for (auto mode : {JointTermMode::joint_space, JointTermMode::link_distance}) {
    CoordinationParams prm;
    prm.joint_mode = mode;
    prm.ik_max_iterations = 50;
    const CoordinationEnergy E(prm, L, R);
    const int B = 40;
    RowMatrixXd a(B, 16), h(B, 48), j(B, 14);
    for (int b = 0; b < B; ++b) {
      for (int k = 0; k < 16; ++k) a(b, k) = N(rng) * (b % 4 == 3 ? 5.0 : 0.5);  // some unreachable
      for (int k = 0; k < 48; ++k) h(b, k) = N(rng) * 0.5;
      for (int k = 0; k < 14; ++k) j(b, k) = N(rng);
      if (b % 5 == 0) a.row(b).segment<3>(8) = a.row(b).segment<3>(0);            // coincident arms
      if (b % 3 == 0) h.row(b).segment<16>(32) = a.row(b);                        // zero velocity
      if (b % 7 == 0) h.row(b) << a.row(b), a.row(b), a.row(b);                   // identical history
      if (b % 6 == 0) j.row(b).tail<7>() = j.row(b).head<7>();                    // identical joints
    }
    CoordinationEval ev;
    E.evaluate(a, h, j, GradientMode::per_term, ev);
    EXPECT_TRUE(ev.energy.allFinite());
    EXPECT_TRUE(ev.terms.allFinite());
    EXPECT_TRUE(ev.grad.allFinite());
    EXPECT_TRUE(ev.term_grads.allFinite());
    EXPECT_TRUE(ev.joints.allFinite());
    EXPECT_TRUE(ev.ik_error.allFinite());
    EXPECT_LT(ev.ik_converged.sum(), 2 * B);  // the far targets do not converge, and are reported
  }
}

TEST(EnergyCoordination, BroadcastHistoryAndJoints) {
  const auto L = arm("left"), R = arm("right");
  const CoordinationEnergy E(CoordinationParams(), L, R);
  std::mt19937_64 rng(5);
  const Case c = case_from_joints(*L, *R, kin::panda_home_q(), kin::panda_home_q(), rng);
  RowMatrixXd a(3, 16);
  a << c.action, c.action, c.action;
  a(1, 0) += 0.05;
  a(2, 9) -= 0.05;
  CoordinationEval batched, single;
  E.evaluate(a, c.history, c.joints, GradientMode::total, batched);
  for (int b = 0; b < 3; ++b) {
    E.evaluate(a.row(b), c.history, c.joints, GradientMode::total, single);
    EXPECT_EQ(batched.energy[b], single.energy[0]);
    EXPECT_EQ((batched.grad.row(b) - single.grad.row(0)).norm(), 0.0);
  }
}

TEST(EnergyCoordination, BadInputNamesArgument) {
  const auto L = arm("left"), R = arm("right");
  const CoordinationEnergy E(CoordinationParams(), L, R);
  CoordinationEval ev;
  auto expect_arg = [&](const RowMatrixXd& a, const RowMatrixXd& h, const RowMatrixXd& j, const std::string& name) {
    try {
      E.evaluate(a, h, j, GradientMode::none, ev);
      ADD_FAILURE() << "no throw for " << name;
    } catch (const std::invalid_argument& e) {
      EXPECT_EQ(std::string(e.what()).rfind(name + ":", 0), 0u) << e.what();
    }
  };
  RowMatrixXd a = RowMatrixXd::Zero(2, 16);
  a(0, 6) = a(0, 14) = a(1, 6) = a(1, 14) = 1.0;
  const RowMatrixXd h = RowMatrixXd::Zero(2, 48), j = RowMatrixXd::Zero(2, 14);
  expect_arg(RowMatrixXd::Zero(2, 15), h, j, "action");
  expect_arg(a, RowMatrixXd::Zero(3, 48), j, "history");
  expect_arg(a, h, RowMatrixXd::Zero(2, 13), "joints");
  RowMatrixXd an = a;
  an(1, 2) = std::nan("");
  expect_arg(an, h, j, "action");
  RowMatrixXd aq = a;
  aq(1, 14) = 0.0;
  expect_arg(aq, h, j, "action");
  EXPECT_THROW(CoordinationEnergy(CoordinationParams(), nullptr, R), std::invalid_argument);
  CoordinationParams bad;
  bad.d_ee = -1;
  EXPECT_THROW(CoordinationEnergy(bad, L, R), std::invalid_argument);
}

TEST(EnergyCoordination, HandCapsuleClearanceOfParallelAndFacingHands) {
  CoordinationParams prm;
  prm.ee_mode = ea::energy::EndEffectorTermMode::hand_capsules;
  // Hands pointing down (180° about x): hand y along world -y, the hands side by side along y
  // share one line, so the clearance is the TCP distance minus 2 × (half-width + radius) = D - 0.2.
  for (double D : {0.15, 0.2, 0.24, 0.3}) {
    const double a[16] = {0.5, D / 2, 0.2, 1, 0, 0, 0, 1, 0.5, -D / 2, 0.2, 1, 0, 0, 0, 1};
    EXPECT_NEAR(ea::energy::hand_clearance(a, a + 8, prm, nullptr), D - 0.2, 1e-12) << D;
  }
  // Facing each other (left hand's z along -y, right's along +y) 0.167 m apart, as lift_ball's expert
  // holds them: the capsules sit behind the TCPs, clearance 0.167 + 2 × 0.076 - 2 × 0.03.
  const Eigen::Quaterniond qL(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()));   // z → -y
  const Eigen::Quaterniond qR(Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()));  // z → +y
  const double f[16] = {0.5, 0.0835, 0.2, qL.x(), qL.y(), qL.z(), qL.w(), 0,
                        0.5, -0.0835, 0.2, qR.x(), qR.y(), qR.z(), qR.w(), 0};
  EXPECT_NEAR(ea::energy::hand_clearance(f, f + 8, prm, nullptr), 0.167 + 2 * 0.076 - 0.06, 1e-9);
  // Quaternion norm does not matter.
  double g[16];
  std::copy(f, f + 16, g);
  for (int k = 3; k < 7; ++k) g[k] *= 3.0;
  EXPECT_NEAR(ea::energy::hand_clearance(g, g + 8, prm, nullptr), ea::energy::hand_clearance(f, f + 8, prm, nullptr),
              1e-12);
}

TEST(EnergyCoordination, HandCapsuleGradientMatchesCentralDifferences) {
  const auto L = arm("left"), R = arm("right");
  CoordinationParams prm;
  prm.ee_mode = ea::energy::EndEffectorTermMode::hand_capsules;
  prm.d_hand = 0.15;  // active at every gap below
  const CoordinationEnergy E(prm, L, R);
  std::mt19937_64 rng(5);
  // Skewed hands (unique closest points, interior or at one segment's end).
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) *
                                Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY())).toRotationMatrix();
  for (double gap : {0.18, 0.24, 0.3}) {
    const Case c = facing_hands_case(*L, *R, gap, turn, 0.03, rng);
    CoordinationEval ev;
    E.evaluate(c.action, c.history, c.joints, GradientMode::none, ev);
    ASSERT_EQ(ev.hand_clearance.size(), 1);
    ASSERT_GT(ev.terms(0, 4), 0.0);
    SCOPED_TRACE("gap " + std::to_string(gap) + " hand clearance " + std::to_string(ev.hand_clearance[0]));
    check_gradients(E, c, 1e-6, 2e-5, false);
  }
}
