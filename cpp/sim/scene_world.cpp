// sim::Scene: options, free functions, the Bullet world, the body registry and stepping.
#include "sim/scene_internal.hpp"

namespace ea::sim {

// ------------------------------------------------------------------ free functions
void SceneOptions::validate() const {
  require(std::isfinite(time_step) && time_step > 0 && time_step <= 0.1, "time_step", "expected 0 < time_step <= 0.1 s");
  require(gravity.allFinite(), "gravity", "expected finite values");
  require(solver_iterations >= 1 && solver_iterations <= 10000, "solver_iterations", "expected 1..10000");
  require(std::isfinite(contact_erp) && contact_erp >= 0 && contact_erp <= 1, "contact_erp", "expected [0, 1]");
  require(std::isfinite(joint_erp) && joint_erp >= 0 && joint_erp <= 1, "joint_erp", "expected [0, 1]");
  require(std::isfinite(friction_erp) && friction_erp >= 0 && friction_erp <= 1, "friction_erp", "expected [0, 1]");
  require(std::isfinite(residual_threshold) && residual_threshold >= 0, "residual_threshold", "expected >= 0");
  require(std::isfinite(warmstarting_factor) && warmstarting_factor >= 0 && warmstarting_factor <= 1,
          "warmstarting_factor", "expected [0, 1]");
  require(std::isfinite(linear_slop) && linear_slop >= 0, "linear_slop", "expected >= 0");
  require(std::isfinite(collision_margin) && collision_margin >= 0 && collision_margin <= 0.05, "collision_margin",
          "expected 0..0.05 m");
  require(std::isfinite(linear_damping) && linear_damping >= 0, "linear_damping", "expected >= 0");
  require(std::isfinite(angular_damping) && angular_damping >= 0, "angular_damping", "expected >= 0");
}

int segmentation_id(int body_id, int link) {
  require(body_id >= 0 && body_id < (1 << 20), "body_id", "expected 0 <= body_id < 2^20");
  require(link >= -1 && link <= kMaxLinks, "link", "expected -1 <= link <= 1022");
  return body_id * 1024 + (link + 1);
}

std::pair<int, int> decode_segmentation_id(int segmentation_id) {
  if (segmentation_id < 0) return {-1, -1};
  return {segmentation_id / 1024, segmentation_id % 1024 - 1};
}

Eigen::Isometry3d make_pose(const Eigen::Vector3d& position, const Eigen::Vector4d& orientation,
                            const std::string& argument) {
  require(position.allFinite(), "position", "expected finite values");
  require(orientation.allFinite() && orientation.norm() > 1e-9, argument, "expected a finite non-zero xyzw quaternion");
  Eigen::Quaterniond q(orientation[3], orientation[0], orientation[1], orientation[2]);
  q.normalize();
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = q.toRotationMatrix();
  t.translation() = position;
  return t;
}

Eigen::Vector4d pose_quaternion(const Eigen::Isometry3d& pose) {
  Eigen::Quaterniond q(pose.linear());
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  return Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
}

// ------------------------------------------------------------------ construction
Scene::Scene(const SceneOptions& options) : options_(options), impl_(std::make_unique<Impl>()) {
  options_.validate();
  gDbvtMargin = btScalar(0);  // exact AABBs in the broadphase tree (as pybullet)
  impl_->config = std::make_unique<btDefaultCollisionConfiguration>();
  create_world();
}

Scene::~Scene() {
  destroy_world();
  user_constraints_.clear();
  bodies_.clear();
}

void Scene::create_world() {
  Impl& w = *impl_;
  w.dispatcher = std::make_unique<btCollisionDispatcher>(w.config.get());
  w.pair_cache = std::make_unique<btHashedOverlappingPairCache>();
  w.broadphase = std::make_unique<btDbvtBroadphase>(w.pair_cache.get());
  w.broadphase->setVelocityPrediction(0);
  w.solver = std::make_unique<btMultiBodyConstraintSolver>();
  w.world = std::make_unique<btMultiBodyDynamicsWorld>(w.dispatcher.get(), w.broadphase.get(), w.solver.get(),
                                                       w.config.get());
  w.world->setGravity(bt(options_.gravity));
  w.world->setForceUpdateAllAabbs(false);
  btContactSolverInfo& si = w.world->getSolverInfo();
  si.m_timeStep = options_.time_step;
  si.m_numIterations = options_.solver_iterations;
  si.m_erp = options_.joint_erp;
  si.m_erp2 = options_.contact_erp;
  si.m_frictionERP = options_.friction_erp;
  si.m_leastSquaresResidualThreshold = options_.residual_threshold;
  si.m_warmstartingFactor = options_.warmstarting_factor;
  si.m_linearSlop = options_.linear_slop;
  si.m_minimumSolverBatchSize = 0;
  if (!options_.cone_friction) si.m_solverMode |= SOLVER_DISABLE_IMPLICIT_CONE_FRICTION;
}

void Scene::destroy_world() {
  Impl& w = *impl_;
  if (!w.world) return;
  for (auto it = user_constraints_.rbegin(); it != user_constraints_.rend(); ++it)
    if (it->second->constraint) w.world->removeMultiBodyConstraint(it->second->constraint.get());
  for (auto it = bodies_.rbegin(); it != bodies_.rend(); ++it) detach_body(*it->second);
  w.world.reset();
  w.solver.reset();
  w.broadphase.reset();
  w.pair_cache.reset();
  w.dispatcher.reset();
}

void Scene::attach_body(SceneBody& b) {
  btMultiBodyDynamicsWorld& world = *impl_->world;
  world.addMultiBody(b.mb.get());
  for (size_t k = 0; k < b.groups.size(); ++k) {
    btMultiBodyLinkCollider* col = b.groups[k].collider.get();
    if (!col) continue;
    const bool is_static = (k == 0 && b.fixed_base);
    const int group = is_static ? int(btBroadphaseProxy::StaticFilter) : int(btBroadphaseProxy::DefaultFilter);
    const int mask = is_static ? int(btBroadphaseProxy::AllFilter ^ btBroadphaseProxy::StaticFilter)
                               : int(btBroadphaseProxy::AllFilter);
    world.addCollisionObject(col, group, mask);
  }
  for (auto& c : b.limits)
    if (c) world.addMultiBodyConstraint(c.get());
  for (auto& c : b.motors) world.addMultiBodyConstraint(c.get());
  for (auto& c : b.mimics) world.addMultiBodyConstraint(c.get());
}

void Scene::detach_body(SceneBody& b) {
  btMultiBodyDynamicsWorld& world = *impl_->world;
  for (auto it = b.mimics.rbegin(); it != b.mimics.rend(); ++it) world.removeMultiBodyConstraint(it->get());
  for (auto it = b.motors.rbegin(); it != b.motors.rend(); ++it) world.removeMultiBodyConstraint(it->get());
  for (auto it = b.limits.rbegin(); it != b.limits.rend(); ++it)
    if (*it) world.removeMultiBodyConstraint(it->get());
  for (auto it = b.groups.rbegin(); it != b.groups.rend(); ++it)
    if (it->collider) world.removeCollisionObject(it->collider.get());
  world.removeMultiBody(b.mb.get());
}

std::vector<int> Scene::body_ids() const {
  std::vector<int> ids;
  for (const auto& [id, b] : bodies_) ids.push_back(id);
  return ids;
}

SceneBody& Scene::body(int body_id) {
  auto it = bodies_.find(body_id);
  if (it == bodies_.end()) throw std::invalid_argument("body_id: no body with id " + std::to_string(body_id));
  return *it->second;
}

const SceneBody& Scene::body(int body_id) const {
  auto it = bodies_.find(body_id);
  if (it == bodies_.end()) throw std::invalid_argument("body_id: no body with id " + std::to_string(body_id));
  return *it->second;
}

const std::string& Scene::body_name(int body_id) const { return body(body_id).name; }

int Scene::find_body(const std::string& name) const {
  for (const auto& [id, b] : bodies_)
    if (b->name == name) return id;
  return -1;
}

const RobotModel& Scene::model(int body_id) const { return *body(body_id).model; }
bool Scene::is_fixed_base(int body_id) const { return body(body_id).fixed_base; }
double Scene::mass(int body_id) const { return body(body_id).total_mass; }

// ------------------------------------------------------------------ stepping
double Scene::time() const { return static_cast<double>(step_count_) * options_.time_step; }

void Scene::step(int num_steps) {
  require(num_steps >= 0, "num_steps", "expected >= 0");
  const double dt = options_.time_step;
  for (int s = 0; s < num_steps; ++s) {
    apply_controls();
    impl_->world->stepSimulation(dt, 0, dt);
    ++step_count_;
    for (auto& [id, bp] : bodies_) {
      SceneBody& b = *bp;
      b.pending.clear();
      for (size_t j = 0; j < b.joints.size(); ++j) {
        const JointControl& c = b.control[j];
        const bool active = c.mode == ControlMode::Position || c.mode == ControlMode::Velocity || b.joints[j].friction > 0;
        const double motor = active ? b.motors[j]->getAppliedImpulse(0) / dt : 0.0;
        b.motor_force[j] = c.mode == ControlMode::Torque ? c.torque + motor : motor;
      }
    }
  }
}

}  // namespace ea::sim
