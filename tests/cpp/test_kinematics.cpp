#include <gtest/gtest.h>
#include <urdf_parser/urdf_parser.h>

#include <Eigen/Eigenvalues>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "kinematics/chain.hpp"
#include "urdf/model.hpp"

using ea::kinematics::Chain;
using ea::kinematics::IkOptions;
using ea::kinematics::IkResult;

namespace {

const std::string kPanda = std::string(EA_SOURCE_DIR) + "/scenes/robots/panda.urdf";
constexpr double kPi = 3.14159265358979323846;

Eigen::Isometry3d rot_x(double a) { return Eigen::Isometry3d(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX())); }
Eigen::Isometry3d rot_z(double a) { return Eigen::Isometry3d(Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ())); }
Eigen::Isometry3d trans(double x, double y, double z) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(x, y, z);
  return t;
}

/// Independent Franka modified-DH (Craig) forward kinematics: frames of links 1..7, flange, hand, TCP.
std::vector<Eigen::Isometry3d> mdh_frames(const Eigen::VectorXd& q) {
  const double a[7] = {0, 0, 0, 0.0825, -0.0825, 0, 0.088};
  const double d[7] = {0.333, 0, 0.316, 0, 0.384, 0, 0};
  const double alpha[7] = {0, -kPi / 2, kPi / 2, kPi / 2, -kPi / 2, kPi / 2, kPi / 2};
  std::vector<Eigen::Isometry3d> frames;
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 7; ++i) {
    t = t * rot_x(alpha[i]) * trans(a[i], 0, 0) * rot_z(q[i]) * trans(0, 0, d[i]);
    frames.push_back(t);
  }
  const Eigen::Isometry3d flange = t * trans(0, 0, 0.107);
  const Eigen::Isometry3d hand = flange * rot_z(-kPi / 4);
  frames.push_back(flange);
  frames.push_back(hand);
  frames.push_back(hand * trans(0, 0, 0.105));
  return frames;
}

double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle();
}

Eigen::VectorXd random_q(const Chain& chain, std::mt19937_64& rng) { return chain.random_configuration(rng); }

const char* kTestUrdf = R"(<?xml version="1.0"?>
<robot name="test">
  <link name="base"/>
  <link name="a"><collision><origin xyz="0 0 0.1"/><geometry><cylinder radius="0.05" length="0.2"/></geometry></collision>
                 <collision><origin xyz="0 0 0.2"/><geometry><sphere radius="0.05"/></geometry></collision>
                 <collision><origin xyz="0.3 0 0"/><geometry><sphere radius="0.02"/></geometry></collision></link>
  <link name="b"><collision><origin xyz="0 0 0"/><geometry><box size="0.1 0.4 0.2"/></geometry></collision></link>
  <link name="c"/>
  <link name="d"/>
  <link name="e"/>
  <link name="side"/>
  <joint name="j_rev" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0.1 0.2 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="0 1 1"/><limit lower="-1" upper="1.5" effort="10" velocity="2"/></joint>
  <joint name="j_pri" type="prismatic"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="1 0 0"/><limit lower="-0.2" upper="0.4" effort="50" velocity="0.5"/></joint>
  <joint name="j_fix" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0.2 0 0" rpy="1.5707963267948966 0 0"/></joint>
  <joint name="j_cont" type="continuous"><parent link="c"/><child link="d"/>
    <origin xyz="0 0.1 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/><limit effort="5" velocity="3"/></joint>
  <joint name="j_tip" type="fixed"><parent link="d"/><child link="e"/><origin xyz="0.3 0 0"/></joint>
  <joint name="j_side" type="fixed"><parent link="base"/><child link="side"/><origin xyz="0 1 0"/></joint>
</robot>)";

}  // namespace

// ------------------------------------------------------------------ parsing

TEST(Kinematics, PandaNamesAndLimits) {
  const Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  ASSERT_EQ(c.num_joints(), 7);
  const std::vector<std::string> links = {"panda_link0", "panda_link1", "panda_link2", "panda_link3",
                                          "panda_link4", "panda_link5", "panda_link6", "panda_link7",
                                          "panda_link8", "panda_hand",  "panda_grasptarget"};
  EXPECT_EQ(c.link_names(), links);
  for (int k = 0; k < 7; ++k) EXPECT_EQ(c.joint_names()[k], "panda_joint" + std::to_string(k + 1));
  Eigen::VectorXd lo(7), hi(7), vel(7), eff(7);
  lo << -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973;
  hi << 2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973;
  vel << 2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61;
  eff << 87, 87, 87, 87, 12, 12, 12;
  EXPECT_EQ((c.lower_limits() - lo).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((c.upper_limits() - hi).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((c.velocity_limits() - vel).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((c.effort_limits() - eff).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(c.joint_child_links(), (std::vector<int>{1, 2, 3, 4, 5, 6, 7}));

  const Chain left = Chain::from_urdf(kPanda, "panda_link0", "panda_leftfinger");
  ASSERT_EQ(left.num_joints(), 8);
  EXPECT_EQ(left.joint_names()[7], "panda_finger_joint1");
  EXPECT_EQ(left.joint_types()[7], ea::kinematics::JointType::Prismatic);
  EXPECT_DOUBLE_EQ(left.lower_limits()[7], 0.0);
  EXPECT_DOUBLE_EQ(left.upper_limits()[7], 0.04);
  const Chain right = Chain::from_urdf(kPanda, "panda_hand", "panda_rightfinger");
  ASSERT_EQ(right.num_joints(), 1);
  // Opening 0.03 moves the right finger 0.03 along -y of the hand, 0.0584 above it.
  Eigen::VectorXd qf(1);
  qf << 0.03;
  EXPECT_LT((right.forward(qf).translation() - Eigen::Vector3d(0, -0.03, 0.0584)).norm(), 1e-12);
}

TEST(Kinematics, PandaInertialsPhysical) {
  const auto model = urdf::parseURDFFile(kPanda);
  ASSERT_TRUE(model);
  std::vector<urdf::LinkSharedPtr> links;
  model->getLinks(links);
  EXPECT_EQ(links.size(), 13u);
  for (const auto& l : links) {
    SCOPED_TRACE(l->name);
    ASSERT_TRUE(l->inertial);
    const auto& in = *l->inertial;
    EXPECT_GT(in.mass, 0.0);
    Eigen::Matrix3d i;
    i << in.ixx, in.ixy, in.ixz, in.ixy, in.iyy, in.iyz, in.ixz, in.iyz, in.izz;
    const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(i).eigenvalues();
    EXPECT_GT(ev.minCoeff(), 0.0);
    // Triangle inequality of the principal moments (a physical mass distribution).
    EXPECT_GE(ev[0] + ev[1], ev[2] * (1 - 1e-9));
    const std::string n = l->name;
    if (n.rfind("panda_link", 0) == 0 && n != "panda_link8" && n != "panda_link0") {
      EXPECT_GE(in.mass, 0.6);
      EXPECT_LE(in.mass, 5.0);
    }
    if (n.find("finger") == std::string::npos && n != "panda_link8" && n != "panda_grasptarget") {
      EXPECT_FALSE(l->collision_array.empty());
      EXPECT_FALSE(l->visual_array.empty());
      for (const auto& v : l->visual_array) ASSERT_TRUE(v->material);
    }
  }
  double total = 0.0;
  for (const auto& l : links) total += l->inertial->mass;
  EXPECT_GT(total, 17.0);  // Panda arm ~18 kg with the hand
  EXPECT_LT(total, 22.0);
}

TEST(Kinematics, GenericJointTypes) {
  const Chain c = Chain::from_urdf_string(kTestUrdf, "base", "e", "test.urdf");
  ASSERT_EQ(c.num_joints(), 3);
  EXPECT_EQ(c.joint_names(), (std::vector<std::string>{"j_rev", "j_pri", "j_cont"}));
  EXPECT_EQ(c.link_names(), (std::vector<std::string>{"base", "a", "b", "c", "d", "e"}));
  EXPECT_EQ(c.joint_types()[2], ea::kinematics::JointType::Continuous);
  EXPECT_TRUE(std::isinf(c.lower_limits()[2]) && c.lower_limits()[2] < 0);
  EXPECT_TRUE(std::isinf(c.upper_limits()[2]) && c.upper_limits()[2] > 0);
  EXPECT_DOUBLE_EQ(c.lower_limits()[1], -0.2);
  EXPECT_DOUBLE_EQ(c.upper_limits()[0], 1.5);
  EXPECT_DOUBLE_EQ(c.velocity_limits()[2], 3.0);
  EXPECT_DOUBLE_EQ(c.effort_limits()[1], 50.0);

  // Hand-composed expected pose.
  Eigen::VectorXd q(3);
  q << 0.7, 0.25, -2.0;
  Eigen::Isometry3d o1 = trans(0.1, 0.2, 0.3);
  o1.linear() = (Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(-0.2, Eigen::Vector3d::UnitY()) *
                 Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()))
                    .toRotationMatrix();
  const Eigen::Isometry3d expected = o1 * Eigen::Isometry3d(Eigen::AngleAxisd(0.7, Eigen::Vector3d(0, 1, 1).normalized())) *
                                     trans(0, 0, 0.5) * trans(0.25, 0, 0) * trans(0.2, 0, 0) * rot_x(kPi / 2) *
                                     trans(0, 0.1, 0.2) * rot_z(-2.0) * trans(0.3, 0, 0);
  EXPECT_LT((c.forward(q).matrix() - expected.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  const auto poses = c.link_poses(q);
  ASSERT_EQ(poses.size(), 6u);
  EXPECT_LT((poses.back().matrix() - expected.matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_TRUE(poses.front().isApprox(Eigen::Isometry3d::Identity()));

  // Capsules from collision primitives: cylinder (the sphere at its end is dropped), the far sphere, the box.
  const auto& caps = c.capsules();
  ASSERT_EQ(caps.size(), 3u);
  EXPECT_EQ(caps[0].link_index, 1);
  EXPECT_LT((caps[0].a - Eigen::Vector3d(0, 0, 0)).norm(), 1e-12);
  EXPECT_LT((caps[0].b - Eigen::Vector3d(0, 0, 0.2)).norm(), 1e-12);
  EXPECT_DOUBLE_EQ(caps[0].radius, 0.05);
  EXPECT_EQ(caps[1].link_index, 1);
  EXPECT_DOUBLE_EQ(caps[1].radius, 0.02);
  EXPECT_EQ(caps[2].link_index, 2);  // box 0.1 x 0.4 x 0.2: segment along y, radius = half cross diagonal
  EXPECT_LT((caps[2].b - Eigen::Vector3d(0, 0.2, 0)).norm(), 1e-12);
  EXPECT_NEAR(caps[2].radius, 0.5 * std::hypot(0.1, 0.2), 1e-12);
}

TEST(Kinematics, ParseErrorsNameFileAndProblem) {
  auto expect_error = [](auto fn, const std::vector<std::string>& fragments) {
    try {
      fn();
      FAIL() << "no exception";
    } catch (const std::exception& e) {
      for (const auto& f : fragments) EXPECT_NE(std::string(e.what()).find(f), std::string::npos) << e.what();
    }
  };
  expect_error([] { Chain::from_urdf("/nonexistent/robot.urdf", "a", "b"); }, {"/nonexistent/robot.urdf", "file not found"});
  // One URDF loader (cpp/urdf): a missing file is the same urdf::FileFormatError as in the simulator.
  EXPECT_THROW(Chain::from_urdf("/nonexistent/robot.urdf", "a", "b"), ea::urdf::FileFormatError);
  expect_error([] { Chain::from_urdf_string("<robot name='x'><link name='a'>", "a", "a", "bad.urdf"); },
               {"bad.urdf", "malformed"});
  EXPECT_THROW(Chain::from_urdf_string("<robot name='x'><link name='a'>", "a", "a", "bad.urdf"), std::invalid_argument);
  expect_error([] { Chain::from_urdf_string("not xml at all", "a", "a", "junk.urdf"); }, {"junk.urdf", "malformed"});
  expect_error([] { Chain::from_urdf_string(kTestUrdf, "nope", "e", "t.urdf"); }, {"base_link", "t.urdf", "'nope'"});
  EXPECT_THROW(Chain::from_urdf_string(kTestUrdf, "nope", "e", "t.urdf"), std::invalid_argument);
  expect_error([] { Chain::from_urdf_string(kTestUrdf, "base", "zz", "t.urdf"); }, {"tip_link", "'zz'"});
  expect_error([] { Chain::from_urdf_string(kTestUrdf, "b", "side", "t.urdf"); }, {"t.urdf", "not reachable"});
  EXPECT_THROW(Chain::from_urdf_string(kTestUrdf, "e", "base", "t.urdf"), std::invalid_argument);
  expect_error([] { Chain::from_urdf(kPanda, "panda_hand", "panda_link3"); }, {"panda.urdf", "not reachable"});
  const std::string floating = R"(<robot name="f"><link name="a"/><link name="b"/>
    <joint name="jf" type="floating"><parent link="a"/><child link="b"/></joint></robot>)";
  expect_error([&] { Chain::from_urdf_string(floating, "a", "b", "f.urdf"); }, {"f.urdf", "jf", "unsupported"});
}

// Regression (issue 11): the chain used to accept a URDF the simulator rejects (urdfdom drops bad
// numbers) and raised std::runtime_error for malformed files; both are std::invalid_argument now.
TEST(Kinematics, BadUrdfValuesAreInvalidArgumentLikeTheSimulator) {
  const std::string bad_mass = R"(<robot name="r"><link name="a"/><link name="b"><inertial><mass value="nan"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
    <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>)";
  EXPECT_THROW(Chain::from_urdf_string(bad_mass, "a", "b", "m.urdf"), std::invalid_argument);
  try {
    Chain::from_urdf_string(bad_mass, "a", "b", "m.urdf");
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("m.urdf"), std::string::npos) << msg;
    EXPECT_NE(msg.find("link 'b'"), std::string::npos) << msg;
    EXPECT_NE(msg.find("mass"), std::string::npos) << msg;
  }
  const std::string bad_box = R"(<robot name="r"><link name="a"><collision><geometry><box size="-1 0 nan"/>
    </geometry></collision></link></robot>)";
  EXPECT_THROW(Chain::from_urdf_string(bad_box, "a", "a", "b.urdf"), std::invalid_argument);
  EXPECT_THROW(Chain::from_urdf_string("not xml at all", "a", "a", "junk.urdf"), std::invalid_argument);
}

// Issue 13: one URDF model (cpp/urdf) for the chain and the simulator.
TEST(Kinematics, ChainFromParsedModelEqualsChainFromFile) {
  const ea::urdf::RobotModel model = ea::urdf::parse_urdf_file(kPanda);  // meshes loaded, as the scene does
  const Chain a = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  const Chain b = Chain::from_model(model, "panda_link0", "panda_grasptarget");
  EXPECT_EQ(a.source(), b.source());
  EXPECT_EQ(a.link_names(), b.link_names());
  EXPECT_EQ(a.joint_names(), b.joint_names());
  EXPECT_EQ(a.joint_types(), b.joint_types());
  EXPECT_EQ(a.lower_limits(), b.lower_limits());
  EXPECT_EQ(a.upper_limits(), b.upper_limits());
  EXPECT_EQ(a.velocity_limits(), b.velocity_limits());
  ASSERT_EQ(a.capsules().size(), b.capsules().size());
  for (size_t i = 0; i < a.capsules().size(); ++i) {
    EXPECT_EQ(a.capsules()[i].a, b.capsules()[i].a);
    EXPECT_EQ(a.capsules()[i].radius, b.capsules()[i].radius);
  }
  std::mt19937_64 rng(5);
  for (int k = 0; k < 20; ++k) {
    const Eigen::VectorXd q = a.random_configuration(rng);
    EXPECT_EQ(a.forward(q).matrix(), b.forward(q).matrix());  // bit-identical
  }
}

TEST(Kinematics, BadFilesRaiseTheSimulatorsErrorTypeAndMessage) {
  const std::vector<std::string> bad = {
      "<robot name='x'><link name='a'>",  // malformed XML
      R"(<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/>
         <child link="b"/><origin xyz="0 nan 0"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint></robot>)",
      R"(<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute"><parent link="a"/>
         <child link="b"/><limit lower="0" upper="1" effort="-1" velocity="1"/></joint></robot>)",
      R"(<robot name="r"><link name="a"><contact><restitution value="2"/></contact></link></robot>)",
  };
  for (const std::string& xml : bad) {
    std::string from_sim, from_chain;
    try {
      ea::urdf::parse_urdf_string(xml, ".", "bad.urdf");
    } catch (const ea::urdf::FileFormatError& e) {
      from_sim = e.what();
    }
    try {
      Chain::from_urdf_string(xml, "a", "a", "bad.urdf");
    } catch (const ea::urdf::FileFormatError& e) {
      from_chain = e.what();
    }
    EXPECT_NE(from_sim.find("urdf_path: bad.urdf: "), std::string::npos) << xml;
    EXPECT_EQ(from_sim, from_chain) << xml;
  }
}

TEST(Kinematics, CapsuleGeometryBecomesAChainCapsule) {
  const std::string xml = R"(<robot name="r"><link name="a"/><link name="b"><collision><origin xyz="0 0 0.5"/>
    <geometry><capsule radius="0.05" length="0.2"/></geometry></collision></link>
    <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>)";
  const Chain c = Chain::from_urdf_string(xml, "a", "b", "cap.urdf");
  ASSERT_EQ(c.capsules().size(), 1u);
  EXPECT_EQ(c.capsules()[0].link_index, 1);
  EXPECT_NEAR((c.capsules()[0].a - Eigen::Vector3d(0, 0, 0.4)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((c.capsules()[0].b - Eigen::Vector3d(0, 0, 0.6)).norm(), 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(c.capsules()[0].radius, 0.05);
}

TEST(Kinematics, ArgumentValidation) {
  const Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  try {
    c.forward(Eigen::VectorXd::Zero(6));
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()), "q: expected 7 joint values, got 6");
  }
  Eigen::VectorXd q = Eigen::VectorXd::Zero(7);
  q[3] = std::nan("");
  EXPECT_THROW(c.jacobian(q), std::invalid_argument);
  const Eigen::VectorXd home = ea::kinematics::panda_home_q();
  Eigen::Isometry3d bad = c.forward(home);
  bad.linear() *= 1.1;
  try {
    c.ik(bad, home);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).rfind("target:", 0), 0u);
  }
  IkOptions o;
  o.rest_pose = Eigen::VectorXd::Zero(3);
  EXPECT_THROW(c.ik(c.forward(home), home, o), std::invalid_argument);
  EXPECT_THROW(c.ik(c.forward(home), Eigen::VectorXd::Zero(8)), std::invalid_argument);
  EXPECT_THROW(ea::kinematics::dual_arm_base_pose("middle"), std::invalid_argument);
  EXPECT_THROW(c.point_jacobian(home, 11, Eigen::Vector3d::Zero()), std::invalid_argument);
}

// ------------------------------------------------------------------ forward kinematics

TEST(Kinematics, PandaMatchesModifiedDH) {
  Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  std::mt19937_64 rng(1);
  double worst_p = 0.0, worst_r = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd q = random_q(c, rng);
    const auto ref = mdh_frames(q);
    const auto poses = c.link_poses(q);
    ASSERT_EQ(poses.size(), 11u);
    for (int i = 0; i < 10; ++i) {  // links 1..7, link8 (flange), hand, grasptarget
      worst_p = std::max(worst_p, (poses[i + 1].translation() - ref[i].translation()).norm());
      worst_r = std::max(worst_r, rotation_angle(poses[i + 1].linear(), ref[i].linear()));
    }
    EXPECT_LT((c.forward(q).matrix() - ref[9].matrix()).cwiseAbs().maxCoeff(), 1e-9);
  }
  EXPECT_LE(worst_p, 1e-6);
  EXPECT_LE(worst_r, 1e-6);
  std::printf("[kinematics] FK vs modified DH over 200 configurations: max %.2e m, %.2e rad\n", worst_p, worst_r);

  // Base pose: world = base * chain.
  c.set_base_pose(ea::kinematics::dual_arm_base_pose("left"));
  const Eigen::VectorXd home = ea::kinematics::panda_home_q();
  EXPECT_LT((c.forward(home).translation() - (mdh_frames(home)[9].translation() + Eigen::Vector3d(0, 0.37, 0))).norm(),
            1e-12);
  // Home: gripper pointing down (TCP z = -world z), in front of the base.
  EXPECT_LT((c.forward(home).linear().col(2) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-9);
  EXPECT_GT(c.forward(home).translation().x(), 0.25);
}

TEST(Kinematics, JacobianMatchesFiniteDifferences) {
  std::vector<Chain> chains;
  chains.push_back(Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget"));
  chains.back().set_base_pose(Eigen::Translation3d(0.1, -0.37, 0.05) * Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()));
  chains.push_back(Chain::from_urdf(kPanda, "panda_link0", "panda_leftfinger"));
  chains.push_back(Chain::from_urdf_string(kTestUrdf, "base", "e", "test.urdf"));
  std::mt19937_64 rng(2);
  const double h = 1e-6;
  for (const Chain& c : chains) {
    for (int trial = 0; trial < 50; ++trial) {
      const Eigen::VectorXd q = random_q(c, rng);
      const auto j = c.jacobian(q);
      Eigen::Matrix<double, 6, Eigen::Dynamic> fd(6, c.num_joints());
      for (int k = 0; k < c.num_joints(); ++k) {
        Eigen::VectorXd qp = q, qm = q;
        qp[k] += h;
        qm[k] -= h;
        const Eigen::Isometry3d tp = c.forward(qp), tm = c.forward(qm);
        fd.col(k).head<3>() = (tp.translation() - tm.translation()) / (2 * h);
        const Eigen::AngleAxisd w(tp.linear() * tm.linear().transpose());
        fd.col(k).tail<3>() = w.axis() * w.angle() / (2 * h);
      }
      EXPECT_LT((j - fd).cwiseAbs().maxCoeff(), 1e-7) << c.source();
    }
  }
}

TEST(Kinematics, JacobianPseudoInverseIsIkSensitivity) {
  const Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  std::mt19937_64 rng(9);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd q = random_q(c, rng);
    const auto j = c.jacobian(q);
    const auto jp = c.jacobian_pseudo_inverse(q);
    ASSERT_EQ(jp.rows(), 7);
    EXPECT_LT((j * jp - Eigen::Matrix<double, 6, 6>::Identity()).cwiseAbs().maxCoeff(), 1e-9);
    EXPECT_LT((jp * j * jp - jp).cwiseAbs().maxCoeff(), 1e-9);
    const auto jd = c.jacobian_pseudo_inverse(q, 1e-12);
    EXPECT_LT((jd - jp).cwiseAbs().maxCoeff(), 1e-6);
  }
  // dq = J^+ dx predicts the IK solution for a small target displacement (the joint-energy gradient).
  const Eigen::VectorXd q0 = ea::kinematics::panda_home_q();
  Eigen::Matrix<double, 6, 1> dx;
  dx << 1e-4, -2e-4, 1.5e-4, 2e-4, 0, -1e-4;
  Eigen::Isometry3d target = c.forward(q0);
  target.translation() += dx.head<3>();
  target.linear() = Eigen::AngleAxisd(dx.tail<3>().norm(), dx.tail<3>().normalized()).toRotationMatrix() * target.linear();
  IkOptions tight;
  tight.position_tolerance = 1e-12;
  tight.orientation_tolerance = 1e-12;
  tight.limit_margin = 0.0;
  const IkResult r = c.ik(target, q0, tight);
  EXPECT_LT((r.q - q0 - c.jacobian_pseudo_inverse(q0) * dx).norm(), 1e-6);
}

// ------------------------------------------------------------------ inverse kinematics

TEST(Kinematics, IkRoundTripRandomPoses) {
  Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  c.set_base_pose(ea::kinematics::dual_arm_base_pose("right"));
  std::mt19937_64 rng(3);
  const int trials = 200;
  int success_single = 0, success_restarts = 0, total_iterations = 0;
  IkOptions single;
  IkOptions restarts;
  restarts.num_restarts = 10;
  for (int trial = 0; trial < trials; ++trial) {
    const Eigen::VectorXd q_true = random_q(c, rng);
    const Eigen::VectorXd q_start = random_q(c, rng);
    const Eigen::Isometry3d target = c.forward(q_true);
    restarts.seed = trial;
    for (int mode = 0; mode < 2; ++mode) {
      const IkResult r = c.ik(target, q_start, mode == 0 ? single : restarts);
      ASSERT_TRUE(r.q.allFinite());
      EXPECT_TRUE(c.within_limits(r.q));
      EXPECT_TRUE(std::isfinite(r.position_error) && std::isfinite(r.orientation_error));
      const Eigen::Isometry3d reached = c.forward(r.q);
      const double pe = (reached.translation() - target.translation()).norm();
      const double oe = rotation_angle(reached.linear(), target.linear());
      EXPECT_NEAR(pe, r.position_error, 1e-9);
      EXPECT_NEAR(oe, r.orientation_error, 1e-6);
      const bool ok = r.converged && pe <= 1e-4 && oe <= 1e-3;
      if (r.converged) {
        EXPECT_EQ(r.status, "converged");
        EXPECT_TRUE(ok);
      }
      if (mode == 0) {
        success_single += ok;
      } else {
        success_restarts += ok;
        total_iterations += r.iterations;
      }
    }
  }
  std::printf("[kinematics] IK round trip, random poses from random starts: %d/%d without restarts, "
              "%d/%d with up to 10 restarts (mean %.1f iterations)\n",
              success_single, trials, success_restarts, trials, double(total_iterations) / trials);
  EXPECT_GE(success_single, 0.40 * trials);  // cold single attempts hit joint-limit local minima (~50%)
  EXPECT_GE(success_restarts, 0.97 * trials);
}

TEST(Kinematics, IkWarmStartAndPositionOnly) {
  const Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  std::mt19937_64 rng(4);
  std::normal_distribution<double> noise(0.0, 1.0);
  int converged = 0, max_iterations = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd q_true = c.clamp(ea::kinematics::panda_home_q() + 0.5 * Eigen::VectorXd::NullaryExpr(7, [&] { return noise(rng); }));
    Eigen::VectorXd q_start = c.clamp(q_true + 0.05 * Eigen::VectorXd::NullaryExpr(7, [&] { return noise(rng); }));
    const IkResult r = c.ik(c.forward(q_true), q_start);
    converged += r.converged;
    max_iterations = std::max(max_iterations, r.iterations);
  }
  EXPECT_GE(converged, 99);
  EXPECT_LE(max_iterations, 50);

  // Position only: orientation free, error reported as 0; rest pose pulls the redundancy.
  const Eigen::VectorXd home = ea::kinematics::panda_home_q();
  Eigen::Isometry3d target = c.forward(home);
  target.translation() += Eigen::Vector3d(0.1, 0.1, -0.1);
  target.linear() = Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitX()).toRotationMatrix();
  IkOptions pos;
  pos.use_orientation = false;
  const IkResult rp = c.ik(target, home, pos);
  EXPECT_TRUE(rp.converged);
  EXPECT_EQ(rp.orientation_error, 0.0);
  EXPECT_LT((c.forward(rp.q).translation() - target.translation()).norm(), 1e-5);
  IkOptions rest = pos;
  rest.rest_pose = home;
  rest.null_space_gain = 0.5;
  Eigen::VectorXd far_start = home;
  far_start[0] += 0.8;
  far_start[2] -= 0.8;
  const IkResult without_rest = c.ik(target, far_start, pos);
  const IkResult with_rest = c.ik(target, far_start, rest);
  EXPECT_TRUE(without_rest.converged && with_rest.converged);
  EXPECT_LT((with_rest.q - home).norm(), 0.8 * (without_rest.q - home).norm());
}

TEST(Kinematics, IkUnreachableIsReportedNotThrown) {
  Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  c.set_base_pose(ea::kinematics::dual_arm_base_pose("left"));
  const Eigen::VectorXd home = ea::kinematics::panda_home_q();
  const Eigen::Vector3d dirs[] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {-1, -1, 0.5}};
  for (const auto& dir : dirs) {
    Eigen::Isometry3d target = c.forward(home);
    target.translation() += 2.0 * dir.normalized();
    IkOptions o;
    o.num_restarts = 2;
    const IkResult r = c.ik(target, home, o);
    EXPECT_FALSE(r.converged);
    EXPECT_NE(r.status, "converged");
    EXPECT_TRUE(r.q.allFinite());
    EXPECT_TRUE(c.within_limits(r.q));
    EXPECT_TRUE(std::isfinite(r.position_error));
    EXPECT_GT(r.position_error, 0.8);  // reach of a Panda ~0.855 m + hand: 2 m away stays > 0.8 m off
    EXPECT_LT(r.position_error, 2.0);  // but it moved toward the target
    EXPECT_LE(r.iterations, 3 * o.max_iterations);
  }
  // Degenerate inputs stay finite: zero iterations, zero damping at a singular (straight) configuration.
  IkOptions zero;
  zero.max_iterations = 0;
  const IkResult r0 = c.ik(c.forward(home), home, zero);
  EXPECT_TRUE(r0.converged);
  IkOptions nodamp;
  nodamp.damping = 0.0;
  Eigen::Isometry3d up = c.forward(Eigen::VectorXd::Zero(7));
  up.translation().z() += 0.5;
  const IkResult rs = c.ik(up, c.clamp(Eigen::VectorXd::Zero(7)), nodamp);
  EXPECT_TRUE(rs.q.allFinite());
  EXPECT_TRUE(std::isfinite(rs.position_error));
}

TEST(Kinematics, IkRespectsJointLimitsNearBoundary) {
  const Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  std::mt19937_64 rng(5);
  int converged = 0;
  for (int trial = 0; trial < 50; ++trial) {
    // Targets produced by configurations with joints exactly at their limits.
    Eigen::VectorXd q_true = random_q(c, rng);
    for (int k = 0; k < 7; ++k)
      if ((rng() & 3) == 0) q_true[k] = (rng() & 1) ? c.upper_limits()[k] : c.lower_limits()[k];
    IkOptions o;
    o.num_restarts = 5;
    o.seed = trial;
    const IkResult r = c.ik(c.forward(q_true), random_q(c, rng), o);
    EXPECT_TRUE(c.within_limits(r.q)) << r.q.transpose();
    converged += r.converged;
  }
  EXPECT_GE(converged, 45);
}

// ------------------------------------------------------------------ capsules and distances

TEST(Kinematics, SegmentDistanceMatchesDenseSampling) {
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  auto rv = [&] { return Eigen::Vector3d(u(rng), u(rng), u(rng)); };
  for (int trial = 0; trial < 300; ++trial) {
    Eigen::Vector3d p0 = rv(), p1 = rv(), q0 = rv(), q1 = rv();
    if (trial % 5 == 1) p1 = p0;                        // point vs segment
    if (trial % 5 == 2) q1 = q0 + 0.7 * (p1 - p0);      // parallel
    if (trial % 5 == 3) q0 = q1 = p0 + 0.5 * (p1 - p0);  // point on the segment
    const auto d = ea::kinematics::segment_distance(p0, p1, q0, q1);
    double brute = 1e9;
    for (int i = 0; i <= 400; ++i)
      for (int j = 0; j <= 400; ++j)
        brute = std::min(brute, ((p0 + (p1 - p0) * (i / 400.0)) - (q0 + (q1 - q0) * (j / 400.0))).norm());
    EXPECT_LE(d.distance, brute + 1e-12);
    EXPECT_GE(d.distance, brute - 5e-3);
    EXPECT_NEAR((d.point_a - d.point_b).norm(), d.distance, 1e-12);
    EXPECT_TRUE(d.s >= 0 && d.s <= 1 && d.t >= 0 && d.t <= 1);
  }
  ea::kinematics::Capsule a{0, {0, 0, 0}, {1, 0, 0}, 0.1}, b{0, {0.5, 0.5, 0}, {0.5, 0.5, 1}, 0.2};
  EXPECT_NEAR(ea::kinematics::capsule_distance(a, b).distance, 0.2, 1e-12);
}

TEST(Kinematics, PointJacobianAndLinkDistanceGradients) {
  Chain left = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  Chain right = left;
  left.set_base_pose(ea::kinematics::dual_arm_base_pose("left"));
  right.set_base_pose(ea::kinematics::dual_arm_base_pose("right"));
  // Every moving link of the arm carries capsules; the capsules are in the right place (home: TCP
  // inside or near the hand capsule).
  std::vector<int> per_link(left.link_names().size(), 0);
  for (const auto& cap : left.capsules()) per_link[cap.link_index]++;
  for (int li = 0; li <= 7; ++li) EXPECT_GE(per_link[li], 1) << left.link_names()[li];
  EXPECT_GE(per_link[left.link_index("panda_hand")], 1);
  const Eigen::VectorXd home = ea::kinematics::panda_home_q();
  const auto caps = left.link_capsules(home);
  ASSERT_EQ(caps.size(), left.capsules().size());
  // Capsule chain is connected: each capsule (link order) overlaps one before it.
  for (size_t i = 1; i < caps.size(); ++i) {
    double closest = 1e9;
    for (size_t j = 0; j < i; ++j)
      closest = std::min(closest, ea::kinematics::capsule_distance(caps[i], caps[j]).distance);
    EXPECT_LT(closest, 0.0) << "capsule " << i << " on " << left.link_names()[caps[i].link_index];
  }

  std::mt19937_64 rng(7);
  const double h = 1e-6;
  int checked = 0;
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd qa = random_q(left, rng), qb = random_q(right, rng);
    // Point Jacobian vs finite differences of a point fixed on a random link.
    const int link = 1 + static_cast<int>(rng() % 10);
    const Eigen::Vector3d local(0.05, -0.02, 0.03);
    const auto pj = left.point_jacobian(qa, link, left.link_poses(qa)[link] * local);
    for (int k = 0; k < 7; ++k) {
      Eigen::VectorXd qp = qa, qm = qa;
      qp[k] += h;
      qm[k] -= h;
      const Eigen::Vector3d fd =
          (left.link_poses(qp)[link] * local - left.link_poses(qm)[link] * local) / (2 * h);
      EXPECT_LT((pj.col(k) - fd).norm(), 1e-7);
    }
    // Distance gradient vs finite differences away from ties between capsule pairs.
    const auto d = ea::kinematics::min_link_distance(left, qa, right, qb);
    ASSERT_EQ(d.gradient_a.size(), 7);
    ASSERT_TRUE(d.gradient_a.allFinite() && d.gradient_b.allFinite());
    bool same_pair = true;
    Eigen::VectorXd fda(7), fdb(7);
    for (int k = 0; k < 7; ++k) {
      Eigen::VectorXd qp = qa, qm = qa;
      qp[k] += h;
      qm[k] -= h;
      const auto dp = ea::kinematics::min_link_distance(left, qp, right, qb, false);
      const auto dm = ea::kinematics::min_link_distance(left, qm, right, qb, false);
      same_pair &= dp.capsule_a == d.capsule_a && dm.capsule_a == d.capsule_a && dp.capsule_b == d.capsule_b;
      fda[k] = (dp.distance - dm.distance) / (2 * h);
      qp = qb;
      qm = qb;
      qp[k] += h;
      qm[k] -= h;
      const auto ep = ea::kinematics::min_link_distance(left, qa, right, qp, false);
      const auto em = ea::kinematics::min_link_distance(left, qa, right, qm, false);
      same_pair &= ep.capsule_b == d.capsule_b && em.capsule_b == d.capsule_b;
      fdb[k] = (ep.distance - em.distance) / (2 * h);
    }
    if (!same_pair || d.distance < 0) continue;
    ++checked;
    EXPECT_LT((d.gradient_a - fda).cwiseAbs().maxCoeff(), 1e-6);
    EXPECT_LT((d.gradient_b - fdb).cwiseAbs().maxCoeff(), 1e-6);
  }
  EXPECT_GE(checked, 50);
  // The two arms at home are well apart; reaching toward each other brings them together.
  const double d_home = ea::kinematics::min_link_distance(left, home, right, home, false).distance;
  EXPECT_GT(d_home, 0.3);
  Eigen::VectorXd qa = home, qb = home;
  qa[0] = -1.2;
  qb[0] = 1.2;
  EXPECT_LT(ea::kinematics::min_link_distance(left, qa, right, qb, false).distance, d_home - 0.2);
}

// ------------------------------------------------------------------ timing

TEST(Kinematics, BenchmarkPrint) {
  Chain c = Chain::from_urdf(kPanda, "panda_link0", "panda_grasptarget");
  c.set_base_pose(ea::kinematics::dual_arm_base_pose("left"));
  std::mt19937_64 rng(8);
  std::normal_distribution<double> noise(0.0, 1.0);
  const int n = 2000;
  std::vector<Eigen::VectorXd> qs;
  for (int i = 0; i < n; ++i) qs.push_back(c.clamp(ea::kinematics::panda_home_q() + 0.4 * Eigen::VectorXd::NullaryExpr(7, [&] { return noise(rng); })));
  std::vector<Eigen::Isometry3d> targets;
  for (const auto& q : qs) {
    // Warm start: a target ~1 cm / 0.6 deg away from the current configuration (a candidate action).
    Eigen::Isometry3d target = c.forward(q);
    target.translation() += Eigen::Vector3d(0.006, -0.005, 0.006);
    target.linear() = target.linear() * Eigen::AngleAxisd(0.01, Eigen::Vector3d::UnitY()).toRotationMatrix();
    targets.push_back(target);
  }
  using clock = std::chrono::steady_clock;
  auto seconds = [](clock::time_point a, clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
  double sink = 0.0, fk = 1e9, jac = 1e9, ik = 1e9;  // best of 5 repetitions (the machine is shared)
  int converged = 0, iterations = 0;
  for (int rep = 0; rep < 5; ++rep) {
    converged = iterations = 0;
    auto t0 = clock::now();
    for (const auto& q : qs) sink += c.forward(q).translation().x();
    auto t1 = clock::now();
    for (const auto& q : qs) sink += c.jacobian(q)(0, 0);
    auto t2 = clock::now();
    for (int i = 0; i < n; ++i) {
      const IkResult r = c.ik(targets[i], qs[i]);
      converged += r.converged;
      iterations += r.iterations;
    }
    auto t3 = clock::now();
    fk = std::min(fk, seconds(t0, t1));
    jac = std::min(jac, seconds(t1, t2));
    ik = std::min(ik, seconds(t2, t3));
  }
  const double us = 1e6 / n;
  std::printf("[kinematics] per call (best of 5): FK %.3f us, Jacobian %.3f us, warm-started IK (1 cm, 0.6 deg) %.2f us "
              "(%d/%d converged, %.2f iterations)%s\n",
              fk * us, jac * us, ik * us, converged, n, double(iterations) / n, sink == 12345.0 ? "!" : "");
  EXPECT_GE(converged, n * 99 / 100);
}
