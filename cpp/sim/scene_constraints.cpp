// sim::Scene: user constraints (fixed welds, gears).
#include "sim/scene_internal.hpp"

namespace ea::sim {

// ------------------------------------------------------------------ constraints
void Scene::create_user_constraint(SceneConstraint& c) {
  btMultiBody* a = body(c.body_a).mb.get();
  btMultiBody* b = body(c.body_b).mb.get();
  const double dt = options_.time_step;
  if (c.kind == SceneConstraint::Kind::Fixed) {
    auto fc = std::make_unique<btMultiBodyFixedConstraint>(a, c.link_a, b, c.link_b, c.pivot_a, c.pivot_b, c.frame_a, c.frame_b);
    fc->setMaxAppliedImpulse(c.max_force * dt);
    c.constraint = std::move(fc);
  } else {
    auto gc = std::make_unique<btMultiBodyGearConstraint>(a, c.link_a, b, c.link_b, btVector3(0, 0, 0), btVector3(0, 0, 0),
                                                          btMatrix3x3::getIdentity(), btMatrix3x3::getIdentity());
    gc->setGearRatio(c.ratio);
    gc->setRelativePositionTarget(c.offset);
    gc->setErp(options_.joint_erp);
    gc->setMaxAppliedImpulse(c.max_force * dt);
    c.constraint = std::move(gc);
  }
  c.constraint->finalizeMultiDof();
}

int Scene::add_fixed_constraint(int parent_body, int parent_link, int child_body, int child_link, double max_force) {
  const SceneBody& pa = body(parent_body);
  const SceneBody& ch = body(child_body);
  check_link(pa, parent_link, "parent_link");
  check_link(ch, child_link, "child_link");
  require(std::isfinite(max_force) && max_force > 0, "max_force", "expected a positive force (N)");
  require(!(parent_body == child_body && parent_link == child_link), "child_link", "cannot weld a link to itself");
  auto c = std::make_unique<SceneConstraint>();
  c->kind = SceneConstraint::Kind::Fixed;
  c->id = next_constraint_id_++;
  c->body_a = parent_body, c->link_a = pa.links[parent_link + 1].bullet;
  c->body_b = child_body, c->link_b = ch.links[child_link + 1].bullet;
  require(!(parent_body == child_body && c->link_a == c->link_b), "child_link", "is rigidly attached to parent_link already");
  const std::vector<btTransform> ta = com_transforms(*pa.mb), tb = com_transforms(*ch.mb);
  const btTransform& A = ta[c->link_a + 1];
  const btTransform& B = tb[c->link_b + 1];
  c->pivot_a = A.inverse() * B.getOrigin();
  c->pivot_b = btVector3(0, 0, 0);
  c->frame_a = A.getBasis().transpose() * B.getBasis();
  c->frame_b = btMatrix3x3::getIdentity();
  c->max_force = max_force;
  create_user_constraint(*c);
  impl_->world->addMultiBodyConstraint(c->constraint.get());
  const int id = c->id;
  user_constraints_.emplace(id, std::move(c));
  return id;
}

int Scene::add_gear_constraint(int body_id, int joint_a, int joint_b, double ratio, double offset, double max_force) {
  const SceneBody& b = body(body_id);
  check_joint(b, joint_a, "joint_a");
  check_joint(b, joint_b, "joint_b");
  require(joint_a != joint_b, "joint_b", "must differ from joint_a");
  require(std::isfinite(ratio) && ratio != 0, "ratio", "expected a finite non-zero ratio");
  require(std::isfinite(offset), "offset", "expected a finite value");
  require(std::isfinite(max_force) && max_force > 0, "max_force", "expected a positive force");
  auto c = std::make_unique<SceneConstraint>();
  c->kind = SceneConstraint::Kind::Gear;
  c->id = next_constraint_id_++;
  c->body_a = c->body_b = body_id;
  c->link_a = b.joint_bullet[joint_a];
  c->link_b = b.joint_bullet[joint_b];
  c->ratio = ratio, c->offset = offset, c->max_force = max_force;
  create_user_constraint(*c);
  impl_->world->addMultiBodyConstraint(c->constraint.get());
  const int id = c->id;
  user_constraints_.emplace(id, std::move(c));
  return id;
}

void Scene::remove_constraint(int constraint_id) {
  auto it = user_constraints_.find(constraint_id);
  if (it == user_constraints_.end())
    throw std::invalid_argument("constraint_id: no constraint with id " + std::to_string(constraint_id));
  impl_->world->removeMultiBodyConstraint(it->second->constraint.get());
  user_constraints_.erase(it);
}

std::vector<int> Scene::constraint_ids() const {
  std::vector<int> ids;
  for (const auto& [id, c] : user_constraints_) ids.push_back(id);
  return ids;
}

}  // namespace ea::sim
