// DualPandaScene: Panda model, agreement with the kinematics module, control, physical grasps,
// keypose executor reports, arm-arm contacts, determinism of whole episodes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include "kinematics/chain.hpp"
#include "sim/dual_panda.hpp"

using namespace ea::sim;
using Keypose = Eigen::Matrix<double, 8, 1>;

namespace {

// TCP pointing down (hand z = -world z), fingers closing along world y.
Keypose down(double x, double y, double z, double g) {
  Keypose k;
  k << x, y, z, 1, 0, 0, 0, g;
  return k;
}

ea::RowMatrixXd rows(const std::vector<std::pair<Keypose, Keypose>>& seq) {
  ea::RowMatrixXd k(seq.size(), 16);
  for (size_t i = 0; i < seq.size(); ++i) {
    k.row(i).head<8>() = seq[i].first.transpose();
    k.row(i).tail<8>() = seq[i].second.transpose();
  }
  return k;
}

bool bit_equal(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

struct GraspResult {
  bool executed = false;
  int held = -1;
  double lift = 0, slip = 0;
};

// Pick a 5 cm cube with `arm` (the other arm holds still), lift it 20 cm, hold 2 s.
GraspResult pick_and_hold(DualPandaScene& d, const std::string& arm_name, double x, double y) {
  Scene& s = d.scene();
  const int cube = s.add_box(Eigen::Vector3d(0.05, 0.05, 0.05), Eigen::Vector3d(x, y, 0.025));
  d.step(24);
  Arm& arm = d.arm(arm_name);
  const bool left = arm_name == "left";
  const Keypose other = (left ? d.right() : d.left()).keypose();
  auto pair = [&](const Keypose& k) { return left ? std::make_pair(k, other) : std::make_pair(other, k); };
  const ExecutionReport rep = d.execute_keyposes(rows({pair(down(x, y, 0.15, 1)), pair(down(x, y, 0.025, 1)),
                                                       pair(down(x, y, 0.025, 0)), pair(down(x, y, 0.225, 0))}));
  GraspResult g;
  g.executed = rep.success();
  g.held = arm.held_object();
  g.lift = s.base_pose(cube).translation().z() - 0.025;
  const Eigen::Vector3d rel0 = arm.tcp_pose().inverse() * s.base_pose(cube).translation();
  d.step(480);
  const Eigen::Vector3d rel1 = arm.tcp_pose().inverse() * s.base_pose(cube).translation();
  g.slip = (rel1 - rel0).norm();
  EXPECT_EQ(g.held, cube);
  EXPECT_EQ(arm.held_object(), cube);
  return g;
}

}  // namespace

TEST(SimDualPanda, PandaModelHasExpectedJointsLimitsAndLinks) {
  DualPandaScene d;
  const Scene& s = d.scene();
  const int b = d.left().body_id();
  ASSERT_EQ(s.num_joints(b), 9);
  const double lo[7] = {-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973};
  const double hi[7] = {2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973};
  const double vel[7] = {2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61};
  const double eff[7] = {87, 87, 87, 87, 12, 12, 12};
  for (int j = 0; j < 7; ++j) {
    const JointInfo& ji = s.joint_info(b, d.left().arm_joints()[j]);
    EXPECT_EQ(ji.name, "panda_joint" + std::to_string(j + 1));
    EXPECT_EQ(ji.type, JointType::Revolute);
    EXPECT_NEAR(ji.lower_limit, lo[j], 1e-9);
    EXPECT_NEAR(ji.upper_limit, hi[j], 1e-9);
    EXPECT_NEAR(ji.max_velocity, vel[j], 1e-9);
    EXPECT_NEAR(ji.max_force, eff[j], 1e-9);
  }
  for (int f : d.left().finger_joints()) {
    EXPECT_EQ(s.joint_info(b, f).type, JointType::Prismatic);
    EXPECT_NEAR(s.joint_info(b, f).lower_limit, 0.0, 1e-12);
    EXPECT_NEAR(s.joint_info(b, f).upper_limit, 0.04, 1e-12);
  }
  for (const char* name : {"panda_link0", "panda_link1", "panda_link2", "panda_link3", "panda_link4", "panda_link5",
                           "panda_link6", "panda_link7", "panda_link8", "panda_hand", "panda_leftfinger",
                           "panda_rightfinger", "panda_grasptarget"})
    EXPECT_NO_THROW(s.link_index(b, name)) << name;
  EXPECT_EQ(s.link_name(b, -1), "panda_link0");
  // Layout: bases at y = +-0.37 facing +x, table top at z = 0.
  EXPECT_NEAR((s.base_pose(d.left().body_id()).translation() - Eigen::Vector3d(0, 0.37, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((s.base_pose(d.right().body_id()).translation() - Eigen::Vector3d(0, -0.37, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((s.base_pose(d.right().body_id()).linear() - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  EXPECT_GE(d.table_id(), 0);
  EXPECT_NEAR(s.base_pose(d.table_id()).translation().z() + 0.5 * d.options().table_size.z(), 0.0, 1e-12);
  EXPECT_NEAR((d.left().joint_positions() - ea::kinematics::panda_home_q()).norm(), 0, 1e-12);
  EXPECT_NEAR(d.left().gripper_opening(), 0.0798, 1e-12);
  EXPECT_DOUBLE_EQ(d.left().keypose()[7], 1.0);
}

TEST(SimDualPanda, LinkPosesEqualKinematicsFkForRandomConfigurations) {
  DualPandaScene d;
  std::mt19937_64 rng(42);
  for (Arm* arm : {&d.left(), &d.right()}) {
    const ea::kinematics::Chain& chain = arm->chain();
    for (int trial = 0; trial < 25; ++trial) {
      const Eigen::VectorXd q = chain.random_configuration(rng);
      arm->set_joint_positions(q);
      const auto fk = chain.link_poses(q);
      for (size_t l = 0; l < chain.link_names().size(); ++l) {
        const Eigen::Isometry3d sim = d.scene().link_pose(arm->body_id(), d.scene().link_index(arm->body_id(), chain.link_names()[l]));
        EXPECT_LT((sim.translation() - fk[l].translation()).norm(), 1e-6) << chain.link_names()[l];
        EXPECT_LT((sim.linear() - fk[l].linear()).cwiseAbs().maxCoeff(), 1e-6) << chain.link_names()[l];
      }
      EXPECT_LT((arm->tcp_pose().translation() - chain.forward(q).translation()).norm(), 1e-6);
    }
  }
}

// Issue 13: the arms' IK chains come from the scene's parsed model; they equal chains parsed anew.
TEST(SimDualPanda, ArmChainsFromTheSceneModelEqualPandaChains) {
  DualPandaScene d;
  std::mt19937_64 rng(7);
  for (Arm* arm : {&d.left(), &d.right()}) {
    const ea::kinematics::Chain fresh = ea::kinematics::panda_chain(d.options().urdf_path, arm->name());
    const ea::kinematics::Chain& chain = arm->chain();
    EXPECT_EQ(chain.link_names(), fresh.link_names());
    EXPECT_EQ(chain.base_pose().matrix(), fresh.base_pose().matrix());
    for (int trial = 0; trial < 10; ++trial) {
      const Eigen::VectorXd q = chain.random_configuration(rng);
      EXPECT_EQ(chain.forward(q).matrix(), fresh.forward(q).matrix());
      EXPECT_EQ(chain.jacobian(q), fresh.jacobian(q));
    }
  }
}

TEST(SimDualPanda, JointControlReachesTargets) {
  DualPandaScene d;
  Eigen::Matrix<double, 7, 1> q_left, q_right;
  q_left << 0.3, -0.4, 0.2, -2.0, 0.1, 1.8, 0.5;
  q_right << -0.3, -0.2, -0.2, -2.3, -0.1, 2.0, 1.0;
  d.left().set_joint_targets(q_left);
  d.right().set_joint_targets(q_right);
  d.step(720);
  EXPECT_LT((d.left().joint_positions() - q_left).cwiseAbs().maxCoeff(), 2e-3);
  EXPECT_LT((d.right().joint_positions() - q_right).cwiseAbs().maxCoeff(), 2e-3);
  EXPECT_LT(d.left().joint_velocities().cwiseAbs().maxCoeff(), 1e-2);
  // Gripper opening follows the command with symmetric fingers.
  d.left().set_gripper(0.5);
  d.step(240);
  EXPECT_NEAR(d.left().gripper_opening(), 0.0399, 1e-3);
  const Eigen::VectorXd q = d.scene().joint_positions(d.left().body_id());
  EXPECT_NEAR(q[d.left().finger_joints()[0]], q[d.left().finger_joints()[1]], 1e-4);
}

TEST(SimDualPanda, LeftArmGraspsLiftsAndHoldsCube) {
  DualPandaScene d;
  const GraspResult g = pick_and_hold(d, "left", 0.5, 0.3);
  EXPECT_TRUE(g.executed);
  EXPECT_GT(g.lift, 0.19);
  EXPECT_LT(g.slip, 5e-3);
  EXPECT_FALSE(d.left().grasp_assist_active());
  EXPECT_TRUE(d.scene().constraint_ids().empty());  // purely frictional grasp
}

TEST(SimDualPanda, RightArmGraspsLiftsAndHoldsCube) {
  DualPandaScene d;
  const GraspResult g = pick_and_hold(d, "right", 0.45, -0.25);
  EXPECT_TRUE(g.executed);
  EXPECT_GT(g.lift, 0.19);
  EXPECT_LT(g.slip, 5e-3);
  EXPECT_TRUE(d.scene().constraint_ids().empty());
}

TEST(SimDualPanda, GraspAssistIsExplicitAndReleasesOnOpen) {
  DualPandaOptions o;
  EXPECT_FALSE(o.grasp_assist);
  DualPandaScene d(o);
  d.left().set_grasp_assist(true);
  pick_and_hold(d, "left", 0.5, 0.3);
  EXPECT_TRUE(d.left().grasp_assist_active());
  EXPECT_EQ(d.scene().constraint_ids().size(), 1u);
  d.left().open_gripper();
  EXPECT_FALSE(d.left().grasp_assist_active());
  EXPECT_TRUE(d.scene().constraint_ids().empty());
}

TEST(SimDualPanda, ExecutorReportsUnreachableKeyposes) {
  DualPandaScene d;
  const Keypose right = d.right().keypose();
  const ExecutionReport rep = d.execute_keyposes(rows({{down(2.0, 0.37, 0.3, 1), right}, {down(0.5, 0.3, 0.2, 1), right}}));
  EXPECT_FALSE(rep.success());
  EXPECT_FALSE(rep.reached[0]);
  EXPECT_FALSE(rep.reached[1]);  // stopped before the second keypose
  EXPECT_EQ(rep.status[1], "not_run");
  EXPECT_EQ(rep.status[0], "ik_failed");
  ASSERT_EQ(rep.segments.size(), 1u);
  EXPECT_EQ(rep.segments[0].arms[0].status, "ik_failed");
  EXPECT_EQ(rep.segments[0].arms[1].status, "reached");
  EXPECT_GT(rep.segments[0].arms[0].position_error, 1.0);
  // The unreachable arm held its pose.
  EXPECT_LT((d.left().joint_positions() - ea::kinematics::panda_home_q()).cwiseAbs().maxCoeff(), 5e-3);
  // Without stop_on_failure the second keypose still runs.
  ExecutorOptions opt;
  opt.stop_on_failure = false;
  const ExecutionReport rep2 = d.execute_keyposes(rows({{down(2.0, 0.37, 0.3, 1), right}, {down(0.5, 0.3, 0.2, 1), right}}), opt);
  ASSERT_EQ(rep2.segments.size(), 2u);
  EXPECT_EQ(rep2.segments[1].arms[0].status, "reached");
  EXPECT_EQ(rep2.keyposes_completed, 1);
  EXPECT_THROW(d.execute_keyposes(ea::RowMatrixXd::Zero(1, 8)), std::invalid_argument);
}

TEST(SimDualPanda, SynchronisedArrivalAndCartesianMode) {
  DualPandaScene d;
  ExecutorOptions opt;
  opt.record_every = 1;
  // Left moves far, right a little: the slower (left) arm sets the duration, both arrive together.
  const Eigen::Vector3d goal_l(0.6, 0.1, 0.15), goal_r(0.35, -0.37, 0.42);
  const Eigen::Vector3d start_l = d.left().tcp_pose().translation(), start_r = d.right().tcp_pose().translation();
  const ExecutionReport rep = d.execute_keyposes(
      rows({{down(goal_l.x(), goal_l.y(), goal_l.z(), 1), down(goal_r.x(), goal_r.y(), goal_r.z(), 1)}}), opt);
  ASSERT_TRUE(rep.success()) << rep.status[0] << " " << rep.status[1];
  ASSERT_GT(rep.trajectory.rows(), 10);
  auto arrival = [&](int col, const Eigen::Vector3d& start, const Eigen::Vector3d& goal) {
    for (Eigen::Index k = 0; k < rep.trajectory.rows(); ++k) {
      const Eigen::Vector3d p = rep.trajectory.row(k).segment<3>(col).transpose();
      if ((p - goal).norm() <= 0.1 * (start - goal).norm()) return rep.trajectory(k, 0);
    }
    return -1.0;
  };
  const double t_l = arrival(1, start_l, goal_l), t_r = arrival(9, start_r, goal_r);
  ASSERT_GT(t_l, 0);
  ASSERT_GT(t_r, 0);
  EXPECT_LT(std::abs(t_l - t_r), 0.15 * rep.segments[0].duration) << t_l << " " << t_r;
  // Cartesian mode: the TCP follows the straight segment from start to goal.
  opt.cartesian = true;
  const Eigen::Vector3d a = d.left().tcp_pose().translation(), b(0.45, 0.3, 0.35);
  const ExecutionReport line = d.execute_keyposes(rows({{down(b.x(), b.y(), b.z(), 1), d.right().keypose()}}), opt);
  ASSERT_TRUE(line.success()) << line.status[0];
  double deviation = 0;
  for (Eigen::Index k = 0; k < line.trajectory.rows(); ++k) {
    const Eigen::Vector3d p = line.trajectory.row(k).segment<3>(1).transpose();
    const double s = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    deviation = std::max(deviation, (p - (a + s * (b - a))).norm());
  }
  EXPECT_LT(deviation, 0.01);
}

TEST(SimDualPanda, ArmArmContactIsDetectedWhenArmsCollide) {
  DualPandaScene d;
  // Both TCPs commanded to the same point between the arms.
  const ExecutionReport rep = d.execute_keyposes(rows({{down(0.45, 0.0, 0.3, 1), down(0.45, 0.0, 0.3, 1)}}));
  EXPECT_GT(rep.arm_arm_contact_steps, 0);
  EXPECT_GE(rep.arm_arm_contact_events, 1);
  EXPECT_GT(rep.first_arm_arm_contact_time, 0.0);
  EXPECT_GT(rep.peak_arm_arm_force, 0.0);
  EXPECT_FALSE(d.arm_arm_contacts(0.001).empty());
  EXPECT_FALSE(rep.success());
  EXPECT_EQ(rep.status[0], "blocked");
  // Apart, no contact.
  DualPandaScene e;
  const ExecutionReport ok = e.execute_keyposes(rows({{down(0.45, 0.25, 0.3, 1), down(0.45, -0.25, 0.3, 1)}}));
  EXPECT_TRUE(ok.success());
  EXPECT_EQ(ok.arm_arm_contact_steps, 0);
  EXPECT_LT(ok.first_arm_arm_contact_time, 0.0);
}

TEST(SimDualPanda, EpisodesAreDeterministicAndSnapshotsReproduce) {
  auto episode = [](DualPandaScene& d) {
    d.scene().add_box(Eigen::Vector3d(0.05, 0.05, 0.05), Eigen::Vector3d(0.5, 0.3, 0.025));
    d.scene().add_cylinder(0.03, 0.1, Eigen::Vector3d(0.5, -0.3, 0.05));
    d.step(10);
  };
  const auto seq = rows({{down(0.5, 0.3, 0.1, 1), down(0.5, -0.3, 0.2, 1)},
                         {down(0.5, 0.3, 0.025, 1), down(0.5, -0.3, 0.2, 0)},
                         {down(0.5, 0.3, 0.025, 0), down(0.4, -0.2, 0.3, 0)},
                         {down(0.5, 0.3, 0.2, 0), down(0.4, -0.2, 0.3, 1)}});
  DualPandaScene a, b;
  episode(a);
  episode(b);
  a.execute_keyposes(seq.topRows(2));
  b.execute_keyposes(seq.topRows(2));
  ASSERT_TRUE(bit_equal(a.scene().state_vector(), b.scene().state_vector()));
  // Snapshot mid-episode (grasp about to close), finish, restore, finish again.
  const DualPandaSnapshot snap = a.snapshot();
  const ExecutionReport r1 = a.execute_keyposes(seq.bottomRows(2));
  const Eigen::VectorXd end1 = a.scene().state_vector();
  a.restore(snap);
  const ExecutionReport r2 = a.execute_keyposes(seq.bottomRows(2));
  EXPECT_TRUE(bit_equal(a.scene().state_vector(), end1));
  EXPECT_EQ(r1.steps, r2.steps);
  EXPECT_EQ(r1.peak_contact_force, r2.peak_contact_force);
}

TEST(SimDualPanda, OnRecordCallbackSeesIntermediateStatesAndChangesNothing) {
  const auto seq = rows({{down(0.55, 0.3, 0.2, 1), down(0.5, -0.3, 0.25, 0)}});
  DualPandaScene a, b;
  ExecutorOptions opt;
  opt.record_every = 4;
  std::vector<double> times, xs;
  opt.on_record = [&](double t) {
    times.push_back(t);
    xs.push_back(a.left().tcp_pose().translation().x());
  };
  const ExecutionReport ra = a.execute_keyposes(seq, opt);
  ASSERT_TRUE(ra.success());
  // One call per trajectory sample, at the sample times, with the arm moving in between.
  ASSERT_EQ(static_cast<Eigen::Index>(times.size()), ra.trajectory.rows());
  for (size_t k = 0; k < times.size(); ++k) EXPECT_EQ(times[k], ra.trajectory(static_cast<Eigen::Index>(k), 0));
  EXPECT_GT(xs.back() - xs.front(), 0.05);
  std::vector<double> sorted = xs;
  sorted.erase(std::unique(sorted.begin(), sorted.end()), sorted.end());
  EXPECT_GT(sorted.size(), 10u);
  // Reading the scene in the callback leaves the physics bit-identical to a run without it.
  ExecutorOptions plain;
  plain.record_every = 4;
  b.execute_keyposes(seq, plain);
  EXPECT_TRUE(bit_equal(a.scene().state_vector(), b.scene().state_vector()));
  // An exception from the callback ends the execution.
  opt.on_record = [](double) { throw std::runtime_error("stop"); };
  EXPECT_THROW(a.execute_keyposes(seq, opt), std::runtime_error);
}
