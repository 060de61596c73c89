// sim::Scene: link and joint queries, joint and base state, link poses.
#include "sim/scene_internal.hpp"

namespace ea::sim {

// ------------------------------------------------------------------ links and joints
int Scene::num_links(int body_id) const { return static_cast<int>(body(body_id).links.size()) - 1; }

const std::string& Scene::link_name(int body_id, int link) const {
  const SceneBody& b = body(body_id);
  check_link(b, link);
  return b.model->links[link + 1].name;
}

int Scene::link_index(int body_id, const std::string& link_name) const {
  const SceneBody& b = body(body_id);
  const int i = b.model->find_link(link_name);
  if (i < 0) throw std::invalid_argument("link_name: body '" + b.name + "' has no link '" + link_name + "'");
  return i - 1;
}

int Scene::num_joints(int body_id) const { return static_cast<int>(body(body_id).joints.size()); }

const JointInfo& Scene::joint_info(int body_id, int joint) const {
  const SceneBody& b = body(body_id);
  check_joint(b, joint);
  return b.joints[joint];
}

int Scene::joint_index(int body_id, const std::string& joint_name) const {
  const SceneBody& b = body(body_id);
  for (size_t j = 0; j < b.joints.size(); ++j)
    if (b.joints[j].name == joint_name) return static_cast<int>(j);
  throw std::invalid_argument("joint_name: body '" + b.name + "' has no movable joint '" + joint_name + "'");
}

Eigen::VectorXd Scene::joint_positions(int body_id) const {
  const SceneBody& b = body(body_id);
  Eigen::VectorXd q(b.joints.size());
  for (size_t j = 0; j < b.joints.size(); ++j) q[j] = b.mb->getJointPos(b.joint_bullet[j]);
  return q;
}

Eigen::VectorXd Scene::joint_velocities(int body_id) const {
  const SceneBody& b = body(body_id);
  Eigen::VectorXd qd(b.joints.size());
  for (size_t j = 0; j < b.joints.size(); ++j) qd[j] = b.mb->getJointVel(b.joint_bullet[j]);
  return qd;
}

void Scene::set_joint_positions(int body_id, const Eigen::VectorXd& positions, const Eigen::VectorXd& velocities) {
  SceneBody& b = body(body_id);
  const Eigen::Index n = static_cast<Eigen::Index>(b.joints.size());
  require(positions.size() == n, "positions", "expected " + std::to_string(n) + " values, got " + std::to_string(positions.size()));
  require_finite(positions, "positions");
  require(velocities.size() == 0 || velocities.size() == n, "velocities",
          "expected " + std::to_string(n) + " values or none, got " + std::to_string(velocities.size()));
  if (velocities.size()) require_finite(velocities, "velocities");
  for (Eigen::Index j = 0; j < n; ++j) {
    b.mb->setJointPos(b.joint_bullet[j], positions[j]);
    b.mb->setJointVel(b.joint_bullet[j], velocities.size() ? velocities[j] : 0.0);
    JointControl& c = b.control[j];
    if (c.mode == ControlMode::Position) {
      c.target_position = positions[j];
      c.target_velocity = 0.0;
      update_motor(b, static_cast<int>(j));
    }
  }
  sync_colliders(b);
}

Eigen::Isometry3d Scene::base_pose(int body_id) const {
  const SceneBody& b = body(body_id);
  return eig(b.mb->getBaseWorldTransform()) * b.links[0].com_from_link;
}

void Scene::set_base_pose(int body_id, const Eigen::Vector3d& position, const Eigen::Vector4d& orientation) {
  SceneBody& b = body(body_id);
  const Eigen::Isometry3d pose = make_pose(position, orientation);
  b.mb->setBaseWorldTransform(bt(Eigen::Isometry3d(pose * b.groups[0].link_from_com)));
  sync_colliders(b);
}

Eigen::Matrix<double, 6, 1> Scene::base_velocity(int body_id) const {
  const SceneBody& b = body(body_id);
  Eigen::Matrix<double, 6, 1> v;
  v << eig(b.mb->getBaseVel()), eig(b.mb->getBaseOmega());
  return v;
}

void Scene::set_base_velocity(int body_id, const Eigen::Vector3d& linear, const Eigen::Vector3d& angular) {
  SceneBody& b = body(body_id);
  require(linear.allFinite(), "linear", "expected finite values");
  require(angular.allFinite(), "angular", "expected finite values");
  if (b.fixed_base) throw std::invalid_argument("body_id: body '" + b.name + "' has a fixed base");
  b.mb->setBaseVel(bt(linear));
  b.mb->setBaseOmega(bt(angular));
}

Eigen::Isometry3d Scene::link_pose(int body_id, int link) const {
  const SceneBody& b = body(body_id);
  check_link(b, link);
  if (link == -1) return base_pose(body_id);
  const btMultiBody& mb = *b.mb;
  // Walk up only the chain of the link's Bullet link.
  std::vector<int> chain;
  for (int i = b.links[link + 1].bullet; i >= 0; i = mb.getParent(i)) chain.push_back(i);
  btQuaternion w2l = mb.getWorldToBaseRot();
  btVector3 origin = mb.getBasePos();
  for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
    w2l = mb.getParentToLocalRot(*it) * w2l;
    origin = origin + quatRotate(w2l.inverse(), mb.getRVector(*it));
  }
  return eig(btTransform(w2l.inverse(), origin)) * b.links[link + 1].com_from_link;
}

std::vector<Eigen::Isometry3d> Scene::link_poses(int body_id) const {
  const SceneBody& b = body(body_id);
  const std::vector<btTransform> com = com_transforms(*b.mb);
  std::vector<Eigen::Isometry3d> out(b.links.size());
  for (size_t i = 0; i < b.links.size(); ++i) out[i] = eig(com[b.links[i].bullet + 1]) * b.links[i].com_from_link;
  return out;
}

Eigen::Vector3d Scene::link_com(int body_id, int link) const {
  const SceneBody& b = body(body_id);
  check_link(b, link);
  const LinkModel& l = b.model->links[link + 1];
  return link_pose(body_id, link) * (l.has_inertial ? Eigen::Vector3d(l.inertial_origin.translation()) : Eigen::Vector3d::Zero());
}

}  // namespace ea::sim
