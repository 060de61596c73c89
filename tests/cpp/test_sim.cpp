// Scene: URDF loading, kinematics of the Bullet model, control, contacts, determinism, snapshots.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <random>
#include <unistd.h>
#include <string>

#include "sim/scene.hpp"
#include "urdf/model.hpp"

using namespace ea::sim;

namespace {

const std::string kTest = std::string(EA_SOURCE_DIR) + "/scenes/test/";
const std::string kObjects = std::string(EA_SOURCE_DIR) + "/scenes/objects/";

// Independent forward kinematics straight from the parsed URDF tree.
std::vector<Eigen::Isometry3d> model_fk(const RobotModel& m, const Eigen::Isometry3d& base, const Eigen::VectorXd& q) {
  std::vector<Eigen::Isometry3d> out(m.links.size());
  int j = 0;
  for (size_t i = 0; i < m.links.size(); ++i) {
    const LinkModel& l = m.links[i];
    if (l.parent < 0) {
      out[i] = base;
      continue;
    }
    Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
    if (l.joint_type == JointType::Revolute || l.joint_type == JointType::Continuous)
      motion.linear() = Eigen::AngleAxisd(q[j++], l.joint_axis).toRotationMatrix();
    else if (l.joint_type == JointType::Prismatic)
      motion.translation() = q[j++] * l.joint_axis;
    out[i] = out[l.parent] * l.joint_origin * motion;
  }
  return out;
}

double pose_error(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  return std::max((a.translation() - b.translation()).norm(), (a.linear() - b.linear()).cwiseAbs().maxCoeff());
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

bool bit_equal(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  return a.size() == b.size() && std::memcmp(a.data(), b.data(), sizeof(double) * a.size()) == 0;
}

// A small world: table, the test arm, three objects; torque + position control.
void build_world(Scene& s, int* arm_out = nullptr) {
  ObjectOptions table;
  table.mass = 0;
  s.add_box(Eigen::Vector3d(1.0, 1.0, 0.1), Eigen::Vector3d(0, 0, -0.05), Eigen::Vector4d(0, 0, 0, 1), table);
  const int arm = s.load_urdf(kTest + "arm3.urdf", Eigen::Vector3d(-0.3, 0, 0), Eigen::Vector4d(0, 0, 0, 1), true);
  ObjectOptions o;
  o.mass = 0.2;
  s.add_box(Eigen::Vector3d(0.05, 0.05, 0.05), Eigen::Vector3d(0.1, 0.0, 0.025));
  s.add_sphere(0.03, Eigen::Vector3d(0.2, 0.1, 0.3), Eigen::Vector4d(0, 0, 0, 1), o);
  s.add_cylinder(0.03, 0.1, Eigen::Vector3d(0.0, -0.2, 0.2), Eigen::Vector4d(0.3, 0, 0, 1), o);
  s.set_joint_position_targets(arm, Eigen::Vector3d(1.0, 0.15, 0.0), {}, Eigen::Vector3d(50, 100, 5));
  if (arm_out) *arm_out = arm;
}

void script(Scene& s, int arm, int steps) {
  for (int i = 0; i < steps; ++i) {
    if (i % 50 == 0) {
      const double t = 0.2 * i * s.time_step();
      s.set_joint_position_targets(arm, Eigen::Vector3d(std::sin(t), 0.1 * std::cos(t), 2 * t));
    }
    s.step();
  }
}

}  // namespace

TEST(SimUrdf, ParsesJointsLinksLimitsAndExtensions) {
  const RobotModel m = parse_urdf_file(kTest + "arm3.urdf");
  ASSERT_EQ(m.links.size(), 5u);
  EXPECT_EQ(m.links[0].name, "base");
  EXPECT_EQ(m.links[1].name, "upper");
  EXPECT_EQ(m.links[4].name, "tool");
  EXPECT_EQ(m.links[1].joint_type, JointType::Revolute);
  EXPECT_EQ(m.links[2].joint_type, JointType::Prismatic);
  EXPECT_EQ(m.links[3].joint_type, JointType::Continuous);
  EXPECT_EQ(m.links[4].joint_type, JointType::Fixed);
  EXPECT_DOUBLE_EQ(m.links[1].lower_limit, -2.0);
  EXPECT_DOUBLE_EQ(m.links[2].upper_limit, 0.2);
  EXPECT_DOUBLE_EQ(m.links[1].damping, 0.5);
  EXPECT_DOUBLE_EQ(m.links[3].friction, 0.2);
  EXPECT_NEAR(m.links[3].joint_axis.norm(), 1.0, 1e-12);
  // Capsule (renamed for urdfdom) and mesh geometry.
  EXPECT_EQ(m.links[2].collisions.at(0).geometry.type, ShapeType::Capsule);
  EXPECT_DOUBLE_EQ(m.links[2].collisions[0].geometry.size.y(), 0.15);
  ASSERT_EQ(m.links[3].collisions.at(0).geometry.type, ShapeType::Mesh);
  EXPECT_EQ(m.links[3].collisions[0].geometry.mesh->triangles.size(), 12u);
  EXPECT_NEAR(m.links[3].collisions[0].geometry.mesh->vertices[6].z(), 0.03, 1e-7);
  // Materials and <contact>.
  EXPECT_FLOAT_EQ(m.links[0].visuals.at(0).rgba[2], 0.9f);
  EXPECT_FLOAT_EQ(m.links[1].visuals.at(0).rgba[0], 0.9f);
  EXPECT_TRUE(m.links[3].has_contact);
  EXPECT_DOUBLE_EQ(m.links[3].contact.lateral_friction, 0.9);
  EXPECT_DOUBLE_EQ(m.links[3].contact.contact_stiffness, 20000);
  EXPECT_TRUE(m.links[3].contact.friction_anchor);
  EXPECT_FALSE(m.links[1].has_contact);
}

TEST(SimUrdf, ErrorsNameTheFileAndTheProblem) {
  std::string msg = error_of([] { parse_urdf_file(kTest + "does_not_exist.urdf"); });
  EXPECT_NE(msg.find("urdf_path"), std::string::npos) << msg;
  EXPECT_NE(msg.find("does_not_exist.urdf"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
  msg = error_of([] { parse_urdf_file(kTest + "malformed.urdf"); });
  EXPECT_NE(msg.find("malformed.urdf"), std::string::npos) << msg;
  EXPECT_NE(msg.find("malformed XML"), std::string::npos) << msg;
  msg = error_of([] { parse_urdf_file(kTest + "bad_joint.urdf"); });
  EXPECT_NE(msg.find("bad_joint.urdf"), std::string::npos) << msg;
  EXPECT_NE(msg.find("invalid URDF"), std::string::npos) << msg;
  EXPECT_NE(msg.find("missing"), std::string::npos) << msg;
  msg = error_of([] { parse_urdf_file(kTest + "bad_contact.urdf"); });
  EXPECT_NE(msg.find("lateral_friction"), std::string::npos) << msg;
  msg = error_of([] { parse_urdf_string("<robot name='x'><link name='a'><visual><geometry><mesh filename='nope.obj'/></geometry></visual></link></robot>", "/tmp", "inline"); });
  EXPECT_NE(msg.find("nope.obj"), std::string::npos) << msg;
  Scene s;
  msg = error_of([&] { s.load_urdf(kTest + "malformed.urdf"); });
  EXPECT_NE(msg.find("malformed.urdf"), std::string::npos) << msg;
  EXPECT_EQ(s.num_bodies(), 0);
}

// Regression (issue 11): urdfdom silently drops or zeroes numbers it cannot parse ("nan" mass was
// accepted and Scene::step then crashed; a box "-1 0 nan" vanished). Each is an error naming the link
// and the attribute, through the parser, the scene and the kinematic chain alike.
TEST(SimUrdf, NonFiniteOrNonPositiveValuesAreErrorsNamingLinkAndAttribute) {
  auto doc = [](const std::string& mass, const std::string& ixx, const std::string& geometry) {
    return "<robot name='r'><link name='base'/><link name='arm'><inertial><mass value='" + mass +
           "'/><inertia ixx='" + ixx + "' ixy='0' ixz='0' iyy='1e-3' iyz='0' izz='1e-3'/></inertial>"
           "<collision><geometry>" + geometry + "</geometry></collision></link>"
           "<joint name='j' type='revolute'><parent link='base'/><child link='arm'/><axis xyz='0 0 1'/>"
           "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>";
  };
  const std::string box = "<box size='0.1 0.1 0.1'/>";
  EXPECT_NO_THROW(parse_urdf_string(doc("1", "1e-3", box), "/tmp", "ok.urdf"));
  struct Case { std::string xml, fragment; };
  const std::vector<Case> cases = {
      {doc("nan", "1e-3", box), "mass"},       {doc("inf", "1e-3", box), "mass"},
      {doc("-1", "1e-3", box), "mass"},        {doc("1e400", "1e-3", box), "mass"},
      {doc("1", "nan", box), "ixx"},           {doc("1", "-1", box), "ixx"},
      {doc("1", "0", box), "positive definite"},
      {doc("1", "1e-3", "<box size='-1 0 nan'/>"), "size"},
      {doc("1", "1e-3", "<box size='-1 0.1 0.1'/>"), "size"},
      {doc("1", "1e-3", "<box size='0.1 0.1'/>"), "size"},
      {doc("1", "1e-3", "<sphere radius='nan'/>"), "radius"},
      {doc("1", "1e-3", "<sphere radius='0'/>"), "radius"},
      {doc("1", "1e-3", "<cylinder radius='0.1' length='nan'/>"), "length"},
      {doc("1", "1e-3", "<cylinder radius='0.1' length='0'/>"), "length"},
      {doc("1", "1e-3", "<capsule radius='-0.1' length='0.1'/>"), "radius"},
  };
  for (const Case& c : cases) {
    const std::string msg = error_of([&] { parse_urdf_string(c.xml, "/tmp", "bad.urdf"); });
    EXPECT_NE(msg.find("bad.urdf"), std::string::npos) << c.xml << "\n-> " << msg;
    EXPECT_NE(msg.find("link 'arm'"), std::string::npos) << c.xml << "\n-> " << msg;
    EXPECT_NE(msg.find(c.fragment), std::string::npos) << c.xml << "\n-> " << msg;
    // the same std::invalid_argument through the Bullet scene (which used to crash in step())
    const std::string path = "/tmp/ea_bad_urdf_" + std::to_string(::getpid()) + ".urdf";
    { std::ofstream(path) << c.xml; }
    Scene s;
    const std::string scene_msg = error_of([&] { s.load_urdf(path); });
    EXPECT_NE(scene_msg.find(c.fragment), std::string::npos) << scene_msg;
    EXPECT_EQ(s.num_bodies(), 0);
    std::remove(path.c_str());
  }
  // a massless link (mass 0, zero inertia) stays allowed, as no <inertial> at all
  EXPECT_NO_THROW(parse_urdf_string(doc("0", "0", box), "/tmp", "massless.urdf"));
}

TEST(SimUrdf, LoadsOBJAndSTLMeshes) {
  auto obj = load_mesh(kTest + "unit_cube.obj", Eigen::Vector3d(2, 2, 2));
  EXPECT_EQ(obj->vertices.size(), 8u);
  EXPECT_EQ(obj->triangles.size(), 12u);
  EXPECT_FLOAT_EQ(obj->vertices[6].x(), 1.0f);
  // Binary STL written on the fly: one triangle.
  const std::string stl = "/tmp/ea_sim_test_" + std::to_string(::getpid()) + ".stl";
  {
    std::ofstream f(stl, std::ios::binary);
    char header[80] = {0};
    f.write(header, 80);
    const std::uint32_t n = 1;
    f.write(reinterpret_cast<const char*>(&n), 4);
    const float data[12] = {0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1, 0};
    f.write(reinterpret_cast<const char*>(data), 48);
    const std::uint16_t attr = 0;
    f.write(reinterpret_cast<const char*>(&attr), 2);
  }
  auto tri = load_mesh(stl);
  std::remove(stl.c_str());
  ASSERT_EQ(tri->triangles.size(), 1u);
  EXPECT_FLOAT_EQ(tri->vertices[2].y(), 1.0f);
  EXPECT_NE(error_of([] { load_mesh(kTest + "arm3.urdf"); }).find("unsupported mesh format"), std::string::npos);
}

TEST(SimScene, LoadedBodyExposesJointsLinksAndLimits) {
  Scene s;
  const int arm = s.load_urdf(kTest + "arm3.urdf", Eigen::Vector3d(0, 0, 0), Eigen::Vector4d(0, 0, 0, 1), true);
  EXPECT_EQ(s.num_links(arm), 4);
  EXPECT_EQ(s.num_joints(arm), 3);
  EXPECT_EQ(s.link_name(arm, -1), "base");
  EXPECT_EQ(s.link_index(arm, "tool"), 3);
  EXPECT_EQ(s.joint_index(arm, "spin"), 2);
  EXPECT_EQ(s.joint_info(arm, 1).type, JointType::Prismatic);
  EXPECT_DOUBLE_EQ(s.joint_info(arm, 1).lower_limit, -0.1);
  EXPECT_TRUE(std::isinf(s.joint_info(arm, 2).upper_limit));
  EXPECT_DOUBLE_EQ(s.joint_info(arm, 0).max_velocity, 2.0);
  EXPECT_DOUBLE_EQ(s.contact_params(arm, 2).lateral_friction, 0.9);
  EXPECT_NEAR(s.mass(arm), 2.0 + 1.2 + 0.6 + 0.3 + 1e-3, 1e-12);
  EXPECT_NE(error_of([&] { s.link_index(arm, "nope"); }).find("link_name"), std::string::npos);
  EXPECT_NE(error_of([&] { s.joint_positions(7); }).find("body_id"), std::string::npos);
  EXPECT_NE(error_of([&] { s.set_joint_positions(arm, Eigen::Vector2d(0, 0)); }).find("positions"), std::string::npos);
}

TEST(SimScene, LinkPosesEqualUrdfForwardKinematics) {
  Scene s;
  const Eigen::Isometry3d base = make_pose(Eigen::Vector3d(0.3, -0.2, 0.1), Eigen::Vector4d(0.1, 0.2, 0.3, 0.9));
  const int arm = s.load_urdf(kTest + "arm3.urdf", base.translation(), pose_quaternion(base), true);
  const RobotModel& m = s.model(arm);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::Vector3d q(2 * u(rng), 0.05 + 0.15 * u(rng), 3 * u(rng));
    s.set_joint_positions(arm, q);
    const auto sim = s.link_poses(arm);
    const auto ref = model_fk(m, base, q);
    for (size_t i = 0; i < ref.size(); ++i) {
      EXPECT_LT(pose_error(sim[i], ref[i]), 1e-9) << "link " << i << " trial " << trial;
      EXPECT_LT(pose_error(s.link_pose(arm, static_cast<int>(i) - 1), ref[i]), 1e-9);
    }
  }
  // A floating body's base frame is the URDF root frame, not its COM.
  const int floating = s.load_urdf(kTest + "arm3.urdf", Eigen::Vector3d(1, 1, 1));
  EXPECT_LT(pose_error(s.base_pose(floating), Eigen::Isometry3d(Eigen::Translation3d(1, 1, 1))), 1e-12);
  EXPECT_NEAR((s.link_com(floating, -1) - Eigen::Vector3d(1, 1, 1.05)).norm(), 0, 1e-12);
}

TEST(SimScene, MergedFixedLinksKeepUrdfLinksAndDynamics) {
  // The same pendulum with its fixed pad merged into the arm (default) and kept separate.
  SceneOptions o;
  o.linear_damping = o.angular_damping = 0;
  Scene merged(o), separate(o);
  const std::string urdf = kTest + "fixed_pad.urdf";
  const int a = merged.load_urdf(urdf, Eigen::Vector3d::Zero(), Eigen::Vector4d(0, 0, 0, 1), true);
  const int b = separate.load_urdf(urdf, Eigen::Vector3d::Zero(), Eigen::Vector4d(0, 0, 0, 1), true, false, "", false);
  ASSERT_EQ(merged.num_links(a), 3);
  ASSERT_EQ(merged.num_joints(a), 1);
  EXPECT_EQ(merged.joint_info(a, 0).link, merged.link_index(a, "arm"));
  EXPECT_NEAR(merged.mass(a), 1.8, 1e-12);             // the massless marker adds nothing when merged
  EXPECT_NEAR(separate.mass(b), 1.8 + 1e-3, 1e-12);    // a separate massless link gets 1 g
  const double q0 = 0.3;
  merged.set_joint_positions(a, Eigen::VectorXd::Constant(1, q0));
  separate.set_joint_positions(b, Eigen::VectorXd::Constant(1, q0));
  const RobotModel& m = merged.model(a);
  const auto ref = model_fk(m, Eigen::Isometry3d::Identity(), Eigen::VectorXd::Constant(1, q0));
  for (int l = -1; l < 3; ++l) {
    EXPECT_LT(pose_error(merged.link_pose(a, l), ref[l + 1]), 1e-9) << l;
    EXPECT_LT(pose_error(separate.link_pose(b, l), ref[l + 1]), 1e-9) << l;
  }
  // Initial angular acceleration of the free pendulum: gravity torque / inertia about the hinge,
  // from the URDF's inertials at the FK poses.
  const Eigen::Vector3d axis = ref[1].linear() * m.links[1].joint_axis, pivot = ref[1].translation();
  double inertia = 0, torque = 0;
  for (size_t i = 1; i < m.links.size(); ++i) {
    const LinkModel& l = m.links[i];
    if (!l.has_inertial) continue;
    const Eigen::Isometry3d frame = ref[i] * l.inertial_origin;
    const Eigen::Vector3d r = frame.translation() - pivot;
    inertia += axis.dot(frame.linear() * l.inertia * frame.linear().transpose() * axis) +
               l.mass * (r.squaredNorm() - std::pow(r.dot(axis), 2));
    torque += axis.dot(r.cross(l.mass * Eigen::Vector3d(0, 0, -9.81)));
  }
  merged.step();
  separate.step();
  EXPECT_NEAR(merged.joint_velocities(a)[0] / merged.time_step(), torque / inertia, 1e-6 * std::abs(torque / inertia));
  EXPECT_NEAR(separate.joint_velocities(b)[0] / separate.time_step(), torque / inertia, 1e-3 * std::abs(torque / inertia));
  // Contacts on the merged pad report the pad link.
  Scene s;
  const int p = s.load_urdf(urdf, Eigen::Vector3d::Zero(), Eigen::Vector4d(0, 0, 0, 1), true);
  s.set_joint_position_targets(p, Eigen::VectorXd::Constant(1, 0.0), {}, Eigen::VectorXd::Constant(1, 20.0));
  const int pad = s.link_index(p, "pad");
  const int ball = s.add_sphere(0.015, s.link_pose(p, pad).translation() + Eigen::Vector3d(0, 0, 0.04));
  s.step(60);
  const auto cps = s.contacts(ball, p);
  ASSERT_FALSE(cps.empty());
  for (const auto& c : cps) EXPECT_EQ(c.link_b, pad);
  EXPECT_FALSE(s.contacts(ball, p, kAnyLink, pad).empty());
  EXPECT_TRUE(s.contacts(ball, p, kAnyLink, s.link_index(p, "arm")).empty());
}

TEST(SimScene, FreeFallMatchesGravity) {
  SceneOptions opt;
  opt.linear_damping = 0;
  Scene s(opt);
  const int ball = s.add_sphere(0.05, Eigen::Vector3d(0, 0, 2));
  const int steps = 120;
  s.step(steps);
  // Semi-implicit Euler: v_n = -g n dt, z_n = z_0 - g dt^2 n (n + 1) / 2.
  const double dt = s.time_step();
  EXPECT_NEAR(s.base_pose(ball).translation().z(), 2 - 9.81 * dt * dt * steps * (steps + 1) / 2, 1e-9);
  EXPECT_NEAR(s.base_velocity(ball)[2], -9.81 * dt * steps, 1e-9);
  EXPECT_NEAR(s.time(), steps * dt, 1e-12);
}

TEST(SimScene, PositionControlReachesTargets) {
  Scene s;
  const int arm = s.load_urdf(kTest + "arm3.urdf", Eigen::Vector3d::Zero(), Eigen::Vector4d(0, 0, 0, 1), true);
  const Eigen::Vector3d target(0.8, 0.12, -1.5);
  s.set_joint_position_targets(arm, target, {}, Eigen::Vector3d(50, 100, 10), Eigen::Vector3d(0.2, 0.2, 0.2));
  s.step(480);
  EXPECT_LT((s.joint_positions(arm) - target).cwiseAbs().maxCoeff(), 1e-3) << s.joint_positions(arm).transpose();
  EXPECT_LT(s.joint_velocities(arm).cwiseAbs().maxCoeff(), 1e-3);
  // Velocity control of the continuous joint.
  s.set_joint_velocity_targets(arm, Eigen::VectorXd::Constant(1, 1.5), {2}, Eigen::VectorXd::Constant(1, 10.0));
  s.step(240);
  EXPECT_NEAR(s.joint_velocities(arm)[2], 1.5, 1e-3);
  // The joint velocity limit (2 rad/s) bounds the motor.
  s.set_joint_position_targets(arm, Eigen::VectorXd::Constant(1, -1.9), {0}, Eigen::VectorXd::Constant(1, 50.0),
                               Eigen::VectorXd::Constant(1, 1.0));
  double vmax = 0;
  for (int i = 0; i < 120; ++i) {
    s.step();
    vmax = std::max(vmax, std::abs(s.joint_velocities(arm)[0]));
  }
  EXPECT_LT(vmax, 2.0 + 1e-6);
  EXPECT_GT(vmax, 1.5);
  // A joint limit stops a torque-driven joint.
  s.set_joint_torques(arm, Eigen::VectorXd::Constant(1, 30.0), {1});
  s.step(480);
  EXPECT_NEAR(s.joint_positions(arm)[1], 0.2, 5e-3);
  EXPECT_NEAR(s.joint_motor_forces(arm)[1], 30.0, 1e-12);
}

TEST(SimScene, RestingObjectsDriftLessThan1mmIn10s) {
  Scene s;
  ObjectOptions table;
  table.mass = 0;
  s.add_box(Eigen::Vector3d(1.0, 1.0, 0.1), Eigen::Vector3d(0, 0, -0.05), Eigen::Vector4d(0, 0, 0, 1), table);
  std::vector<int> ids;
  ids.push_back(s.add_box(Eigen::Vector3d(0.05, 0.05, 0.05), Eigen::Vector3d(0.1, 0, 0.025)));
  ids.push_back(s.add_cylinder(0.03, 0.12, Eigen::Vector3d(-0.1, 0.1, 0.06)));
  ids.push_back(s.add_box(Eigen::Vector3d(0.2, 0.1, 0.02), Eigen::Vector3d(0, -0.2, 0.01)));
  ids.push_back(s.add_mesh(kTest + "unit_cube.obj", Eigen::Vector3d(0.06, 0.04, 0.05), Eigen::Vector3d(0.2, 0.2, 0.025)));
  s.step(24);  // let contacts establish
  std::vector<Eigen::Vector3d> start;
  for (int id : ids) start.push_back(s.base_pose(id).translation());
  s.step(2400);
  for (size_t k = 0; k < ids.size(); ++k)
    EXPECT_LT((s.base_pose(ids[k]).translation() - start[k]).norm(), 1e-3) << s.body_name(ids[k]);
}

TEST(SimScene, ContactQueriesReportBodiesNormalsAndForces) {
  Scene s;
  ObjectOptions table;
  table.mass = 0;
  const int t = s.add_box(Eigen::Vector3d(1.0, 1.0, 0.1), Eigen::Vector3d(0, 0, -0.05), Eigen::Vector4d(0, 0, 0, 1), table);
  ObjectOptions o;
  o.mass = 0.5;
  const int box = s.add_box(Eigen::Vector3d(0.1, 0.1, 0.1), Eigen::Vector3d(0, 0, 0.05), Eigen::Vector4d(0, 0, 0, 1), o);
  const int ball = s.add_sphere(0.05, Eigen::Vector3d(0.3, 0.3, 0.5));
  s.step(60);
  const auto cps = s.contacts(box, t);
  ASSERT_GE(cps.size(), 3u);
  double fz = 0;
  for (const auto& c : cps) {
    EXPECT_EQ(c.body_a, box);
    EXPECT_EQ(c.body_b, t);
    EXPECT_EQ(c.link_a, -1);
    EXPECT_NEAR(c.normal_on_b.z(), 1.0, 1e-6);
    EXPECT_NEAR(c.position_on_b.z(), 0.0, 2e-3);
    fz += c.normal_force * c.normal_on_b.z();
  }
  EXPECT_NEAR(fz, 0.5 * 9.81, 0.05);
  // Reversed query reverses the roles.
  const auto rev = s.contacts(t, box);
  ASSERT_EQ(rev.size(), cps.size());
  EXPECT_NEAR(rev[0].normal_on_b.z(), -1.0, 1e-6);
  EXPECT_TRUE(s.in_contact(box, t));
  EXPECT_FALSE(s.in_contact(ball, t));  // still falling (0.5 m drop takes 0.32 s > 0.25 s)
  EXPECT_TRUE(s.contacts(ball).empty());
}

TEST(SimScene, DeterministicAcrossFreshScenes) {
  Scene a, b;
  int arm_a, arm_b;
  build_world(a, &arm_a);
  build_world(b, &arm_b);
  script(a, arm_a, 600);
  script(b, arm_b, 600);
  EXPECT_TRUE(bit_equal(a.state_vector(), b.state_vector()));
}

TEST(SimScene, SnapshotRestoreReproducesBitForBit) {
  Scene s;
  int arm;
  build_world(s, &arm);
  script(s, arm, 300);  // objects in contact, arm moving
  const Snapshot snap = s.snapshot();
  EXPECT_NEAR(snap.time(), 300 * s.time_step(), 1e-12);
  script(s, arm, 400);
  const Eigen::VectorXd first = s.state_vector();
  // Diverge: different commands, a removed constraint and an extra one.
  s.set_joint_torques(arm, Eigen::Vector3d(5, 20, 1));
  const int c = s.add_fixed_constraint(arm, 3, 2, -1);
  s.step(200);
  s.restore(snap);
  EXPECT_FALSE(s.has_constraint(c));
  EXPECT_NEAR(s.time(), snap.time(), 1e-12);
  script(s, arm, 400);
  EXPECT_TRUE(bit_equal(s.state_vector(), first));
  s.restore(snap);
  script(s, arm, 400);
  EXPECT_TRUE(bit_equal(s.state_vector(), first));
  // The body set must match.
  s.add_sphere(0.02, Eigen::Vector3d(0, 0, 1));
  EXPECT_NE(error_of([&] { s.restore(snap); }).find("snapshot"), std::string::npos);
}

TEST(SimScene, SnapshotKeepsPhysicalState) {
  Scene s;
  int arm;
  build_world(s, &arm);
  script(s, arm, 300);
  const Eigen::VectorXd before = s.state_vector();
  const size_t contacts_before = s.contacts().size();
  s.snapshot();
  EXPECT_TRUE(bit_equal(s.state_vector(), before));
  EXPECT_EQ(s.contacts().size(), contacts_before);
}

TEST(SimScene, FixedConstraintWeldsBodies) {
  Scene s;
  const int arm = s.load_urdf(kTest + "arm3.urdf", Eigen::Vector3d::Zero(), Eigen::Vector4d(0, 0, 0, 1), true);
  const int box = s.add_box(Eigen::Vector3d(0.04, 0.04, 0.04), s.link_pose(arm, 3).translation() + Eigen::Vector3d(0, 0, 0.05));
  const Eigen::Isometry3d rel0 = s.link_pose(arm, 3).inverse() * s.base_pose(box);
  const int c = s.add_fixed_constraint(arm, 3, box, -1);
  s.set_joint_position_targets(arm, Eigen::Vector3d(1.0, 0.1, 1.0), {}, Eigen::Vector3d(50, 100, 10));
  s.step(480);
  const Eigen::Isometry3d rel = s.link_pose(arm, 3).inverse() * s.base_pose(box);
  EXPECT_LT(pose_error(rel, rel0), 2e-3);
  s.remove_constraint(c);
  EXPECT_TRUE(s.constraint_ids().empty());
  s.remove_body(box);
  EXPECT_FALSE(s.has_body(box));
  s.step(10);
  EXPECT_NE(error_of([&] { s.remove_constraint(c); }).find("constraint_id"), std::string::npos);
}

TEST(SimScene, MeshObjectGetsBoxMassProperties) {
  Scene s;
  ObjectOptions o;
  o.mass = 1.2;
  const int mesh = s.add_mesh(kTest + "unit_cube.obj", Eigen::Vector3d(0.1, 0.2, 0.3), Eigen::Vector3d(0, 0, 1),
                              Eigen::Vector4d(0, 0, 0, 1), o);
  const LinkModel& l = s.model(mesh).links[0];
  EXPECT_NEAR(l.inertia(0, 0), 1.2 * (0.04 + 0.09) / 12, 1e-9);
  EXPECT_NEAR(l.inertia(2, 2), 1.2 * (0.01 + 0.04) / 12, 1e-9);
  EXPECT_NEAR(l.inertia(0, 1), 0, 1e-12);
  EXPECT_NEAR(l.inertial_origin.translation().norm(), 0, 1e-9);
}

TEST(SimScene, ArticulatedDrawerAndDoor) {
  Scene s;
  const int drawer = s.load_urdf(kObjects + "drawer.urdf", Eigen::Vector3d(0.6, 0, 0), Eigen::Vector4d(0, 0, 0, 1), true);
  const int door = s.load_urdf(kObjects + "door.urdf", Eigen::Vector3d(0.6, 0.8, 0), Eigen::Vector4d(0, 0, 0, 1), true);
  ASSERT_EQ(s.num_joints(drawer), 1);
  ASSERT_EQ(s.num_joints(door), 1);
  EXPECT_EQ(s.joint_info(drawer, 0).type, JointType::Prismatic);
  EXPECT_EQ(s.joint_info(door, 0).type, JointType::Revolute);
  // Passive joints stay closed; pulling the handles opens them within their limits.
  s.step(120);
  EXPECT_NEAR(s.joint_positions(drawer)[0], 0.0, 1e-3);
  const int handle_link = s.link_index(drawer, "drawer");
  for (int i = 0; i < 480; ++i) {
    s.apply_external_force(drawer, handle_link, Eigen::Vector3d(-10, 0, 0), s.link_com(drawer, handle_link));
    s.apply_external_force(door, 0, Eigen::Vector3d(-3, 0, 0), s.link_pose(door, 0) * Eigen::Vector3d(-0.06, -0.34, 0.32));
    s.step();
  }
  const double opened = s.joint_positions(drawer)[0];
  EXPECT_GT(opened, 0.2);
  EXPECT_LT(opened, 0.22 + 2e-3);
  EXPECT_GT(s.joint_positions(door)[0], 0.5);
  EXPECT_LT(s.joint_positions(door)[0], 1.6 + 5e-3);
  // The drawer front moved towards -x (the arms).
  EXPECT_LT(s.link_pose(drawer, handle_link).translation().x(), 0.6 - 0.2);
}

TEST(SimScene, VisualInstancesAndSegmentationIds) {
  Scene s;
  const int arm = s.load_urdf(kTest + "arm3.urdf", Eigen::Vector3d::Zero(), Eigen::Vector4d(0, 0, 0, 1), true);
  ObjectOptions o;
  o.rgba = Eigen::Vector4f(0, 1, 0, 1);
  const int box = s.add_box(Eigen::Vector3d(0.1, 0.2, 0.3), Eigen::Vector3d(1, 0, 0.15), Eigen::Vector4d(0, 0, 0, 1), o);
  const auto vis = s.visual_instances();
  ASSERT_EQ(vis.size(), 5u);  // base, upper, slider (capsule), wrist (mesh), box
  int capsules = 0, meshes = 0;
  for (const auto& v : vis) {
    capsules += v.type == ShapeType::Capsule;
    meshes += v.type == ShapeType::Mesh && v.mesh != nullptr;
  }
  EXPECT_EQ(capsules, 1);
  EXPECT_EQ(meshes, 1);
  const auto& bv = vis.back();
  EXPECT_EQ(bv.segmentation_id, segmentation_id(box, -1));
  EXPECT_EQ(decode_segmentation_id(bv.segmentation_id), std::make_pair(box, -1));
  EXPECT_EQ(decode_segmentation_id(segmentation_id(arm, 2)), std::make_pair(arm, 2));
  EXPECT_EQ(decode_segmentation_id(-1), std::make_pair(-1, -1));
  EXPECT_FLOAT_EQ(bv.rgba[1], 1.0f);
  EXPECT_NEAR((bv.world_from_shape.translation() - Eigen::Vector3d(1, 0, 0.15)).norm(), 0, 1e-12);
  EXPECT_DOUBLE_EQ(bv.size.z(), 0.3);
  s.set_rgba(box, kAnyLink, Eigen::Vector4f(1, 0, 0, 1));
  EXPECT_FLOAT_EQ(s.visual_instances().back().rgba[0], 1.0f);
}
