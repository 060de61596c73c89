// sim::Scene: snapshot / restore (canonical world rebuild with saved contact manifolds), state vector.
#include "sim/scene_internal.hpp"

namespace ea::sim {

struct ManifoldState {
  int body0, link0, body1, link1;
  std::vector<btManifoldPoint> points;
};

struct BodyState {
  int id;
  // contact: per Bullet link; rgba: per URDF link
  btVector3 base_pos, base_vel, base_omega;
  btQuaternion world_to_base;
  std::vector<double> q, qd;  // per link: joint position / velocity (0 for fixed)
  std::vector<JointControl> control;
  std::vector<double> motor_force;
  std::vector<detail::PendingForce> pending;
  std::vector<ContactParams> contact;
  std::vector<std::vector<Eigen::Vector4f>> rgba;
};

struct ConstraintState {
  SceneConstraint::Kind kind;
  int id, body_a, link_a, body_b, link_b;
  btVector3 pivot_a, pivot_b;
  btMatrix3x3 frame_a, frame_b;
  double ratio, offset, max_force;
};

struct Snapshot::Data {
  double time = 0.0;
  std::int64_t step_count = 0;
  int next_constraint_id = 0;
  std::vector<BodyState> bodies;
  std::vector<ConstraintState> constraints;
  std::vector<ManifoldState> manifolds;
};

double Snapshot::time() const { return data_ ? data_->time : 0.0; }

// ------------------------------------------------------------------ snapshot / restore
namespace {
void swap_point(btManifoldPoint& pt) {
  std::swap(pt.m_localPointA, pt.m_localPointB);
  std::swap(pt.m_positionWorldOnA, pt.m_positionWorldOnB);
  pt.m_normalWorldOnB = -pt.m_normalWorldOnB;
  std::swap(pt.m_partId0, pt.m_partId1);
  std::swap(pt.m_index0, pt.m_index1);
  pt.m_lateralFrictionDir1 = -pt.m_lateralFrictionDir1;
  pt.m_lateralFrictionDir2 = -pt.m_lateralFrictionDir2;
}
}  // namespace

Snapshot Scene::snapshot() {
  auto data = std::make_shared<Snapshot::Data>();
  data->time = time();
  data->step_count = step_count_;
  data->next_constraint_id = next_constraint_id_;
  for (const auto& [id, bp] : bodies_) {
    const SceneBody& b = *bp;
    const btMultiBody& mb = *b.mb;
    BodyState s;
    s.id = id;
    s.base_pos = mb.getBasePos();
    s.world_to_base = mb.getWorldToBaseRot();
    s.base_vel = mb.getBaseVel();
    s.base_omega = mb.getBaseOmega();
    for (int l = 0; l < mb.getNumLinks(); ++l) {
      const bool moves = mb.getLink(l).m_dofCount > 0;
      s.q.push_back(moves ? mb.getJointPos(l) : 0.0);
      s.qd.push_back(moves ? mb.getJointVel(l) : 0.0);
    }
    s.control = b.control;
    s.motor_force = b.motor_force;
    s.pending = b.pending;
    for (const SceneGroup& g : b.groups) s.contact.push_back(g.contact);
    for (const SceneLink& l : b.links) {
      std::vector<Eigen::Vector4f> rgba;
      for (const auto& v : l.visuals) rgba.push_back(v.rgba);
      s.rgba.push_back(std::move(rgba));
    }
    data->bodies.push_back(std::move(s));
  }
  for (const auto& [id, c] : user_constraints_)
    data->constraints.push_back(ConstraintState{c->kind, c->id, c->body_a, c->link_a, c->body_b, c->link_b, c->pivot_a,
                                                c->pivot_b, c->frame_a, c->frame_b, c->ratio, c->offset, c->max_force});
  btDispatcher* dispatcher = impl_->world->getDispatcher();
  for (int i = 0; i < dispatcher->getNumManifolds(); ++i) {
    const btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    if (m->getNumContacts() == 0) continue;
    const ColliderId c0 = collider_id(m->getBody0()), c1 = collider_id(m->getBody1());
    if (c0.body < 0 || c1.body < 0) continue;
    ManifoldState ms{c0.body, c0.link, c1.body, c1.link, {}};
    for (int k = 0; k < m->getNumContacts(); ++k) {
      btManifoldPoint pt = m->getContactPoint(k);
      pt.m_userPersistentData = nullptr;
      ms.points.push_back(pt);
    }
    data->manifolds.push_back(std::move(ms));
  }
  Snapshot snap;
  snap.data_ = data;
  restore(snap);  // canonical rebuild, identical to what restore() does later
  return snap;
}

void Scene::restore(const Snapshot& snapshot) {
  require(!snapshot.empty(), "snapshot", "is empty");
  const Snapshot::Data& d = *snapshot.data_;
  // The body set must match.
  bool same = d.bodies.size() == bodies_.size();
  if (same) {
    size_t k = 0;
    for (const auto& [id, b] : bodies_) {
      const BodyState& s = d.bodies[k++];
      if (s.id != id || s.q.size() != static_cast<size_t>(b->mb->getNumLinks()) || s.control.size() != b->joints.size()) {
        same = false;
        break;
      }
    }
  }
  if (!same) throw std::invalid_argument("snapshot: the scene's bodies differ from those at snapshot time");
  for (const ConstraintState& c : d.constraints)
    if (!has_body(c.body_a) || !has_body(c.body_b))
      throw std::invalid_argument("snapshot: a constraint refers to a removed body");

  destroy_world();
  user_constraints_.clear();
  size_t k = 0;
  for (auto& [id, bp] : bodies_) {
    SceneBody& b = *bp;
    const BodyState& s = d.bodies[k++];
    btMultiBody& mb = *b.mb;
    mb.setBasePos(s.base_pos);
    mb.setWorldToBaseRot(s.world_to_base);
    mb.setBaseVel(s.base_vel);
    mb.setBaseOmega(s.base_omega);
    for (int l = 0; l < mb.getNumLinks(); ++l) {
      if (mb.getLink(l).m_dofCount == 0) continue;
      mb.setJointPos(l, s.q[l]);
      mb.setJointVel(l, s.qd[l]);
      mb.getLink(l).m_jointPos_interpolate[0] = s.q[l];
    }
    mb.clearForcesAndTorques();
    mb.clearConstraintForces();
    b.control = s.control;
    b.motor_force = s.motor_force;
    b.pending = s.pending;
    for (size_t g = 0; g < b.groups.size(); ++g) {
      b.groups[g].contact = s.contact[g];
      apply_contact_params(b, static_cast<int>(g) - 1);
    }
    for (size_t l = 0; l < b.links.size(); ++l)
      for (size_t v = 0; v < b.links[l].visuals.size() && v < s.rgba[l].size(); ++v) b.links[l].visuals[v].rgba = s.rgba[l][v];
    for (size_t j = 0; j < b.joints.size(); ++j) update_motor(b, static_cast<int>(j));
    mb.updateCollisionObjectWorldTransforms(impl_->scratch_q, impl_->scratch_v);
  }
  for (const ConstraintState& cs : d.constraints) {
    auto c = std::make_unique<SceneConstraint>();
    c->kind = cs.kind;
    c->id = cs.id;
    c->body_a = cs.body_a, c->link_a = cs.link_a, c->body_b = cs.body_b, c->link_b = cs.link_b;
    c->pivot_a = cs.pivot_a, c->pivot_b = cs.pivot_b, c->frame_a = cs.frame_a, c->frame_b = cs.frame_b;
    c->ratio = cs.ratio, c->offset = cs.offset, c->max_force = cs.max_force;
    create_user_constraint(*c);
    user_constraints_.emplace(c->id, std::move(c));
  }
  next_constraint_id_ = std::max(next_constraint_id_, d.next_constraint_id);
  step_count_ = d.step_count;

  create_world();
  for (auto& [id, b] : bodies_) attach_body(*b);
  for (auto& [id, c] : user_constraints_) impl_->world->addMultiBodyConstraint(c->constraint.get());

  // Fresh pairs and manifolds, then the saved contact points in place of the new ones.
  btMultiBodyDynamicsWorld& world = *impl_->world;
  world.performDiscreteCollisionDetection();
  btDispatcher* dispatcher = world.getDispatcher();
  const int n = dispatcher->getNumManifolds();
  std::vector<bool> used(d.manifolds.size(), false);
  std::vector<btPersistentManifold*> pending;
  auto assign = [&](btPersistentManifold* m, const ManifoldState& ms, bool swapped) {
    m->clearManifold();
    for (btManifoldPoint pt : ms.points) {
      if (swapped) swap_point(pt);
      m->addManifoldPoint(pt);
    }
  };
  for (int i = 0; i < n; ++i) {
    btPersistentManifold* m = dispatcher->getManifoldByIndexInternal(i);
    const ColliderId c0 = collider_id(m->getBody0()), c1 = collider_id(m->getBody1());
    if (m->getNumContacts() == 0) {
      pending.push_back(m);
      continue;
    }
    const int i0 = m->getContactPoint(0).m_index0, i1 = m->getContactPoint(0).m_index1;
    bool found = false;
    for (size_t s = 0; s < d.manifolds.size() && !found; ++s) {
      if (used[s]) continue;
      const ManifoldState& ms = d.manifolds[s];
      const btManifoldPoint& p0 = ms.points.front();
      if (ms.body0 == c0.body && ms.link0 == c0.link && ms.body1 == c1.body && ms.link1 == c1.link && p0.m_index0 == i0 &&
          p0.m_index1 == i1) {
        assign(m, ms, false);
        used[s] = found = true;
      } else if (ms.body0 == c1.body && ms.link0 == c1.link && ms.body1 == c0.body && ms.link1 == c0.link &&
                 p0.m_index0 == i1 && p0.m_index1 == i0) {
        assign(m, ms, true);
        used[s] = found = true;
      }
    }
    if (!found) m->clearManifold();
  }
  for (btPersistentManifold* m : pending) {
    const ColliderId c0 = collider_id(m->getBody0()), c1 = collider_id(m->getBody1());
    for (size_t s = 0; s < d.manifolds.size(); ++s) {
      if (used[s]) continue;
      const ManifoldState& ms = d.manifolds[s];
      if (ms.body0 == c0.body && ms.link0 == c0.link && ms.body1 == c1.body && ms.link1 == c1.link) {
        assign(m, ms, false);
        used[s] = true;
        break;
      }
      if (ms.body0 == c1.body && ms.link0 == c1.link && ms.body1 == c0.body && ms.link1 == c0.link) {
        assign(m, ms, true);
        used[s] = true;
        break;
      }
    }
  }
}

Eigen::VectorXd Scene::state_vector() const {
  std::vector<double> v;
  for (const auto& [id, bp] : bodies_) {
    const btMultiBody& mb = *bp->mb;
    const btVector3 p = mb.getBasePos(), lv = mb.getBaseVel(), w = mb.getBaseOmega();
    const btQuaternion q = mb.getWorldToBaseRot().inverse();
    v.insert(v.end(), {p.x(), p.y(), p.z(), q.x(), q.y(), q.z(), q.w(), lv.x(), lv.y(), lv.z(), w.x(), w.y(), w.z()});
    for (int link : bp->joint_bullet) v.push_back(mb.getJointPos(link));
    for (int link : bp->joint_bullet) v.push_back(mb.getJointVel(link));
  }
  return Eigen::Map<Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

}  // namespace ea::sim
