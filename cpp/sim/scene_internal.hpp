#pragma once
/// Internal state of sim::Scene, shared by the cpp/sim/scene_*.cpp files (not a public header):
/// per-body Bullet objects, user constraints, the Bullet world, and small Eigen <-> Bullet helpers.
/// Units and conventions as in sim/scene.hpp.
#include <btBulletDynamicsCommon.h>
#include <BulletCollision/BroadphaseCollision/btDbvtBroadphase.h>
#include <BulletCollision/CollisionShapes/btConvexHullShape.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyFixedConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyGearConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "common/types.hpp"
#include "sim/scene.hpp"

namespace ea::sim {

inline constexpr double kMinLinkMass = 1e-3;     // kg, links without <inertial>
inline constexpr double kMinInertia = 1e-7;      // kg m², floor of principal moments
inline constexpr int kMaxLinks = 1022;           // segmentation ids reserve 1024 per body

inline btVector3 bt(const Eigen::Vector3d& v) { return btVector3(v.x(), v.y(), v.z()); }
inline Eigen::Vector3d eig(const btVector3& v) { return Eigen::Vector3d(v.x(), v.y(), v.z()); }
inline btQuaternion bt_quat(const Eigen::Matrix3d& m) {
  Eigen::Quaterniond q(m);
  q.normalize();
  return btQuaternion(q.x(), q.y(), q.z(), q.w());
}
inline btTransform bt(const Eigen::Isometry3d& t) { return btTransform(bt_quat(t.linear()), bt(Eigen::Vector3d(t.translation()))); }
inline Eigen::Isometry3d eig(const btTransform& t) {
  const btQuaternion q = t.getRotation();
  Eigen::Isometry3d out = Eigen::Isometry3d::Identity();
  out.linear() = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized().toRotationMatrix();
  out.translation() = eig(t.getOrigin());
  return out;
}

inline bool is_identity(const Eigen::Isometry3d& t) {
  return (t.linear() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-12 && t.translation().norm() < 1e-12;
}

// ------------------------------------------------------------------ internal state
namespace detail {

// One URDF link. Links on fixed joints are merged into their parent's Bullet link (a rigid group).
struct SceneLink {
  int bullet = -1;  // Bullet link of the group the link belongs to (-1 = base)
  Eigen::Isometry3d com_from_link = Eigen::Isometry3d::Identity();  // link frame in the group's COM frame
  std::vector<VisualElement> visuals;
};

// One Bullet link: a URDF link and the fixed-joint descendants merged into it.
struct SceneGroup {
  int root = 0;  // model index of the URDF link whose joint moves the group
  Eigen::Isometry3d link_from_com = Eigen::Isometry3d::Identity();  // COM (principal) frame in the root link frame
  double mass = 0.0;
  btVector3 inertia{0, 0, 0};
  std::unique_ptr<btMultiBodyLinkCollider> collider;
  std::vector<int> child_link;  // compound child index -> URDF link index (-1 = base)
  int shape_link = -1;          // URDF link of a collider that is not a compound
  ContactParams contact;
};

struct PendingForce {
  int link;
  Eigen::Vector3d force, position;
};

struct SceneBody {
  int id = -1;
  std::string name;
  std::shared_ptr<const RobotModel> model;
  bool fixed_base = false;
  bool self_collision = false;
  bool merge_fixed_links = true;
  std::unique_ptr<btMultiBody> mb;
  std::vector<SceneLink> links;    // URDF links, index = link + 1
  std::vector<SceneGroup> groups;  // Bullet links, index = Bullet link + 1
  std::vector<std::unique_ptr<btCollisionShape>> shapes;
  std::vector<JointInfo> joints;
  std::vector<int> joint_bullet;  // Bullet link moved by each joint
  std::vector<JointControl> control;
  std::vector<std::unique_ptr<btMultiBodyJointMotor>> motors;          // per joint
  std::vector<std::unique_ptr<btMultiBodyJointLimitConstraint>> limits;  // per joint (null if none)
  std::vector<std::unique_ptr<btMultiBodyGearConstraint>> mimics;
  std::vector<double> motor_force;  // per joint, last step
  std::vector<PendingForce> pending;
  double total_mass = 0.0;
};

struct SceneConstraint {
  enum class Kind { Fixed, Gear } kind = Kind::Fixed;
  int id = -1;
  int body_a = -1, link_a = -1, body_b = -1, link_b = -1;
  btVector3 pivot_a{0, 0, 0}, pivot_b{0, 0, 0};
  btMatrix3x3 frame_a = btMatrix3x3::getIdentity(), frame_b = btMatrix3x3::getIdentity();
  double ratio = -1.0, offset = 0.0, max_force = 1000.0;
  std::unique_ptr<btMultiBodyConstraint> constraint;
};

}  // namespace detail

using detail::SceneBody;
using detail::SceneConstraint;
using detail::SceneGroup;
using detail::SceneLink;

struct Scene::Impl {
  std::unique_ptr<btDefaultCollisionConfiguration> config;
  std::unique_ptr<btCollisionDispatcher> dispatcher;
  std::unique_ptr<btHashedOverlappingPairCache> pair_cache;
  std::unique_ptr<btDbvtBroadphase> broadphase;
  std::unique_ptr<btMultiBodyConstraintSolver> solver;
  std::unique_ptr<btMultiBodyDynamicsWorld> world;
  btAlignedObjectArray<btQuaternion> scratch_q;
  btAlignedObjectArray<btVector3> scratch_v;
};

// ------------------------------------------------------------------ shared checks and queries
inline void check_link(const SceneBody& b, int link, const char* argument = "link") {
  const int n = static_cast<int>(b.links.size()) - 1;
  if (link < -1 || link >= n)
    throw std::invalid_argument(std::string(argument) + ": expected -1 (base) .. " + std::to_string(n - 1) + ", got " +
                                std::to_string(link));
}

inline void check_joint(const SceneBody& b, int joint, const char* argument = "joint") {
  const int n = static_cast<int>(b.joints.size());
  if (joint < 0 || joint >= n)
    throw std::invalid_argument(std::string(argument) + ": expected 0 .. " + std::to_string(n - 1) + ", got " +
                                std::to_string(joint));
}

// World transforms of every link's COM frame (replicates btMultiBody::forwardKinematics, const).
inline std::vector<btTransform> com_transforms(const btMultiBody& mb) {
  const int n = mb.getNumLinks();
  std::vector<btQuaternion> world_to_local(n + 1);
  std::vector<btVector3> origin(n + 1);
  world_to_local[0] = mb.getWorldToBaseRot();
  origin[0] = mb.getBasePos();
  for (int i = 0; i < n; ++i) {
    const int p = mb.getParent(i) + 1;
    world_to_local[i + 1] = mb.getParentToLocalRot(i) * world_to_local[p];
    origin[i + 1] = origin[p] + quatRotate(world_to_local[i + 1].inverse(), mb.getRVector(i));
  }
  std::vector<btTransform> out(n + 1);
  for (int i = 0; i <= n; ++i) out[i] = btTransform(world_to_local[i].inverse(), origin[i]);
  return out;
}

/// Contact parameters of set_contact_params / ObjectOptions: throws std::invalid_argument naming the field.
inline void check_contact_params(const ContactParams& c) {
  require(std::isfinite(c.lateral_friction) && c.lateral_friction >= 0, "lateral_friction", "expected >= 0");
  require(std::isfinite(c.spinning_friction) && c.spinning_friction >= 0, "spinning_friction", "expected >= 0");
  require(std::isfinite(c.rolling_friction) && c.rolling_friction >= 0, "rolling_friction", "expected >= 0");
  require(std::isfinite(c.restitution) && c.restitution >= 0 && c.restitution <= 1, "restitution", "expected [0, 1]");
  require(std::isfinite(c.contact_stiffness) && c.contact_stiffness >= 0, "contact_stiffness", "expected >= 0");
  require(std::isfinite(c.contact_damping) && c.contact_damping >= 0, "contact_damping", "expected >= 0");
}

/// Body and Bullet link of a collision object (-1, -1 when it is not a multibody link collider).
struct ColliderId {
  int body = -1, link = -1;
};
inline ColliderId collider_id(const btCollisionObject* obj) {
  const btMultiBodyLinkCollider* col = btMultiBodyLinkCollider::upcast(obj);
  if (!col || !col->m_multiBody) return {};
  return {col->m_multiBody->getUserIndex(), col->m_link};
}

}  // namespace ea::sim
