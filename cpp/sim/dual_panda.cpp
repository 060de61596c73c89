#include "sim/dual_panda.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <stdexcept>

namespace ea::sim {

namespace {
// Finger travel used for g = 1 (m per finger): 0.1 mm inside the 0.04 m joint limit, so that the limit
// constraint stays inactive while the gripper is open (it would add solver rows every step).
constexpr double kFingerTravel = 0.04 - 1e-4;
const char* kArmJoints[7] = {"panda_joint1", "panda_joint2", "panda_joint3", "panda_joint4",
                             "panda_joint5", "panda_joint6", "panda_joint7"};
}  // namespace

ContactParams DualPandaOptions::default_finger_contact() {
  ContactParams p;
  p.lateral_friction = 1.0;
  p.spinning_friction = 0.1;
  p.contact_stiffness = 3e4;
  p.contact_damping = 1e3;
  p.friction_anchor = true;
  return p;
}

kinematics::IkOptions ExecutorOptions::default_ik() {
  kinematics::IkOptions o;
  o.position_tolerance = 1e-4;
  o.orientation_tolerance = 1e-3;
  o.max_iterations = 300;
  o.num_restarts = 8;
  return o;
}

// ------------------------------------------------------------------ Arm
Eigen::Matrix<double, 7, 1> Arm::joint_positions() const {
  const Eigen::VectorXd q = owner_->scene().joint_positions(body_id_);
  Eigen::Matrix<double, 7, 1> out;
  for (int i = 0; i < 7; ++i) out[i] = q[arm_joints_[i]];
  return out;
}

Eigen::Matrix<double, 7, 1> Arm::joint_velocities() const {
  const Eigen::VectorXd qd = owner_->scene().joint_velocities(body_id_);
  Eigen::Matrix<double, 7, 1> out;
  for (int i = 0; i < 7; ++i) out[i] = qd[arm_joints_[i]];
  return out;
}

void Arm::set_joint_positions(const Eigen::Matrix<double, 7, 1>& q) {
  require_finite(q, "q");
  Scene& s = owner_->scene();
  Eigen::VectorXd all = s.joint_positions(body_id_);
  for (int i = 0; i < 7; ++i) all[arm_joints_[i]] = q[i];
  s.set_joint_positions(body_id_, all);
  set_joint_targets(q);
  set_gripper(gripper_command_);  // teleporting reset the finger targets to their current positions
}

void Arm::set_joint_targets(const Eigen::Matrix<double, 7, 1>& q, const Eigen::Matrix<double, 7, 1>& qd) {
  require_finite(q, "q");
  require_finite(qd, "qd");
  const std::vector<int> joints(arm_joints_.begin(), arm_joints_.end());
  owner_->scene().set_joint_position_targets(body_id_, q, joints, Eigen::VectorXd(), Eigen::VectorXd(), Eigen::VectorXd(), qd);
}

Eigen::Matrix<double, 7, 1> Arm::joint_targets() const {
  Eigen::Matrix<double, 7, 1> out;
  for (int i = 0; i < 7; ++i) out[i] = owner_->scene().joint_control(body_id_, arm_joints_[i]).target_position;
  return out;
}

Eigen::Isometry3d Arm::tcp_pose() const { return owner_->scene().link_pose(body_id_, tcp_link_); }

Eigen::Matrix<double, 8, 1> Arm::keypose() const {
  const Eigen::Isometry3d t = tcp_pose();
  Eigen::Matrix<double, 8, 1> k;
  k << t.translation(), pose_quaternion(t), std::clamp(gripper_opening() / (2 * kFingerTravel), 0.0, 1.0);
  return k;
}

double Arm::gripper_opening() const {
  const Eigen::VectorXd q = owner_->scene().joint_positions(body_id_);
  return q[finger_joints_[0]] + q[finger_joints_[1]];
}

void Arm::set_gripper(double g) {
  require(std::isfinite(g) && g >= 0 && g <= 1, "g", "expected an opening fraction in [0, 1]");
  gripper_command_ = g;
  const DualPandaOptions& o = owner_->options();
  const std::vector<int> joints(finger_joints_.begin(), finger_joints_.end());
  owner_->scene().set_joint_position_targets(body_id_, Eigen::Vector2d::Constant(g * kFingerTravel), joints,
                                             Eigen::Vector2d::Constant(o.gripper_force),
                                             Eigen::Vector2d::Constant(o.gripper_position_gain),
                                             Eigen::Vector2d::Constant(1.0));
  if (g >= 0.5 && assist_constraint_ >= 0) update_assist();
}

void Arm::reset_gripper(double g) {
  require(std::isfinite(g) && g >= 0 && g <= 1, "g", "expected an opening fraction in [0, 1]");
  Scene& s = owner_->scene();
  Eigen::VectorXd q = s.joint_positions(body_id_);
  q[finger_joints_[0]] = q[finger_joints_[1]] = g * kFingerTravel;
  s.set_joint_positions(body_id_, q);
  set_gripper(g);
}

std::vector<int> Arm::finger_contacts() const {
  std::vector<int> out;
  for (int f : finger_links_)
    for (const ContactPoint& c : owner_->scene().contacts(body_id_, kAnyBody, f, kAnyLink, 0.001))
      if (std::find(out.begin(), out.end(), c.body_b) == out.end()) out.push_back(c.body_b);
  std::sort(out.begin(), out.end());
  return out;
}

int Arm::held_object(double min_force) const {
  std::map<int, double> force[2];
  for (int k = 0; k < 2; ++k)
    for (const ContactPoint& c : owner_->scene().contacts(body_id_, kAnyBody, finger_links_[k], kAnyLink, 0.001)) {
      if (owner_->is_arm_body(c.body_b) || c.body_b == owner_->table_id()) continue;
      force[k][c.body_b] += c.normal_force;
    }
  int best = -1;
  double best_force = 0;
  for (const auto& [body, f0] : force[0]) {
    const auto it = force[1].find(body);
    if (it == force[1].end() || f0 <= min_force || it->second <= min_force) continue;
    if (f0 + it->second > best_force) best = body, best_force = f0 + it->second;
  }
  return best;
}

void Arm::set_grasp_assist(bool enabled) {
  grasp_assist_ = enabled;
  update_assist();
}

void Arm::update_assist() {
  Scene& s = owner_->scene();
  const bool want = grasp_assist_ && gripper_command_ < 0.5;
  if (!want) {
    if (assist_constraint_ >= 0 && s.has_constraint(assist_constraint_)) s.remove_constraint(assist_constraint_);
    assist_constraint_ = assist_object_ = -1;
    return;
  }
  if (assist_constraint_ >= 0) return;
  const int obj = held_object(0.5);
  if (obj < 0) return;
  assist_constraint_ = s.add_fixed_constraint(body_id_, hand_link_, obj, -1, 500.0);
  assist_object_ = obj;
}

// ------------------------------------------------------------------ DualPandaScene
DualPandaScene::DualPandaScene(const DualPandaOptions& options) : options_(options), scene_(options.scene) {
  if (options_.urdf_path.empty()) options_.urdf_path = std::string(EA_SOURCE_DIR) + "/scenes/robots/panda.urdf";
  require(options_.table_size.allFinite() && (options_.table_size.array() > 0).all(), "table_size",
          "expected 3 positive extents (m)");
  require(options_.table_center_xy.allFinite(), "table_center_xy", "expected finite values");
  require(std::isfinite(options_.gripper_force) && options_.gripper_force > 0, "gripper_force", "expected > 0 N");
  require(options_.arm_position_gain > 0 && options_.arm_position_gain <= 1, "arm_position_gain", "expected (0, 1]");
  require(options_.arm_velocity_gain >= 0 && options_.arm_velocity_gain <= 1, "arm_velocity_gain", "expected [0, 1]");
  require(options_.gripper_position_gain > 0 && options_.gripper_position_gain <= 1, "gripper_position_gain",
          "expected (0, 1]");
  require_finite(options_.home, "home");
  if (options_.with_table) {
    ObjectOptions t;
    t.mass = 0;
    t.rgba = Eigen::Vector4f(0.62f, 0.5f, 0.38f, 1.0f);
    t.contact = options_.table_contact;
    t.name = "table";
    table_id_ = scene_.add_box(options_.table_size,
                               Eigen::Vector3d(options_.table_center_xy.x(), options_.table_center_xy.y(),
                                               -0.5 * options_.table_size.z()),
                               Eigen::Vector4d(0, 0, 0, 1), t);
  }
  const RobotModel panda = parse_urdf_file(options_.urdf_path);
  for (int i = 0; i < 2; ++i) {
    const std::string name = i == 0 ? "left" : "right";
    const Eigen::Isometry3d base = kinematics::dual_arm_base_pose(name);
    const int id = scene_.add_model(panda, base.translation(), pose_quaternion(base), true, false, "panda_" + name);
    arms_[i].body_id_ = id;
    setup_arm(arms_[i], name);
  }
  reset_home();
}

void DualPandaScene::setup_arm(Arm& arm, const std::string& name) {
  arm.owner_ = this;
  arm.name_ = name;
  const int b = arm.body_id_;
  // The IK chain reads the same parsed URDF model the arm's multibody was built from.
  arm.chain_ = std::make_shared<kinematics::Chain>(
      kinematics::Chain::from_model(scene_.model(b), "panda_link0", "panda_grasptarget"));
  arm.chain_->set_base_pose(kinematics::dual_arm_base_pose(name));
  for (int i = 0; i < 7; ++i) arm.arm_joints_[i] = scene_.joint_index(b, kArmJoints[i]);
  arm.finger_joints_ = {scene_.joint_index(b, "panda_finger_joint1"), scene_.joint_index(b, "panda_finger_joint2")};
  arm.hand_link_ = scene_.link_index(b, "panda_hand");
  arm.finger_links_ = {scene_.link_index(b, "panda_leftfinger"), scene_.link_index(b, "panda_rightfinger")};
  arm.tcp_link_ = scene_.link_index(b, "panda_grasptarget");
  for (int f : arm.finger_links_) scene_.set_contact_params(b, f, options_.finger_contact);
  // Symmetric fingers: the URDF's mimic joint becomes a gear in the scene; add one if it has none.
  const RobotModel& m = scene_.model(b);
  if (m.links[arm.finger_links_[1] + 1].mimic_joint.empty())
    scene_.add_gear_constraint(b, arm.finger_joints_[0], arm.finger_joints_[1], -1.0, 0.0, 10 * options_.gripper_force);
  Eigen::VectorXd forces(7), kp(7), kd(7);
  for (int i = 0; i < 7; ++i) {
    const double effort = scene_.joint_info(b, arm.arm_joints_[i]).max_force;
    forces[i] = effort > 0 ? effort : 87.0;
  }
  kp.setConstant(options_.arm_position_gain);
  kd.setConstant(options_.arm_velocity_gain);
  scene_.set_joint_position_targets(b, options_.home, std::vector<int>(arm.arm_joints_.begin(), arm.arm_joints_.end()),
                                    forces, kp, kd);
  arm.grasp_assist_ = options_.grasp_assist;
  arm.set_gripper(1.0);
}

Arm& DualPandaScene::arm(const std::string& name) {
  if (name == "left") return arms_[0];
  if (name == "right") return arms_[1];
  throw std::invalid_argument("arm: expected 'left' or 'right', got '" + name + "'");
}

const Arm& DualPandaScene::arm(const std::string& name) const { return const_cast<DualPandaScene*>(this)->arm(name); }

bool DualPandaScene::is_arm_body(int body_id) const {
  return body_id == arms_[0].body_id_ || body_id == arms_[1].body_id_;
}

void DualPandaScene::reset_home() {
  for (Arm& a : arms_) {
    a.set_gripper(1.0);
    Eigen::VectorXd q = scene_.joint_positions(a.body_id_);
    for (int i = 0; i < 7; ++i) q[a.arm_joints_[i]] = options_.home[i];
    q[a.finger_joints_[0]] = q[a.finger_joints_[1]] = kFingerTravel;
    scene_.set_joint_positions(a.body_id_, q);
    a.set_joint_targets(options_.home);
    a.set_gripper(1.0);
  }
}

void DualPandaScene::step(int num_steps) {
  require(num_steps >= 0, "num_steps", "expected >= 0");
  for (int s = 0; s < num_steps; ++s) {
    scene_.step();
    for (Arm& a : arms_)
      if (a.grasp_assist_ || a.assist_constraint_ >= 0) a.update_assist();
  }
}

std::vector<ContactPoint> DualPandaScene::arm_arm_contacts(double max_distance) const {
  return scene_.contacts(arms_[0].body_id_, arms_[1].body_id_, kAnyLink, kAnyLink, max_distance);
}

DualPandaSnapshot DualPandaScene::snapshot() {
  DualPandaSnapshot s;
  s.scene = scene_.snapshot();
  for (int i = 0; i < 2; ++i) {
    s.gripper_command[i] = arms_[i].gripper_command_;
    s.grasp_assist[i] = arms_[i].grasp_assist_;
    s.assist_constraint[i] = arms_[i].assist_constraint_;
    s.assist_object[i] = arms_[i].assist_object_;
  }
  return s;
}

void DualPandaScene::restore(const DualPandaSnapshot& s) {
  scene_.restore(s.scene);
  for (int i = 0; i < 2; ++i) {
    arms_[i].gripper_command_ = s.gripper_command[i];
    arms_[i].grasp_assist_ = s.grasp_assist[i];
    arms_[i].assist_constraint_ = s.assist_constraint[i];
    arms_[i].assist_object_ = s.assist_object[i];
  }
}

// ------------------------------------------------------------------ keypose executor
namespace {

double rotation_angle(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle();
}

// Minimum-jerk time scaling: s(tau), ds/dtau; peak ds/dtau = 15/8.
double min_jerk(double tau) { return tau * tau * tau * (10 + tau * (-15 + 6 * tau)); }
double min_jerk_rate(double tau) { return 30 * tau * tau * (1 + tau * (-2 + tau)); }
constexpr double kMinJerkPeak = 1.875;

struct ArmPlan {
  bool failed = false;                                     // IK failed: hold still
  std::vector<Eigen::Matrix<double, 7, 1>> waypoints;      // q at path parameter knots[k]
  std::vector<double> knots;                               // increasing, 0 .. 1 (empty: uniform k / (n - 1))
  Eigen::Isometry3d target = Eigen::Isometry3d::Identity();
  double g = 1.0;
  int held = -1;
  double peak_force = 0.0;  // max contact force on the arm (not with its held object) during the motion
};

// q(s) and dq/ds along a piecewise-linear joint path (waypoint k at knots[k], or k / n without knots).
void sample_path(const std::vector<Eigen::Matrix<double, 7, 1>>& w, const std::vector<double>& knots, double s,
                 Eigen::Matrix<double, 7, 1>& q, Eigen::Matrix<double, 7, 1>& dq_ds) {
  const int n = static_cast<int>(w.size()) - 1;
  if (n <= 0) {
    q = w.front();
    dq_ds.setZero();
    return;
  }
  s = std::clamp(s, 0.0, 1.0);
  if (knots.empty()) {
    const double x = s * n;
    const int k = std::min(static_cast<int>(std::floor(x)), n - 1);
    const double f = x - k;
    q = w[k] + f * (w[k + 1] - w[k]);
    dq_ds = n * (w[k + 1] - w[k]);
    return;
  }
  const int k = std::clamp(static_cast<int>(std::upper_bound(knots.begin(), knots.end(), s) - knots.begin()) - 1, 0,
                           n - 1);
  const double width = knots[k + 1] - knots[k];
  if (width <= 0) {  // a waypoint interval without motion
    q = w[k + 1];
    dq_ds.setZero();
    return;
  }
  const double f = std::clamp((s - knots[k]) / width, 0.0, 1.0);
  q = w[k] + f * (w[k + 1] - w[k]);
  dq_ds = (w[k + 1] - w[k]) / width;
}

}  // namespace

ExecutionReport DualPandaScene::execute_keyposes(const Eigen::Ref<const RowMatrixXd>& keyposes,
                                                 const ExecutorOptions& opt) {
  require_shape(keyposes, -1, 16, "keyposes");
  require(keyposes.rows() >= 1, "keyposes", "expected at least one keypose row");
  require_finite(keyposes, "keyposes");
  for (Eigen::Index r = 0; r < keyposes.rows(); ++r)
    for (int a = 0; a < 2; ++a) {
      require(keyposes.block(r, 8 * a + 3, 1, 4).norm() > 1e-6, "keyposes",
              "row " + std::to_string(r) + ": zero quaternion for the " + (a ? "right" : "left") + " arm");
      const double g = keyposes(r, 8 * a + 7);
      require(g >= 0 && g <= 1, "keyposes", "row " + std::to_string(r) + ": gripper value outside [0, 1]");
    }
  require(opt.velocity_scale > 0 && opt.velocity_scale <= 1, "velocity_scale", "expected (0, 1]");
  require(opt.min_segment_time >= 0 && std::isfinite(opt.min_segment_time), "min_segment_time", "expected >= 0 s");
  require(opt.settle_timeout >= 0 && std::isfinite(opt.settle_timeout), "settle_timeout", "expected >= 0 s");
  require(opt.gripper_timeout >= 0 && std::isfinite(opt.gripper_timeout), "gripper_timeout", "expected >= 0 s");
  require(opt.stall_time >= 0 && std::isfinite(opt.stall_time), "stall_time", "expected >= 0 s");
  require(opt.rest_speed > 0 && std::isfinite(opt.rest_speed), "rest_speed", "expected > 0 m/s");
  require(opt.cartesian_step > 0 && std::isfinite(opt.cartesian_step), "cartesian_step", "expected > 0 m");
  require(opt.position_tolerance > 0 && opt.orientation_tolerance > 0, "position_tolerance",
          "tolerances must be positive");
  require(opt.record_every >= 0, "record_every", "expected >= 0");

  const double dt = scene_.time_step();
  const double t_start = scene_.time();
  ExecutionReport report;
  bool contact_prev = false;
  std::array<ArmPlan, 2> plans;
  std::vector<Eigen::Matrix<double, 1, 17>> samples;
  auto record = [&]() {
    Eigen::Matrix<double, 1, 17> row;
    row << scene_.time() - t_start, arms_[0].keypose().transpose(), arms_[1].keypose().transpose();
    samples.push_back(row);
    if (opt.on_record) opt.on_record(row(0));
  };
  if (opt.record_every > 0) record();

  // One simulation step with bookkeeping of contacts.
  auto tick = [&]() {
    step();
    ++report.steps;
    double arm_arm = -1.0;
    for (int i = 0; i < 2; ++i) {
      const int body = arms_[i].body_id_;
      for (const ContactPoint& c : scene_.contacts(body, kAnyBody, kAnyLink, kAnyLink, 0.0)) {
        if (c.body_b == plans[i].held) continue;
        report.peak_contact_force = std::max(report.peak_contact_force, c.normal_force);
        plans[i].peak_force = std::max(plans[i].peak_force, c.normal_force);
        if (i == 0 && c.body_b == arms_[1].body_id_) arm_arm = std::max(arm_arm, c.normal_force);
      }
    }
    const bool contact = arm_arm >= 0;
    if (contact) {
      ++report.arm_arm_contact_steps;
      if (!contact_prev) ++report.arm_arm_contact_events;
      if (report.first_arm_arm_contact_time < 0) report.first_arm_arm_contact_time = scene_.time() - t_start;
      report.peak_arm_arm_force = std::max(report.peak_arm_arm_force, arm_arm);
    }
    contact_prev = contact;
    if (opt.record_every > 0 && report.steps % opt.record_every == 0) record();
  };

  // Bodies other than the arms and the table that can move (free bodies, articulated objects).
  std::vector<int> movable_others;
  for (int id : scene_.body_ids()) {
    if (is_arm_body(id) || id == table_id_) continue;
    if (!scene_.is_fixed_base(id) || scene_.joint_velocities(id).size() > 0) movable_others.push_back(id);
  }
  std::array<bool, 2> all_reached{{true, true}};
  for (Eigen::Index r = 0; r < keyposes.rows(); ++r) {
    SegmentReport seg;
    const double seg_t0 = scene_.time();
    const std::int64_t seg_steps0 = report.steps;
    // ---- plan (IK) for each arm
    for (int i = 0; i < 2; ++i) {
      Arm& arm = arms_[i];
      ArmPlan& p = plans[i];
      p = ArmPlan();
      const auto row = keyposes.row(r);
      const Eigen::Vector4d qxyzw = row.segment<4>(8 * i + 3).transpose();
      p.target = make_pose(row.segment<3>(8 * i).transpose(), qxyzw, "keyposes");
      p.g = row(8 * i + 7);
      p.held = arm.held_object();
      kinematics::IkOptions ik = opt.ik;
      if (ik.rest_pose.size() == 0) ik.rest_pose = options_.home;
      const Eigen::Matrix<double, 7, 1> q0 = arm.joint_positions();
      p.waypoints.push_back(q0);
      if (!opt.cartesian) {
        const kinematics::IkResult res = arm.chain().ik(p.target, q0, ik);
        if (!res.converged) {
          p.failed = true;
        } else {
          p.waypoints.push_back(res.q);
        }
      } else {
        const Eigen::Isometry3d start = arm.chain().forward(q0);
        const double dist = (p.target.translation() - start.translation()).norm();
        const double angle = rotation_angle(p.target.linear(), start.linear());
        const int n = std::max(1, static_cast<int>(std::ceil(std::max(dist / opt.cartesian_step, angle / 0.05))));
        const Eigen::Quaterniond qa(start.linear()), qb(p.target.linear());
        Eigen::Matrix<double, 7, 1> q = q0;
        for (int k = 1; k <= n && !p.failed; ++k) {
          const double s = static_cast<double>(k) / n;
          Eigen::Isometry3d w = Eigen::Isometry3d::Identity();
          w.translation() = start.translation() + s * (p.target.translation() - start.translation());
          w.linear() = qa.slerp(s, qb).toRotationMatrix();
          const kinematics::IkResult res = arm.chain().ik(w, q, ik);
          if (!res.converged) {
            p.failed = true;
          } else {
            q = res.q;
            p.waypoints.push_back(q);
          }
        }
        if (p.failed) p.waypoints.resize(1);
      }
      seg.arms[i].q_goal = p.waypoints.back();
    }
    // ---- synchronised duration: the slower arm sets it
    double duration = opt.min_segment_time;
    for (int i = 0; i < 2; ++i) {
      ArmPlan& p = plans[i];
      const int n = static_cast<int>(p.waypoints.size()) - 1;
      // time of each waypoint interval at the velocity limits (its fastest joint at v)
      std::vector<double> interval(static_cast<size_t>(std::max(n, 0)), 0.0);
      for (int k = 0; k < n; ++k)
        for (int j = 0; j < 7; ++j) {
          const double vmax = scene_.joint_info(arms_[i].body_id_, arms_[i].arm_joints_[j]).max_velocity;
          const double v = (vmax > 0 ? vmax : 2.0) * opt.velocity_scale;
          interval[k] = std::max(interval[k], std::abs(p.waypoints[k + 1][j] - p.waypoints[k][j]) / v);
        }
      double total = 0;
      for (double t : interval) total += t;
      if (opt.uniform_path_timing || n <= 1 || total <= 0) {
        // (evaluated as before the per-interval timing, so that the reference stays bit-identical)
        for (int k = 0; k < n; ++k)
          for (int j = 0; j < 7; ++j) {
            const double vmax = scene_.joint_info(arms_[i].body_id_, arms_[i].arm_joints_[j]).max_velocity;
            const double v = (vmax > 0 ? vmax : 2.0) * opt.velocity_scale;
            duration = std::max(duration, kMinJerkPeak * n * std::abs(p.waypoints[k + 1][j] - p.waypoints[k][j]) / v);
          }
      } else {
        // path parameter = fraction of the time at the limits: the minimum-jerk peak rate 1.875 / T
        // of that parameter keeps every joint within v
        p.knots.assign(1, 0.0);
        double cum = 0;
        for (double t : interval) p.knots.push_back((cum += t) / total);
        p.knots.back() = 1.0;
        duration = std::max(duration, kMinJerkPeak * total);
      }
    }
    // ---- move
    const int move_steps = static_cast<int>(std::ceil(duration / dt - 1e-9));
    for (int s = 1; s <= move_steps; ++s) {
      const double tau = std::min(1.0, s * dt / duration);
      const double sigma = min_jerk(tau), rate = min_jerk_rate(tau) / duration;
      for (int i = 0; i < 2; ++i) {
        Eigen::Matrix<double, 7, 1> q, dq;
        sample_path(plans[i].waypoints, plans[i].knots, sigma, q, dq);
        arms_[i].set_joint_targets(q, dq * rate);
      }
      tick();
    }
    seg.move_steps = move_steps;
    // ---- settle at the goal
    for (int i = 0; i < 2; ++i) arms_[i].set_joint_targets(plans[i].waypoints.back());
    const int settle_max = static_cast<int>(std::ceil(opt.settle_timeout / dt));
    auto settled = [&](int i) {
      const Eigen::Matrix<double, 7, 1> e = arms_[i].joint_positions() - plans[i].waypoints.back();
      return arms_[i].joint_velocities().cwiseAbs().maxCoeff() < opt.settle_velocity &&
             e.cwiseAbs().maxCoeff() < opt.joint_tolerance;
    };
    // Everything at rest: the arms stopped (short of the goal) and no other body moves.
    auto at_rest = [&]() {
      for (const Arm& a : arms_)
        if (a.joint_velocities().cwiseAbs().maxCoeff() >= opt.settle_velocity) return false;
      for (int id : movable_others) {
        if (!scene_.is_fixed_base(id) && scene_.base_velocity(id).cwiseAbs().maxCoeff() >= opt.rest_speed) return false;
        const Eigen::VectorXd qd = scene_.joint_velocities(id);
        if (qd.size() > 0 && qd.cwiseAbs().maxCoeff() >= opt.rest_speed) return false;
      }
      return true;
    };
    const int stall_steps = opt.stall_time > 0 ? std::max(1, static_cast<int>(std::ceil(opt.stall_time / dt - 1e-9))) : 0;
    int still = 0;
    for (int s = 0; s < settle_max && !(settled(0) && settled(1)); ++s) {
      if (stall_steps > 0) {
        still = at_rest() ? still + 1 : 0;
        if (still >= stall_steps) {
          seg.stalled = true;
          break;
        }
      }
      tick();
      ++seg.settle_steps;
    }
    // ---- evaluate
    for (int i = 0; i < 2; ++i) {
      ArmSegmentResult& res = seg.arms[i];
      const Eigen::Isometry3d tcp = arms_[i].tcp_pose();
      res.position_error = (tcp.translation() - plans[i].target.translation()).norm();
      res.orientation_error = rotation_angle(tcp.linear(), plans[i].target.linear());
      if (plans[i].failed) {
        res.status = "ik_failed";
      } else if (res.position_error <= opt.position_tolerance && res.orientation_error <= opt.orientation_tolerance) {
        res.reached = true;
        res.status = "reached";
      } else {
        res.status = plans[i].peak_force >= opt.blocked_force ? "blocked" : "timeout";
      }
    }
    // ---- gripper actions at the end of the segment
    bool gripper_moves = false;
    for (int i = 0; i < 2; ++i) {
      if (plans[i].failed) continue;
      if (std::abs(plans[i].g - arms_[i].gripper_command()) > 1e-9) {
        arms_[i].set_gripper(plans[i].g);
        gripper_moves = true;
      }
    }
    if (gripper_moves) {
      const int max_steps = static_cast<int>(std::ceil(opt.gripper_timeout / dt));
      const int min_steps = std::min(max_steps, 12);
      int calm = 0;
      for (int s = 0; s < max_steps; ++s) {
        tick();
        ++seg.gripper_steps;
        double v = 0;
        for (const Arm& a : arms_) {
          const Eigen::VectorXd qd = scene_.joint_velocities(a.body_id_);
          v = std::max({v, std::abs(qd[a.finger_joints_[0]]), std::abs(qd[a.finger_joints_[1]])});
        }
        calm = v < opt.gripper_settle_velocity ? calm + 1 : 0;
        if (s + 1 >= min_steps && calm >= 5) break;
      }
    }
    seg.duration = scene_.time() - seg_t0;
    seg.steps = report.steps - seg_steps0;
    for (int i = 0; i < 2; ++i) {
      if (!seg.arms[i].reached && all_reached[i]) report.status[i] = seg.arms[i].status;
      all_reached[i] = all_reached[i] && seg.arms[i].reached;
    }
    const bool both = seg.arms[0].reached && seg.arms[1].reached;
    report.segments.push_back(seg);
    if (both) ++report.keyposes_completed;
    if (!both && opt.stop_on_failure) break;
  }
  for (int i = 0; i < 2; ++i) {
    report.reached[i] = all_reached[i] && static_cast<Eigen::Index>(report.segments.size()) == keyposes.rows();
    if (report.reached[i]) report.status[i] = "reached";
    else if (report.status[i] == "not_run" || report.status[i].empty()) report.status[i] = "not_run";
  }
  report.duration = scene_.time() - t_start;
  report.trajectory.resize(static_cast<Eigen::Index>(samples.size()), 17);
  for (size_t k = 0; k < samples.size(); ++k) report.trajectory.row(static_cast<Eigen::Index>(k)) = samples[k];
  return report;
}

}  // namespace ea::sim
