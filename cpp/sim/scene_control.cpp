// sim::Scene: joint motors (position / velocity / torque control) and external forces.
#include "sim/scene_internal.hpp"

namespace ea::sim {

// ------------------------------------------------------------------ control
std::vector<int> Scene::resolve_joints(const SceneBody& b, const std::vector<int>& joints, const char* argument) const {
  std::vector<int> out;
  if (joints.empty()) {
    for (size_t j = 0; j < b.joints.size(); ++j) out.push_back(static_cast<int>(j));
    return out;
  }
  for (int j : joints) {
    check_joint(b, j, argument);
    out.push_back(j);
  }
  return out;
}

static void check_size(const Eigen::VectorXd& v, size_t n, const char* argument, bool optional) {
  if (optional && v.size() == 0) return;
  if (static_cast<size_t>(v.size()) != n)
    throw std::invalid_argument(std::string(argument) + ": expected " + std::to_string(n) + " values" +
                                (optional ? " or none" : "") + ", got " + std::to_string(v.size()));
  require_finite(v, argument);
}

// Optional per-joint motor settings (empty = keep): the right count of finite values, each >= 0
// (forces) or in [0, 1] (gains).
static void check_forces(const Eigen::VectorXd& v, size_t n, const char* argument) {
  check_size(v, n, argument, true);
  if (v.size()) require((v.array() >= 0).all(), argument, "expected values >= 0");
}
static void check_gains(const Eigen::VectorXd& v, size_t n, const char* argument) {
  check_size(v, n, argument, true);
  if (v.size()) require((v.array() >= 0).all() && (v.array() <= 1).all(), argument, "expected values in [0, 1]");
}

void Scene::set_joint_position_targets(int body_id, const Eigen::VectorXd& targets, const std::vector<int>& joints,
                                       const Eigen::VectorXd& max_forces, const Eigen::VectorXd& position_gains,
                                       const Eigen::VectorXd& velocity_gains, const Eigen::VectorXd& target_velocities) {
  SceneBody& b = body(body_id);
  const std::vector<int> js = resolve_joints(b, joints, "joints");
  check_size(targets, js.size(), "targets", false);
  check_forces(max_forces, js.size(), "max_forces");
  check_gains(position_gains, js.size(), "position_gains");
  check_gains(velocity_gains, js.size(), "velocity_gains");
  check_size(target_velocities, js.size(), "target_velocities", true);
  for (size_t k = 0; k < js.size(); ++k) {
    JointControl& c = b.control[js[k]];
    c.mode = ControlMode::Position;
    c.target_position = targets[k];
    c.target_velocity = target_velocities.size() ? target_velocities[k] : 0.0;
    if (max_forces.size()) c.max_force = max_forces[k];
    if (position_gains.size()) c.position_gain = position_gains[k];
    if (velocity_gains.size()) c.velocity_gain = velocity_gains[k];
    update_motor(b, js[k]);
  }
}

void Scene::set_joint_velocity_targets(int body_id, const Eigen::VectorXd& targets, const std::vector<int>& joints,
                                       const Eigen::VectorXd& max_forces, const Eigen::VectorXd& velocity_gains) {
  SceneBody& b = body(body_id);
  const std::vector<int> js = resolve_joints(b, joints, "joints");
  check_size(targets, js.size(), "targets", false);
  check_forces(max_forces, js.size(), "max_forces");
  check_gains(velocity_gains, js.size(), "velocity_gains");
  for (size_t k = 0; k < js.size(); ++k) {
    JointControl& c = b.control[js[k]];
    c.mode = ControlMode::Velocity;
    c.target_velocity = targets[k];
    if (max_forces.size()) c.max_force = max_forces[k];
    if (velocity_gains.size()) c.velocity_gain = velocity_gains[k];
    update_motor(b, js[k]);
  }
}

void Scene::set_joint_torques(int body_id, const Eigen::VectorXd& torques, const std::vector<int>& joints) {
  SceneBody& b = body(body_id);
  const std::vector<int> js = resolve_joints(b, joints, "joints");
  check_size(torques, js.size(), "torques", false);
  for (size_t k = 0; k < js.size(); ++k) {
    JointControl& c = b.control[js[k]];
    c.mode = ControlMode::Torque;
    c.torque = torques[k];
    update_motor(b, js[k]);
  }
}

void Scene::disable_joint_control(int body_id, const std::vector<int>& joints) {
  SceneBody& b = body(body_id);
  for (int j : resolve_joints(b, joints, "joints")) {
    b.control[j].mode = ControlMode::None;
    update_motor(b, j);
  }
}

const JointControl& Scene::joint_control(int body_id, int joint) const {
  const SceneBody& b = body(body_id);
  check_joint(b, joint);
  return b.control[joint];
}

Eigen::VectorXd Scene::joint_motor_forces(int body_id) const {
  const SceneBody& b = body(body_id);
  return Eigen::Map<const Eigen::VectorXd>(b.motor_force.data(), static_cast<Eigen::Index>(b.motor_force.size()));
}

void Scene::update_motor(SceneBody& b, int joint) {
  const JointControl& c = b.control[joint];
  const JointInfo& ji = b.joints[joint];
  btMultiBodyJointMotor& m = *b.motors[joint];
  const double dt = options_.time_step;
  m.setRhsClamp(ji.max_velocity > 0 ? ji.max_velocity : SIMD_INFINITY);
  switch (c.mode) {
    case ControlMode::None:
    case ControlMode::Torque:  // the motor acts as Coulomb joint friction (velocity target 0)
      m.setPositionTarget(0, 0);
      m.setVelocityTarget(0, 1);
      m.setMaxAppliedImpulse(ji.friction * dt);
      break;
    case ControlMode::Position:
      m.setPositionTarget(c.target_position, c.position_gain);
      m.setVelocityTarget(c.target_velocity, c.velocity_gain);
      m.setMaxAppliedImpulse(c.max_force * dt);
      break;
    case ControlMode::Velocity:
      m.setPositionTarget(0, 0);
      m.setVelocityTarget(c.target_velocity, c.velocity_gain);
      m.setMaxAppliedImpulse(c.max_force * dt);
      break;
  }
}

void Scene::apply_external_force(int body_id, int link, const Eigen::Vector3d& force, const Eigen::Vector3d& position) {
  SceneBody& b = body(body_id);
  check_link(b, link);
  require(force.allFinite(), "force", "expected finite values");
  require(position.allFinite(), "position", "expected finite values");
  b.pending.push_back(detail::PendingForce{link, force, position});
}

void Scene::apply_controls() {
  for (auto& [id, bp] : bodies_) {
    SceneBody& b = *bp;
    btMultiBody& mb = *b.mb;
    for (size_t j = 0; j < b.joints.size(); ++j) {
      const int link = b.joint_bullet[j];
      const JointControl& c = b.control[j];
      if (c.mode == ControlMode::Torque) mb.addJointTorque(link, c.torque);
      if (b.joints[j].damping > 0) mb.addJointTorque(link, -b.joints[j].damping * mb.getJointVel(link));
    }
    if (b.pending.empty()) continue;
    const std::vector<btTransform> com = com_transforms(mb);
    for (const auto& f : b.pending) {
      const int bullet = b.links[f.link + 1].bullet;
      const Eigen::Vector3d arm = f.position - eig(com[bullet + 1].getOrigin());
      const btVector3 torque = bt(Eigen::Vector3d(arm.cross(f.force)));
      if (bullet < 0) {
        mb.addBaseForce(bt(f.force));
        mb.addBaseTorque(torque);
      } else {
        mb.addLinkForce(bullet, bt(f.force));
        mb.addLinkTorque(bullet, torque);
      }
    }
  }
}

}  // namespace ea::sim
